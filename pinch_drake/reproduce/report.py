"""RESULTS.md from a reproduction's figures: each result beside the paper's statement or number,
ours as measured in the run, and whether the paper's claim holds, with why when it does not.

Everything here reads ``Reproduction.results``; nothing is assumed about the outcome.
"""

from __future__ import annotations

import dataclasses as dc

OBJECT_NAMES = ("cube", "trapezoid", "sphere")
STATIONS = ("sim", "reference")  # MultibodyPlant with compliant contact; the paper's rigid model
AT_REST = 1e-6  # rad/s: joints slower than this at the end are at rest
DECAY = 0.1  # a settling grasp's joint speed falls below this fraction between the windows
SLIP_CREEP = 1e-6  # m/s: tips sliding faster than this on the object at the end are not rolling
PAPER_MAE = {"sensor1": {"z_mm": 0.05, "roll_deg": 0.22, "pitch_deg": 0.18},
             "sensor2": {"z_mm": 0.08, "roll_deg": 0.45, "pitch_deg": 0.38}}
PAPER_ACCURACY = {"z_mm": 0.1, "roll_deg": 0.5, "pitch_deg": 0.5}  # "typically below"
UNITS = {"z_mm": "mm", "roll_deg": "deg", "pitch_deg": "deg"}
POSE_LABELS = {"z_mm": "vertical z", "roll_deg": "roll phi", "pitch_deg": "pitch theta"}
# Table tbl:deepcnn's rows: (label, NetConfig field); the activation is ELU in both (model.py).
DEEPCNN_ROWS = [("# convolutional hidden layers", "conv_layers"),
                ("# convolutional kernels", "filters"),
                ("# dense hidden layers", "dense_layers"),
                ("# dense hidden layer units", "dense_units"),
                ("dropout coefficient", "dropout"),
                ("L1-regularisation coefficient", "l1"),
                ("L2-regularisation coefficient", "l2"),
                ("batch size", "batch_size"),
                ("downsampling after each convolution (not in the paper's table)", "downsample"),
                ("learning rate (not in the paper's table)", "learning_rate")]


@dc.dataclass
class Claim:
    """One of the paper's statements checked against the run: ``holds`` None when there is
    nothing to hold (a comparison of settings)."""

    result: str
    paper: str
    ours: str
    holds: bool | None
    why: str

    @property
    def verdict(self) -> str:
        return {True: "holds", False: "**does not hold**", None: "differs"}[self.holds]


def _settled(g: dict) -> bool:
    w = g["joint_speed_windows"]
    return w["end"] < AT_REST or w["end"] < DECAY * w["middle"]


def _window(span) -> str:
    return f"{span[0]:.3g}-{span[1]:.3g} s"


def _speeds(g: dict) -> str:
    w = g["joint_speed_windows"]
    return (f"joints {w['end']:.1e} rad/s over the last tenth ({w['middle']:.1e} over "
            f"{_window(w['middle_s'])}), object "
            f"{g['final_object_speed']['linear']:.1e} m/s, "
            f"{g['final_object_speed']['angular']:.1e} rad/s")


def _equilibrium_verdict(g: dict) -> tuple[bool, str]:
    """Did this run reach an equilibrium and stay there: every convergence criterion met at the
    end and the joints at rest or still slowing down?"""
    settled = _settled(g)
    if g["converged"] and settled:
        settle = g["settle_time_s"]
        return True, f"converged (criteria met from {settle:.2f} s on)"
    problems = []
    if g["failed_criteria"]:
        problems.append("not met at the end: " + ", ".join(g["failed_criteria"]))
    if not settled:
        w = g["joint_speed_windows"]
        problems.append(f"still moving: joints at {w['end']:.1e} rad/s over the last tenth, "
                        f"{w['middle']:.1e} over {_window(w['middle_s'])}")
    reasons = g.get("passivity", {}).get("reasons", [])
    problems += [r for r in reasons if r.startswith("no equilibrium")]
    return False, "; ".join(problems)


