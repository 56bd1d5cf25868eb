"""A sweep's records summarised: per factor level, how many runs converged, how fast, how close
the force came to f_d; where the grasp fails. Every figure is read from the run records (each
computed by analysis.metrics from its logged run)."""

from __future__ import annotations

import csv
import math
import textwrap
from pathlib import Path

import numpy as np

from pinch_drake.output import write_atomically, write_json
from pinch_drake.sweep.runner import FAILED, STATUSES
from pinch_drake.sweep.spec import FACTORS

START_ANGLE = "initial_parallel_angle_deg"  # a covariate of the jittered starts, measured
LABELS = {"object": "object", "f_d": "f_d [N]", "K_v": "K_v [N m s/rad]",
          "friction": "friction coefficient", "frame_error_deg": "frame error [deg]",
          "tactile_noise": "tactile noise [x MAE]", START_ANGLE: "start t1t2/c1c2 [deg]"}
MAX_LEVELS = 6  # a factor with more distinct values (Monte Carlo draws) is binned
BINS = 5


def _value(record: dict, factor: str):
    if factor == START_ANGLE:
        return (record["metrics"] or {}).get(START_ANGLE)
    value = record["params"].get(factor)
    return Path(value).stem if factor == "object" and str(value).endswith(".sdf") else value


def varied_factors(records: list[dict]) -> list[str]:
    """The factors that take more than one value, and the start angle when starts vary."""
    out = [f for f in FACTORS if len({str(_value(r, f)) for r in records}) > 1]
    if len({r["params"]["seed"] for r in records}) > 1:
        out.append(START_ANGLE)
    return out


def levels(records: list[dict], factor: str) -> list[tuple[str, float | None, list[dict]]]:
    """(label, x position or None for categories, records) per level of ``factor``; many
    numeric values are binned into BINS equal-width bins."""
    values = [_value(r, factor) for r in records]
    known = [(v, r) for v, r in zip(values, records) if v is not None]
    if not known:
        return []
    if isinstance(known[0][0], str):
        names = sorted({v for v, _ in known})
        return [(n, None, [r for v, r in known if v == n]) for n in names]
    distinct = sorted({v for v, _ in known})
    if len(distinct) <= MAX_LEVELS:
        return [(f"{v:g}", float(v), [r for w, r in known if w == v]) for v in distinct]
    edges = np.linspace(distinct[0], distinct[-1], BINS + 1)
    index = np.clip(np.searchsorted(edges, [v for v, _ in known], side="right") - 1, 0, BINS - 1)
    return [(f"{edges[k]:.3g}-{edges[k + 1]:.3g}", float(0.5 * (edges[k] + edges[k + 1])),
             [r for (_, r), j in zip(known, index) if j == k]) for k in range(BINS)
            if np.any(index == k)]


def _stats(records: list[dict]) -> dict:
    """Counts by status, the convergence rate, settle times of the converged runs and final
    force errors of the runs that held the object to the end (a lost contact's 100 % is counted
    as broken, not as a force error)."""
    n = len(records)
    status = {s: sum(r["status"] == s for r in records) for s in STATUSES}
    settle = [r["metrics"]["settle_time_s"] for r in records if r["status"] == "converged"]
    force = [r["metrics"]["force_error_rel"] for r in records
             if r["status"] in ("converged", "not_converged")]
    return {
        "runs": n, "status": status, "converged": status["converged"],
        "convergence_rate": status["converged"] / n if n else None,
        "failed": sum(status[s] for s in FAILED),
        "settle_time_s": _median_max(settle),
        "force_error_rel": _median_max(force),
    }


def _median_max(values: list[float]) -> dict:
    return ({"median": float(np.median(values)), "max": float(np.max(values))} if values
            else {"median": None, "max": None})


def summarise(records: list[dict], run: dict) -> dict:
    """The summary JSON: totals, per-factor levels, the criteria that fail, the failure
    region. ``run`` says what one run is (scenario, duration, step, criteria)."""
    factors = varied_factors(records)
    out = {"run": run, **_stats(records), "factors": {}, "failed_criteria": {},
           "broken_runs": [{"run_id": r["run_id"], "params": r["params"], "status": r["status"],
                            "error": r["error"] or _lost(r)}
                           for r in records if r["status"] in FAILED]}
    for r in records:
        if r["status"] == "not_converged":
            for name in r["metrics"]["failed_criteria"]:
                out["failed_criteria"][name] = out["failed_criteria"].get(name, 0) + 1
    for factor in factors:
        out["factors"][factor] = [{"level": label, "x": x, **_stats(group)}
                                  for label, x, group in levels(records, factor)]
    out["failure_region"] = failure_region(records, factors)
    return out


