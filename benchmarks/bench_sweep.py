"""Sweep throughput and what a 1 ms run costs in accuracy.

    python benchmarks/bench_sweep.py full [--spec diagrams/sweeps/robustness_500.yaml]
                                          [--out DIR] [--workers 2] [--json FILE]
    python benchmarks/bench_sweep.py speedup [--runs 40] [--json FILE]
    python benchmarks/bench_sweep.py step-check --out DIR [--per-object 4] [--json FILE]

``full`` runs the spec through `pinch-drake sweep` (resuming into --out if it was stopped) and
records the time, runs/s, the summary and the machine's load. ``speedup`` runs the spec's first
--runs runs into fresh folders with 1 worker, then with 2, and reports the ratio of the wall
times. ``step-check`` reruns the first --per-object draws of each object of the full sweep in
--out at the scenarios' 0.1 ms plant step and compares each run's verdict with its 1 ms one,
under the spec's criteria and under issue #2's own (reclassified from the final figures).
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import json
import os
import platform
import shutil
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
SPEC = ROOT / "diagrams" / "sweeps" / "robustness_500.yaml"


def machine() -> dict:
    return {"load_average": list(os.getloadavg()), "cpus": os.cpu_count(),
            "python": platform.python_version(), "nice": os.nice(0)}


def full(args) -> dict:
    from pinch_drake.cli import main as cli

    out = Path(args.out)
    summary_file = out / "bench_summary.json"
    before = machine()
    start = time.perf_counter()
    code = cli(["sweep", str(args.spec), "--workers", str(args.workers), "--out", str(out),
                "--json", str(summary_file)])
    wall = time.perf_counter() - start
    if code != 0:
        raise SystemExit(f"sweep exited {code}")
    summary = json.loads(summary_file.read_text())
    for name in ("factors.png", "failure_region.png"):
        shutil.copyfile(out / name, RESULTS / f"sweep_500_{name}")
    invocation = summary.pop("invocation")
    invocation.pop("ran_run_ids")
    return {"spec": str(Path(args.spec).relative_to(ROOT)), "workers": args.workers,
            "command_wall_time_s": wall, "invocation": invocation,
            "machine_before": before, "machine_after": machine(),
            "run_wall_time_s": _run_times(out, summary),
            "summary": summary}


def _run_times(out: Path, summary: dict) -> dict:
    import numpy as np

    times = [json.loads(p.read_text())["timing"]["run_wall_time_s"]
             for p in (out / "runs").glob("[!.]*.json")]
    return {"median": float(np.median(times)), "p90": float(np.percentile(times, 90)),
            "sum": float(np.sum(times)), "runs": len(times)}


def speedup(args) -> dict:
    from pinch_drake.sweep.runner import run_sweep
    from pinch_drake.sweep.spec import expand, load_spec

    spec, base = load_spec(args.spec)
    out = {"spec": str(Path(args.spec).relative_to(ROOT)), "runs": args.runs, "by_workers": {}}
    for workers in (1, 2):
        with tempfile.TemporaryDirectory() as folder:
            tasks = expand(spec, base, Path(folder) / "objects")[:args.runs]
            before = machine()
            done = run_sweep(tasks, Path(folder), workers, progress=sys.stderr.isatty())
            out["by_workers"][str(workers)] = {
                "wall_time_s": done["wall_time_s"], "runs_per_s": done["runs_per_s"],
                "ran": len(done["ran"]), "machine_before": before, "machine_after": machine()}
            print(f"{workers} worker(s): {args.runs} runs in {done['wall_time_s']:.1f} s "
                  f"({done['runs_per_s']:.3f} runs/s), load {before['load_average'][0]:.2f}",
                  flush=True)
    w = out["by_workers"]
    out["speedup_2_vs_1"] = w["1"]["wall_time_s"] / w["2"]["wall_time_s"]
    return out


def step_check(args) -> dict:
    from pinch_drake.scenario import ConvergenceCriteria
    from pinch_drake.sweep.runner import RunStore, run_sweep
    from pinch_drake.sweep.spec import expand, load_spec

    spec, base = load_spec(args.spec)
    coarse = [t for t in expand(spec, base, Path(args.out) / "objects")
              if t.params["sample"] < args.per_object]
    fine_spec = dc.replace(spec, plant_time_step=1e-4)
    fine = [t for t in expand(fine_spec, base, Path(args.out) / "objects")
            if t.params["sample"] < args.per_object]
    records = {t.run_id: r for t, r in zip(coarse, RunStore(Path(args.out)).load(
        t.run_id for t in coarse))}
    if len(records) != len(coarse):
        raise SystemExit(f"{args.out} lacks some of the 1 ms runs: run `full` first")
    folder = Path(args.out) / "step_check_0.1ms"
    folder.mkdir(exist_ok=True)
    before = machine()
    done = run_sweep(fine, folder, args.workers, progress=sys.stderr.isatty())
    fine_records = RunStore(folder).load(t.run_id for t in fine)
    criteria = {"spec": spec.convergence or base.convergence, "issue_2": ConvergenceCriteria()}
    pairs = []
    for t1, t2, r2 in zip(coarse, fine, fine_records):
        r1 = records[t1.run_id]
        assert t1.params == t2.params
        pairs.append({"params": t1.params, "status_1ms": r1["status"],
                      "status_0.1ms": r2["status"],
                      **{f"converged_{name}_{step}": verdict(r, c)
                         for name, c in criteria.items()
                         for step, r in (("1ms", r1), ("0.1ms", r2))}})
    agreement = {}
    for name in criteria:
        same = [p[f"converged_{name}_1ms"] == p[f"converged_{name}_0.1ms"] for p in pairs]
        agreement[name] = {
            "agree": int(sum(same)), "runs": len(pairs),
            "converged_1ms": int(sum(p[f"converged_{name}_1ms"] for p in pairs)),
            "converged_0.1ms": int(sum(p[f"converged_{name}_0.1ms"] for p in pairs))}
    return {"spec": str(Path(args.spec).relative_to(ROOT)), "per_object": args.per_object,
            "criteria": {k: dc.asdict(v) for k, v in criteria.items()},
            "agreement": agreement, "wall_time_s_0.1ms": done["wall_time_s"],
            "machine_before": before, "machine_after": machine(), "runs": pairs}


def verdict(record: dict, c) -> bool:
    """Converged under criteria ``c``, from the run's final figures (as compute_metrics judges:
    every criterion holds at the last sample, and no contact was lost)."""
    m = record["metrics"]
    if m is None or record["status"] in ("contact_lost", "diverged", "error"):
        return False
    return (m["force_error_rel"] <= c.force_error_rel
            and m["parallel_angle_deg"] <= c.parallel_angle_deg
            and m["final_joint_speed_max"] <= c.joint_speed
            and m["final_object_speed"]["linear"] <= c.object_linear_speed
            and m["final_object_speed"]["angular"] <= c.object_angular_speed
            and m["beta_residual_deg"]["psi"] <= c.beta_residual_deg
            and m["beta_residual_deg"]["phi"] <= c.beta_residual_deg)


def main() -> int:
    from pinch_drake.output import write_json

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("what", choices=("full", "speedup", "step-check"))
    parser.add_argument("--spec", default=str(SPEC))
    parser.add_argument("--out", default="/tmp/sweep_robustness_500")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--runs", type=int, default=40)
    parser.add_argument("--per-object", type=int, default=4)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    result = {"full": full, "speedup": speedup, "step-check": step_check}[args.what](args)
    name = {"full": "sweep_500", "speedup": "sweep_speedup", "step-check": "sweep_step_check"}
    write_json(args.json or str(RESULTS / f"{name[args.what]}.json"), result)
    return 0


if __name__ == "__main__":
    sys.exit(main())