def _creep_note(results: dict, name: str, station: str) -> str:
    """Why a sim-station run still moves when the rigid model's run of the same object settles,
    where its tips still slide on the object; "" otherwise."""
    g, rigid = results["grasps"][name][station], results["grasps"][name]["reference"]
    slip = max(g["slip_speed_m_s"])
    if station != "sim" or _settled(g) or not _settled(rigid) or slip < SLIP_CREEP:
        return ""
    return (f"{name} (sim): its tips still slide on the object at {slip:.0e} m/s at the end, "
            f"while the reference station (rolling without slip, assumption ii) settles the same "
            f"grasp: consistent with the creep of the sim's regularised friction under load "
            f"(README, 'Plant step 0.1 ms')")


def _grasp_runs(results: dict):
    for name in OBJECT_NAMES:
        for station in STATIONS:
            yield name, station, results["grasps"][name][station]


def _sys00(results: dict) -> tuple[list[Claim], list[str]]:
    runs = list(_grasp_runs(results))
    limit = runs[0][2]["criteria"]["parallel_angle_deg"]
    ours = "; ".join(f"{name} {station}: {g['initial_parallel_angle_deg']:.2f} -> "
                     f"{g['parallel_angle_deg']:.3f} deg" for name, station, g in runs)
    off = [f"{name} ({station}) {g['parallel_angle_deg']:.3f} deg"
           for name, station, g in runs if g["parallel_angle_deg"] > limit]
    why = (f"every final angle is within the {limit:g} deg criterion" if not off else
           f"above the {limit:g} deg criterion at the end: " + ", ".join(off))
    sphere = [g["initial_parallel_angle_deg"] for name, _, g in runs if name == "sphere"]
    if max(sphere) < 0.01:
        why += ("; on the sphere both lines pass through its centre, so they are parallel from "
                "the start (measured initially: " + ", ".join(f"{a:.3f}" for a in sphere)
                + " deg)")
    parallel = Claim("Fig. sys00", "at the equilibrium the lines t1t2 and c1c2 are parallel",
                     ours, not off, why)
    verdicts = [(name, station, *_equilibrium_verdict(g)) for name, station, g in runs]
    unsettled = [f"{name} ({station})" for name, station, ok, _ in verdicts if not ok]
    equilibrium = Claim(
        "Fig. sys00", "each grasp reaches an equilibrium (bottom row)",
        "; ".join(f"{name} {station}: {text}" for name, station, _, text in verdicts),
        not unsettled, "every run settles on both stations" if not unsettled else
        "; ".join(["no equilibrium reached by the end of the run for " + ", ".join(unsettled)]
                  + [note for name, station, _ in runs
                     if (note := _creep_note(results, name, station))]))
    rows = ["| object | station | t1t2 vs c1c2: start -> end | grasp force (contact results) | "
            "settle time | joint speed: sixth tenth / last tenth | object speed | beta psi / phi "
            "residual | slip |", "|---|---|---|---|---|---|---|---|---|"]
    for name, station, g in runs:
        f1, f2 = g["grasp_force_N"]
        w = g["joint_speed_windows"]
        settle = "-" if g["settle_time_s"] is None else f"{g['settle_time_s']:.2f} s"
        rows.append(
            f"| {name} | {station} | {g['initial_parallel_angle_deg']:.2f} -> "
            f"{g['parallel_angle_deg']:.3f} deg | {f1:.3f}, {f2:.3f} N | {settle} | "
            f"{w['middle']:.1e} / {w['end']:.1e} rad/s | "
            f"{g['final_object_speed']['linear']:.1e} m/s, "
            f"{g['final_object_speed']['angular']:.1e} rad/s | "
            f"{g['beta_residual_deg']['psi']:.3f} / {g['beta_residual_deg']['phi']:.3f} deg | "
            f"{max(g['slip_speed_m_s']):.0e} m/s |")
    return [parallel, equilibrium], rows