def _lost(record: dict) -> str | None:
    m = record["metrics"] or {}
    at = m.get("contact_lost_at_s")
    return None if at is None else f"a fingertip lost contact at t = {at:.3f} s"


def failure_region(records: list[dict], factors: list[str]) -> dict | None:
    """The share of runs that do not converge over the two factors whose levels change the
    convergence rate most (or over one, if only one varies). The start angle is a candidate only
    when no factor of the spec varies: it depends on the object, so it would confound it."""
    factors = [f for f in factors if f != START_ANGLE] or factors
    spread = {}
    for f in factors:
        rates = [_stats(g)["convergence_rate"] for _, _, g in levels(records, f)]
        spread[f] = max(rates) - min(rates) if rates else 0.0
    chosen = sorted(factors, key=lambda f: -spread[f])[:2]
    if not chosen:
        return None
    x = chosen[0]
    y = chosen[1] if len(chosen) > 1 else None
    x_levels = levels(records, x)
    y_levels = levels(records, y) if y else [("all", None, records)]
    ids = [{r["run_id"] for r in g} for _, _, g in y_levels]
    failure, count = [], []
    for y_ids in ids:
        row_rate, row_n = [], []
        for _, _, group in x_levels:
            cell = [r for r in group if r["run_id"] in y_ids]
            row_n.append(len(cell))
            row_rate.append(None if not cell else 1.0 - _stats(cell)["convergence_rate"])
        failure.append(row_rate)
        count.append(row_n)
    return {"x": x, "y": y, "x_levels": [label for label, _, _ in x_levels],
            "y_levels": [label for label, _, _ in y_levels], "not_converged_rate": failure,
            "runs": count, "convergence_rate_spread": {f: spread[f] for f in factors}}


def _fmt(value, scale: float = 1.0, digits: int = 2) -> str:
    return "-" if value is None else f"{scale * value:.{digits}f}"


def table(summary: dict) -> list[list[str]]:
    """Rows: factor, level, runs, converged %, broken runs, settle median [s], force error
    median and max [%]."""
    rows = []
    for factor, entries in summary["factors"].items():
        for e in entries:
            rows.append([LABELS.get(factor, factor), e["level"], str(e["runs"]),
                         _fmt(e["convergence_rate"], 100, 1), str(e["failed"]),
                         _fmt(e["settle_time_s"]["median"]),
                         _fmt(e["force_error_rel"]["median"], 100, 3),
                         _fmt(e["force_error_rel"]["max"], 100, 3)])
    return rows


HEADER = ["factor", "level", "runs", "converged %", "broken", "settle median [s]",
          "force err median [%]", "force err max [%]"]


def text_report(summary: dict, name: str) -> str:
    """The printed summary."""
    s, run = summary, summary["run"]
    counts = ", ".join(f"{k.replace('_', ' ')} {v}" for k, v in s["status"].items() if v)
    lines = [f"sweep {name}: {s['runs']} runs; {counts}",
             f"  a run: {run['description']}",
             f"  converged {s['converged']}/{s['runs']} ({_fmt(s['convergence_rate'], 100, 1)} %); "
             f"settle median {_fmt(s['settle_time_s']['median'])} s, max "
             f"{_fmt(s['settle_time_s']['max'])} s; final force error median "
             f"{_fmt(s['force_error_rel']['median'], 100, 3)} %, max "
             f"{_fmt(s['force_error_rel']['max'], 100, 3)} %"]
    if s["failed_criteria"]:
        lines.append("  criteria not met (not converged runs): " + ", ".join(
            f"{k} {v}" for k, v in sorted(s["failed_criteria"].items(), key=lambda kv: -kv[1])))
    rows = table(s)
    if rows:
        widths = [max(len(x) for x in column) for column in zip(HEADER, *rows)]
        for row in [HEADER, *rows]:
            lines.append("  " + "  ".join(x.ljust(w) for x, w in zip(row, widths)))
    return "\n".join(lines)