def _qdot(results: dict) -> list[Claim]:
    claims = []
    for station in STATIONS:
        g = results["grasps"]["trapezoid"][station]
        c = g["criteria"]
        f_ok = g["force_error_rel"] <= c["force_error_rel"]
        v = g["final_object_speed"]
        v_ok = (g["final_joint_speed_max"] <= c["joint_speed"]
                and v["linear"] <= c["object_linear_speed"]
                and v["angular"] <= c["object_angular_speed"] and _settled(g))
        f1, f2 = g["grasp_force_N"]
        ours = (f"{station} station after {g['sim_time_s']:.0f} s: forces {f1:.3f}, {f2:.3f} N "
                f"(error {100 * g['force_error_rel']:.2f} %); {_speeds(g)}")
        problems = []
        if not f_ok:
            problems.append(f"the force is {100 * g['force_error_rel']:.2f} % off f_d "
                            f"(criterion {100 * c['force_error_rel']:g} %)")
        if not v_ok:
            problems.append(_equilibrium_verdict(g)[1])
            problems.append(_creep_note(results, "trapezoid", station))
        claims.append(Claim(
            f"Fig. qdot ({station})", "trapezoid: joint and object velocities converge to zero and the grasp "
                         "force to f_d = 4 N", ours, f_ok and v_ok,
            "both within the convergence criteria and the joints at rest or still slowing"
            if f_ok and v_ok else "; ".join(p for p in problems if p)))
    return claims


def _appendix(results: dict) -> tuple[list[Claim], list[str]]:
    rows = ["| object | verdict | max \\|V - V0 + int W\\| / V0 | max dV/dt | constraint drift | "
            "linearisation | reasons |", "|---|---|---|---|---|---|---|"]
    passed = []
    for name in OBJECT_NAMES:
        p = results["grasps"][name]["reference"]["passivity"]
        lin = ("-" if p["eig_max_real"] is None else
               f"max Re {p['eig_max_real']:.1e} 1/s, {p['zero_eigs']} zero eigenvalues, "
               f"manifold dim {p['equilibrium_manifold_dim']}")
        rows.append(f"| {name} | {p['verdict']} | {p['energy_residual_rel']:.1e} | "
                    f"{p['max_dVdt']:.1e} J/s | {p['constraint_drift_max']:.1e} m | {lin} | "
                    f"{'; '.join(p['reasons']) or '-'} |")
        passed.append((name, p))
    energy_ok = [name for name, p in passed
                 if not any(r.startswith(("energy balance", "V increased")) for r in p["reasons"])]
    energy = Claim(
        "Appendix", "V is non-increasing along the closed loop, dV/dt = -W (passivity)",
        ", ".join(f"{name}: max abs(e) {p['energy_residual_rel']:.1e} V0, max dV/dt "
                  f"{p['max_dVdt']:.1e} J/s" for name, p in passed),
        len(energy_ok) == len(passed),
        "the energy balance holds on every object" if len(energy_ok) == len(passed) else
        "energy balance violated on " + ", ".join(n for n, _ in passed if n not in energy_ok))
    stable = Claim(
        "Appendix", "the grasp converges to a (stable) equilibrium on the manifold of eq. (clalt)",
        ", ".join(f"{name}: {p['verdict']}" for name, p in passed),
        all(p["verdict"] == "PASS" for _, p in passed),
        "the reference-station check passes on every object (energy balance, equilibrium "
        "conditions, no unstable eigenvalue)" if all(p["verdict"] == "PASS" for _, p in passed)
        else "; ".join(f"{name}: {'; '.join(p['reasons'])}" for name, p in passed if p["reasons"]))
    return [energy, stable], rows


def _frame_error(results: dict) -> tuple[list[Claim], list[str]]:
    fe = results["frame_error"]
    g, shift = fe["with_error"], fe["equilibrium_shift"]
    c = g["criteria"]
    base = results["grasps"]["trapezoid"]["reference"]
    conditions = (g["parallel_angle_deg"] <= c["parallel_angle_deg"]
                  and g["force_error_rel"] <= c["force_error_rel"])
    settled = _settled(g)
    ours = (f"with errors {fe['errors_deg'][0]:g}, {fe['errors_deg'][1]:g} deg: t1t2 vs c1c2 "
            f"{g['parallel_angle_deg']:.3f} deg, force error {100 * g['force_error_rel']:.2f} %, "
            f"beta psi / phi residual (true frames) {g['beta_residual_deg']['psi']:.2f} / "
            f"{g['beta_residual_deg']['phi']:.2f} deg, {_speeds(g)}; the equilibrium moved by "
            f"{shift['object_position_mm']:.2f} mm and {shift['object_rotation_deg']:.2f} deg "
            f"(object), {shift['tip_positions_mm'][0]:.2f} and "
            f"{shift['tip_positions_mm'][1]:.2f} mm (tips); energy balance "
            f"{g['passivity']['energy_residual_rel']:.1e} V0")
    problems = []
    if not conditions:
        problems.append("conditions (1)-(2) not met with the error")
    if not settled:
        problems.append(_equilibrium_verdict(g)[1])
    if not _settled(base):
        problems.append("the run without error does not settle either (Fig. qdot, reference)")
    elif not settled:
        problems.append(f"the run without error settles (joints "
                        f"{base['joint_speed_windows']['end']:.0e} rad/s at the end): the "
                        f"drift comes with the error")
    holds = conditions and settled
    claim = Claim("Fig. sysfp090err", "with 30 / 15 deg errors in the measured contact "
                                      "orientations the grasp converges to a different "
                                      "equilibrium of the manifold", ours, holds,
                  "lines parallel and force at f_d with the error; the shift is what the run "
                  "measured" if holds else "; ".join(problems))
    return [claim], []