def markdown(summary: dict, name: str, figures: list[str]) -> str:
    """OUT/summary.md: the RESULTS-like page of the sweep."""
    s, run = summary, summary["run"]
    out = [f"# Sweep `{name}`", "",
           f"A run: {run['description']}.", "",
           f"**{s['converged']} of {s['runs']} runs converged "
           f"({_fmt(s['convergence_rate'], 100, 1)} %)**; " + ", ".join(
               f"{k.replace('_', ' ')}: {v}" for k, v in s["status"].items()) + ".",
           f"Settle time of the converged runs: median {_fmt(s['settle_time_s']['median'])} s, "
           f"max {_fmt(s['settle_time_s']['max'])} s. Final force error |f| vs f_d of the runs "
           f"that held the object to the end: median "
           f"{_fmt(s['force_error_rel']['median'], 100, 3)} %, max "
           f"{_fmt(s['force_error_rel']['max'], 100, 3)} %.", ""]
    if s["failed_criteria"]:
        out += ["Criteria not met at the end by the runs that did not converge: " + ", ".join(
            f"`{k}` {v}" for k, v in sorted(s["failed_criteria"].items(),
                                            key=lambda kv: -kv[1])) + ".", ""]
    rows = table(s)
    if rows:
        out += ["| " + " | ".join(HEADER) + " |", "|" + "---|" * len(HEADER)]
        out += ["| " + " | ".join(row) + " |" for row in rows]
        out.append("")
    region = s["failure_region"]
    if region:
        out += [f"Failure region: the share of runs not converged over `{region['x']}`"
                + (f" and `{region['y']}`" if region["y"] else "")
                + " (the factors that change the convergence rate most) is in "
                  "`failure_region.png`.", ""]
    out += [f"![{f}]({f})" for f in figures] + [""]
    if s["broken_runs"]:
        out += [f"## Runs that broke down ({len(s['broken_runs'])})", "",
                "| run | status | parameters | why |", "|---|---|---|---|"]
        out += [f"| `{b['run_id']}` | {b['status']} | {_params(b['params'])} | {b['error']} |"
                for b in s["broken_runs"]]
        out.append("")
    out.append("Every run's record is in `runs/<run id>.json`; one row per run in `runs.csv`.")
    return "\n".join(out) + "\n"


def _params(params: dict) -> str:
    return ", ".join(f"{k} {v}" for k, v in params.items())


RUN_COLUMNS = ["run_id", "status", *FACTORS, "sample", "seed", "converged", "settle_time_s",
               "initial_parallel_angle_deg", "parallel_angle_deg", "force_error_rel",
               "final_joint_speed_max", "object_linear_speed", "object_angular_speed",
               "beta_residual_psi_deg", "beta_residual_phi_deg", "contact_lost_at_s",
               "failed_criteria", "error", "wall_time_s"]


def _run_row(r: dict) -> dict:
    m = r["metrics"] or {}
    row = {"run_id": r["run_id"], "status": r["status"], **r["params"], "error": r["error"],
           "wall_time_s": r["timing"].get("run_wall_time_s")}
    if m:
        row.update({k: m[k] for k in ("converged", "settle_time_s", "initial_parallel_angle_deg",
                                      "parallel_angle_deg", "force_error_rel",
                                      "final_joint_speed_max", "contact_lost_at_s")})
        row.update(object_linear_speed=m["final_object_speed"]["linear"],
                   object_angular_speed=m["final_object_speed"]["angular"],
                   beta_residual_psi_deg=m["beta_residual_deg"]["psi"],
                   beta_residual_phi_deg=m["beta_residual_deg"]["phi"],
                   failed_criteria=" ".join(m["failed_criteria"]))
    return row


def _write_csv(path: Path, columns: list[str], rows: list[dict]) -> None:
    def write(tmp):
        with open(tmp, "w", newline="") as f:
            writer = csv.DictWriter(f, fieldnames=columns, extrasaction="ignore")
            writer.writeheader()
            writer.writerows(rows)
    write_atomically(str(path), write)


def write_outputs(summary: dict, records: list[dict], out: Path, name: str) -> list[Path]:
    """summary.md, summary.json, runs.csv, factors.csv and the figures in ``out``."""
    figures = []
    if summary["factors"]:
        write_atomically(str(out / "factors.png"), lambda tmp: plot_factors(summary, tmp))
        figures.append("factors.png")
    if summary["failure_region"]:
        write_atomically(str(out / "failure_region.png"),
                         lambda tmp: plot_failure_region(summary["failure_region"], tmp))
        figures.append("failure_region.png")
    _write_csv(out / "runs.csv", RUN_COLUMNS, [_run_row(r) for r in records])
    _write_csv(out / "factors.csv", HEADER,
               [dict(zip(HEADER, row)) for row in table(summary)])
    write_json(str(out / "summary.json"), summary)
    write_atomically(str(out / "summary.md"),
                     lambda tmp: Path(tmp).write_text(markdown(summary, name, figures)))
    return [out / f for f in ("summary.md", "summary.json", "runs.csv", "factors.csv", *figures)]