def _tactile(results: dict) -> tuple[list[Claim], list[str]]:
    t = results["tactile"]
    sensors = ("sensor1", "sensor2")
    rows = ["| pose component | sensor 1 MAE: paper | ours | sensor 2 MAE: paper | ours | "
            "range |", "|---|---|---|---|---|---|"]
    for key in PAPER_MAE["sensor1"]:
        lo, hi = t["sensor1"]["ranges"][key]
        rows.append(f"| {POSE_LABELS[key]} | {PAPER_MAE['sensor1'][key]:g} {UNITS[key]} | "
                    f"{t['sensor1']['mae'][key]:.3f} {UNITS[key]} | "
                    f"{PAPER_MAE['sensor2'][key]:g} {UNITS[key]} | "
                    f"{t['sensor2']['mae'][key]:.3f} {UNITS[key]} | {hi - lo:g} {UNITS[key]} |")
    above = [f"sensor {s[-1]} {POSE_LABELS[k]} {t[s]['mae'][k]:.3f} {UNITS[k]}"
             for s in sensors for k in PAPER_ACCURACY if t[s]["mae"][k] >= PAPER_ACCURACY[k]]
    worse = [f"sensor {s[-1]} {POSE_LABELS[k]}" for s in sensors for k in PAPER_MAE[s]
             if t[s]["mae"][k] > PAPER_MAE[s][k]]
    accuracy = Claim(
        "Table tbl:performance", "MAE typically below 0.1 mm and 0.5 deg (z / roll / pitch: "
                                 "sensor 1 0.05 / 0.22 / 0.18, sensor 2 0.08 / 0.45 / 0.38)",
        "; ".join(f"sensor {s[-1]}: {t[s]['mae']['z_mm']:.3f} mm, {t[s]['mae']['roll_deg']:.3f}"
                  f" deg, {t[s]['mae']['pitch_deg']:.3f} deg ({t[s]['n_test']} held-out presses, "
                  f"seed {t[s]['test_seed']}; weights {t[s]['weights']})" for s in sensors),
        not above,
        ("below the paper's bounds" if not above else "at or above 0.1 mm / 0.5 deg: "
         + ", ".join(above))
        + ("; " + ("below the paper's own numbers on every component" if not worse else
                   "above the paper's number for " + ", ".join(worse)))
        + "".join(_retrained_note(s, t[s]) for s in sensors if "shipped_mae" in t[s])
        + ". Our presses are rendered (pinch_drake/tactile/render.py): a flat indenter at "
          "exactly the labelled pose with per-frame camera noise, without a real TacTip's gel "
          "hysteresis, lighting drift or the robot arm's pose error")
    o = {s: t[s]["outliers"] for s in sensors}
    shallow = all(o[s]["worst_shallow_fraction"] > 0.5 for s in sensors)
    outliers = Claim(
        "Fig. fig5", "the outliers are caused by little or no contact (small z)",
        "; ".join(f"sensor {s[-1]}: {100 * o[s]['worst_shallow_fraction']:.0f} % of the "
                  f"{o[s]['worst']} worst presses are shallower than "
                  f"{o[s]['shallow_below_mm']:.2f} mm (a quarter of the range; 25 % by chance), "
                  f"MAE there {o[s]['mae_shallow']['roll_deg']:.2f} / "
                  f"{o[s]['mae_shallow']['pitch_deg']:.2f} deg roll / pitch vs "
                  f"{o[s]['mae_deeper']['roll_deg']:.2f} / {o[s]['mae_deeper']['pitch_deg']:.2f} "
                  f"deeper" for s in sensors), shallow,
        "most of the worst predictions are shallow presses" if shallow else
        "the worst predictions are not concentrated at small depths")
    rows += ["", "| sensor | weights | training | best validation MSE | e_SSIM contact threshold, "
                 "error rate | latency (processing + inference, one thread) |",
             "|---|---|---|---|---|---|"]
    for s in sensors:
        tr, c, lat = t[s]["training"], t[s]["contact"], t[s]["latency_ms"]
        rows.append(f"| {s[-1]} | {t[s]['weights']} | {tr['epochs']} epochs on "
                    f"{t[s]['train_presses']} presses, {tr['train_time_s'] / 60:.1f} min, "
                    f"{tr['threads']} thread ({tr['stopped']}) | {t[s]['best_val_loss']:.2e} | "
                    f"{c['e_ssim_threshold']:.4f}, {100 * c['error_rate']:.2f} % | "
                    f"{lat['median']:.2f} ms median, {lat['p99']:.2f} ms p99 |")
        if "shipped_mae" in t[s]:
            m = t[s]["shipped_mae"]
            rows.append(f"| {s[-1]} | shipped, on the same presses | | | | MAE "
                        f"{m['z_mm']:.3f} mm, {m['roll_deg']:.3f} deg, {m['pitch_deg']:.3f} deg |")
    return [accuracy, outliers], rows


def _retrained_note(sensor: str, t: dict) -> str:
    """The retrained network against the shipped one on the same presses, and how its training
    ended (a time cap ends it early on a loaded machine)."""
    ours, shipped, tr = t["mae"], t["shipped_mae"], t["training"]
    return (f"; sensor {sensor[-1]} retrained / shipped on the same presses: "
            + ", ".join(f"{ours[k]:.3f} / {shipped[k]:.3f} {UNITS[k]}" for k in UNITS)
            + f", the retraining ran {tr['epochs']} epochs ({tr['stopped']})")


def _deepcnn(results: dict) -> tuple[list[Claim], list[str]]:
    d = results["deepcnn"]
    paper, ours = d["paper"], d["ours"]
    rows = ["| hyperparameter | paper | ours, sensor 1 | ours, sensor 2 |", "|---|---|---|---|",
            "| hidden layer activation | eLU | ELU | ELU |"]
    for label, field in DEEPCNN_ROWS:
        rows.append(f"| {label} | {paper[field]:g} | {ours['sensor1'][field]:g} | "
                    f"{ours['sensor2'][field]:g} |" if not isinstance(paper[field], str) else
                    f"| {label} | {paper[field]} | {ours['sensor1'][field]} | "
                    f"{ours['sensor2'][field]} |")
    differ = [label for label, field in DEEPCNN_ROWS[:8] if paper[field] != ours["sensor1"][field]]
    step = d["training_step"]
    paper_per_image = step["paper_s"] / step["paper_batch"]
    ours_per_image = step["ours_s"] / step["ours_batch"]
    n = d["train_images"]
    claim = Claim(
        "Table tbl:deepcnn", "5 conv layers of 256 kernels, 2 dense layers of 64, dropout "
                             "0.01, L1 1e-4, L2 1e-2, batch 16 (optimised by Bayesian search)",
        f"{ours['sensor1']['conv_layers']} conv layers of {ours['sensor1']['filters']} kernels "
        f"({ours['sensor1']['downsample']}), {ours['sensor1']['dense_layers']} dense of "
        f"{ours['sensor1']['dense_units']}, dropout {ours['sensor1']['dropout']:.3g}, L1 "
        f"{ours['sensor1']['l1']:.1e}, L2 {ours['sensor1']['l2']:.1e}, batch "
        f"{ours['sensor1']['batch_size']} (models/tactile/tune.json: a TPE search on this CPU)",
        None,
        f"{len(differ)} of the table's 8 numbers differ. Measured here, one training step on one "
        f"CPU thread costs {paper_per_image:.2f} s per image for the paper's network "
        f"({step['paper_batch']} images) and {1e3 * ours_per_image:.1f} ms for ours: an epoch "
        f"of {n} images would take {paper_per_image * n / 3600:.1f} h against "
        f"{ours_per_image * n:.0f} s (the paper trained on a GTX 1660 GPU)")
    return [claim], rows


def _perturbation(results: dict) -> tuple[list[Claim], list[str]]:
    r = results["perturbation"]
    rows = ["| push | on | start | size, direction (hand frame) | peak joint speed | back below "
            f"{r['recovery_threshold_rad_s']:g} rad/s | recovered |", "|---|---|---|---|---|---|---|"]
    for k, p in enumerate(r["pulses"]):
        back = "-" if p["recovery_time_s"] is None else f"{p['recovery_time_s']:.2f} s after it"
        peak = "-" if p["peak_joint_speed"] is None else f"{p['peak_joint_speed']:.2e} rad/s"
        rows.append(f"| {k + 1} | finger {p['finger']}, {p['body']} | {p['start_s']:g} s | "
                    f"{p['magnitude_N']:g} N for {p['end_s'] - p['start_s']:.2f} s along "
                    f"[{', '.join(f'{x:.2g}' for x in p['direction'])}] | {peak} | {back} | "
                    f"{'yes' if p['recovered'] else 'no'} |")
    before, after = r["equilibrium_before"], r["equilibrium_after"]
    ours = (f"{r['scenario']} on the sim station, {len(r['pulses'])} pushes: recovered "
            + ", ".join("yes" if ok else "no" for ok in r["recovered"])
            + f"; grasp {'broken' if r['grasp_broken'] else 'kept'}; at the end force error "
            f"{100 * after['force_error_rel']:.2f} %, t1t2 vs c1c2 {after['parallel_angle_deg']:.3f}"
            f" deg, joints {after['joint_speed_max']:.1e} rad/s (before the first push "
            f"{100 * before['force_error_rel']:.2f} %, {before['parallel_angle_deg']:.3f} deg, "
            f"{before['joint_speed_max']:.1e} rad/s); object moved "
            f"{r['object_pose_change']['position_mm']:.2f} mm, "
            f"{r['object_pose_change']['rotation_deg']:.2f} deg")
    holds = r["verdict"] == "PASS"
    claim = Claim("Fig. perturbation", "after a large and a smaller push on the right finger "
                                       "the joint velocities return to zero: the grasp "
                                       "converges to an equilibrium again", ours, holds,
                  ("the joints came back to rest after each push and the grasp ends on the "
                   "equilibrium manifold" if holds else "; ".join(r["reasons"]))
                  + ". The paper pushed the hardware by hand (forces not given); ours are "
                    "simulated force pulses on the finger's link (table above)")
    return [claim], rows