def plot_factors(summary: dict, path: str) -> None:
    """Convergence rate, settle time (median, converged runs) and final force error (median
    and max) against each varied factor: one column per factor."""
    plt = _pyplot()

    factors = list(summary["factors"])
    fig, axes = plt.subplots(3, len(factors), figsize=(3.2 * len(factors) + 0.8, 7.5),
                             squeeze=False)
    for j, factor in enumerate(factors):
        entries = summary["factors"][factor]
        categorical = entries[0]["x"] is None
        x = np.arange(len(entries)) if categorical else np.array([e["x"] for e in entries])
        rate = [100 * e["convergence_rate"] for e in entries]
        broken = [100 * e["failed"] / e["runs"] for e in entries]
        settle = [_nan(e["settle_time_s"]["median"]) for e in entries]
        force_med = [100 * _nan(e["force_error_rel"]["median"]) for e in entries]
        force_max = [100 * _nan(e["force_error_rel"]["max"]) for e in entries]
        style = dict(marker="o", lw=1.2)
        if categorical:
            axes[0, j].bar(x, rate, color="tab:green", label="converged")
            axes[0, j].bar(x, broken, color="tab:red", label="broke down")
            axes[1, j].bar(x, settle, color="tab:blue")
            axes[2, j].bar(x - 0.2, force_med, width=0.4, label="median")
            axes[2, j].bar(x + 0.2, force_max, width=0.4, label="max")
            for ax in axes[:, j]:
                ax.set_xticks(x, [e["level"] for e in entries], rotation=30, fontsize=8)
        else:
            axes[0, j].plot(x, rate, color="tab:green", label="converged", **style)
            axes[0, j].plot(x, broken, color="tab:red", label="broke down", **style)
            axes[1, j].plot(x, settle, color="tab:blue", **style)
            axes[2, j].plot(x, force_med, label="median", **style)
            axes[2, j].plot(x, force_max, label="max", **style)
        axes[0, j].set_ylim(0, 105)
        axes[2, j].set_yscale("log")
        axes[2, j].set_xlabel(LABELS.get(factor, factor))
        for ax in axes[:, j]:
            ax.grid(alpha=0.3)
    axes[0, 0].set_ylabel("runs [%]")
    axes[1, 0].set_ylabel("settle time [s]\n(median, converged)")
    axes[2, 0].set_ylabel("final force error [%]")
    axes[0, 0].legend(fontsize=7)
    axes[2, 0].legend(fontsize=7)
    fig.suptitle(textwrap.fill(f"{summary['runs']} runs: {summary['run']['description']}",
                               40 * len(factors) + 20), fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def plot_failure_region(region: dict, path: str) -> None:
    """The share of runs not converged per cell, with the cell's run count."""
    plt = _pyplot()

    rate = np.array([[_nan(v) for v in row] for row in region["not_converged_rate"]])
    fig, ax = plt.subplots(figsize=(1.0 * len(region["x_levels"]) + 3,
                                    0.6 * len(region["y_levels"]) + 2))
    image = ax.imshow(100 * rate, cmap="Reds", vmin=0, vmax=100, aspect="auto", origin="lower")
    for i, row in enumerate(region["runs"]):
        for j, n in enumerate(row):
            if n:
                ax.text(j, i, f"{100 * rate[i, j]:.0f}%\n({n})", ha="center", va="center",
                        fontsize=7)
    ax.set_xticks(range(len(region["x_levels"])), region["x_levels"], rotation=30, fontsize=8)
    ax.set_yticks(range(len(region["y_levels"])), region["y_levels"], fontsize=8)
    ax.set_xlabel(LABELS.get(region["x"], region["x"]))
    ax.set_ylabel(LABELS.get(region["y"], region["y"]) if region["y"] else "")
    fig.colorbar(image, ax=ax, label="not converged [%] (runs)")
    ax.set_title("Failure region")
    fig.tight_layout()
    fig.savefig(path, dpi=110, format="png")
    plt.close(fig)


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _nan(value) -> float:
    return math.nan if value is None else value