def _image(results: dict, key: str, alt: str) -> str:
    return f"![{alt}]({results['figures'][key]})" if key in results["figures"] else ""


def claims(results: dict) -> list[Claim]:
    """Every claim, in the order RESULTS.md lists them."""
    out = []
    for section in (_sys00, _appendix, _frame_error, _tactile, _perturbation, _deepcnn):
        out += section(results)[0]
        if section is _sys00:
            out += _qdot(results)
    return out


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def _claim_table(items: list[Claim]) -> list[str]:
    rows = ["| paper | ours (this run) | verdict | difference explained |", "|---|---|---|---|"]
    rows += [f"| {_cell(c.paper)} | {_cell(c.ours)} | {c.verdict} | {_cell(c.why)} |"
             for c in items]
    return rows


def _header(results: dict) -> list[str]:
    r = results["run"]
    mode = ("`--quick`: every simulation shortened to "
            f"{results['plan']['duration']:g} s, the shipped tactile weights"
            if results["plan"]["quick"] else
            "the full run: every scenario for its own duration, tactile networks "
            + ("retrained from freshly collected presses"
               if results["plan"]["tactile"] == "retrain" else "shipped"))
    lines = [
        "# Reproduction of Psomopoulou et al., RA-L 2021, in simulation", "",
        f"`{r['command']}`: {mode}. Run on {r['started_utc']} UTC, {r['cpu']}, commit "
        f"{r['commit']}; wall time {r['wall_time_s'] / 60:.1f} min; load average "
        f"{', '.join(f'{x:.2f}' for x in r['load_average_start'])} at the start, "
        f"{', '.join(f'{x:.2f}' for x in r['load_average_end'])} at the end.", ""]
    if results["plan"]["quick"]:
        lines += ["**A quick run.** The paper's claims are about grasps run to their equilibrium; "
                  "with runs this short, 'does not hold' mostly means 'not yet'. Run without "
                  "`--quick` to reproduce them.", ""]
    lines += ["Every number below is measured in this run: forces from the plant's contact "
              "results, angles from the simulated poses, MAE on presses rendered for this run. "
              "Verdicts use the scenarios' convergence criteria (`pinch_drake/scenario.py`); a "
              f"grasp counts as settled when its joints end below {AT_REST:g} rad/s or slow by "
              f"{1 / DECAY:g}x between the run's sixth and last tenth.", ""]
    return lines


def results_markdown(results: dict) -> str:
    """RESULTS.md."""
    sys00_claims, sys00_rows = _sys00(results)
    qdot_claims = _qdot(results)
    appendix_claims, appendix_rows = _appendix(results)
    fe_claims, _ = _frame_error(results)
    tactile_claims, tactile_rows = _tactile(results)
    perturbation_claims, perturbation_rows = _perturbation(results)
    deepcnn_claims, deepcnn_rows = _deepcnn(results)
    everything = (sys00_claims + qdot_claims + appendix_claims + fe_claims + tactile_claims
                  + perturbation_claims)
    lines = _header(results) + ["## Summary", "", "| result | paper | verdict |", "|---|---|---|"]
    lines += [f"| {c.result} | {_cell(c.paper)} | {c.verdict} |"
              for c in everything + deepcnn_claims]
    lines += ["", "## Fig. sys00: initial and final configurations", "",
              _image(results, "sys00", "Fig. sys00"), "",
              "Rendered from the sim station's runs (Drake MultibodyPlant, compliant point "
              "contact): finger links, tip spheres (r = 15 mm), the object, t1t2 (black) and "
              "c1c2 (red, from the contact results) at the first and the last sample.", ""]
    lines += sys00_rows + [""] + _claim_table(sys00_claims)
    lines += ["", "## Fig. qdot: the trapezoid's time responses", "",
              _image(results, "qdot", "Fig. qdot, sim station") + " "
              + _image(results, "qdot_reference", "Fig. qdot, reference station"), "",
              "Left: the sim station; right: the reference station (the paper's model, "
              "continuous-time controller).", ""]
    lines += _claim_table(qdot_claims)
    lines += ["", "## Appendix: passivity and the equilibrium (reference station)", "",
              "`verify-passivity` on each object's reference run (V, W, e(t) = V - V0 + int W, "
              "the equilibrium conditions and the linearisation at the final state).", ""]
    lines += appendix_rows + [""] + _claim_table(appendix_claims)
    lines += ["", "## Fig. sysfp090err: contact-orientation errors", "",
              _image(results, "sysfp090err", "Fig. sysfp090err"), "",
              "`experiment frame-error` on the reference station: the trapezoid without error "
              "(its run above) and with the measured contact surfaces turned by "
              f"{results['frame_error']['errors_deg'][0]:g} and "
              f"{results['frame_error']['errors_deg'][1]:g} deg about t_y, so that the fingers "
              "'feel' a cube; the equilibrium conditions are evaluated on the true frames.", ""]
    lines += _claim_table(fe_claims)
    lines += ["", "## Fig. fig5 and Table tbl:performance: tactile pose networks", "",
              _image(results, "fig5_sensor1", "Fig. fig5, sensor 1"), "",
              _image(results, "fig5_sensor2", "Fig. fig5, sensor 2"), "",
              _tactile_source(results), ""]
    lines += tactile_rows + [""] + _claim_table(tactile_claims)
    lines += ["", "## Table tbl:deepcnn: the network's hyperparameters", ""]
    lines += deepcnn_rows + [""] + _claim_table(deepcnn_claims)
    lines += ["", "## Fig. perturbation: pushes on a finger of a settled grasp", "",
              _image(results, "perturbation", "Fig. perturbation"), "",
              "`experiment perturbation` (pinch_drake/analysis/perturbation.py): force pulses on "
              "a finger of a grasp on the sim station; recovery is the joint speeds back below "
              "the convergence criterion within the recovery window after each push.", ""]
    lines += perturbation_rows + [""] + _claim_table(perturbation_claims)
    lines += ["", "## Not reproduced here", "",
              "Figs. fig1 and real (photographs of the Shadow Modular Grasper holding household "
              "objects), fig2 (the data-collection rig) and fig3 (the block diagram) are not "
              "simulation results. The hardware's 10 N grasps are simulated by `sim_smg_cube`; the "
              "real-time deploy path is `pinch-drake hardware` / `fake-hand` (README).", "",
              "## Step wall times", "", "| step | wall time |", "|---|---|"]
    lines += [f"| {name} | {seconds:.0f} s |"
              for name, seconds in results["step_wall_time_s"].items()]
    return "\n".join(lines) + "\n"


def _tactile_source(results: dict) -> str:
    if results["plan"]["tactile"] == "retrain":
        presses = results["tactile"]["sensor1"]["train_presses"]
        return (f"'From scratch' here: each sensor's {presses} training presses are rendered again "
                "with the recipe recorded beside the shipped weights (models/tactile/sensor<i>."
                "json: seed, ranges, renderer) and the network is retrained with its recorded "
                "hyperparameters, seed and time cap on one thread; the hyperparameter search "
                "itself (models/tactile/tune.json) is not rerun. The retrained weights are in "
                "`tactile/`. The test presses are rendered afresh on the held-out seed; the "
                "shipped networks are scored on the same presses for comparison.")
    return ("The shipped networks (models/tactile/sensor<i>.pt; their training curves are the "
            "recorded ones) scored on test presses rendered afresh in this run on the held-out "
            "seed. The full run retrains them instead.")
