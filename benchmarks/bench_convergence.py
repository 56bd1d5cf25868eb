"""Full-length convergence runs: each object from its bundled start and from seeded jittered starts.

    python benchmarks/bench_convergence.py [--seeds 20] [--tip-jitter M] [--object-jitter-deg D]
                                           [--workers 2] [--json FILE] [--runs FILE]

The jittered starts move each tip target by up to --tip-jitter on each axis (default 3 mm: the
joint angles change by up to ~0.1 rad, the tips stay in contact) and, with --object-jitter-deg,
also tilt the object.
Prints, per object, how many runs meet issue #2's criteria within the scenario's duration, the
settle times, and for every run that does not, which criteria fail at the end. Every figure comes
from `compute_metrics` on the logged run. ``--runs`` appends one JSON line per finished run.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed

import numpy as np

from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import SimulationError, simulate

OBJECTS = ("sim_cube", "sim_trapezoid", "sim_sphere")


def run_one(name: str, seed: int | None, duration: float | None, tip_jitter: float,
            object_jitter_deg: float) -> dict:
    scenario = load_scenario(name)
    if seed is not None:
        scenario.seed = seed
        scenario.initial.tip_jitter = tip_jitter
        scenario.initial.object_jitter_deg = object_jitter_deg
    try:
        metrics = compute_metrics(simulate(scenario, duration=duration, progress=False))
    except SimulationError as e:
        metrics = {"converged": False, "error": str(e)}
    return {"object": name, "seed": seed, **metrics}


def summarize(name: str, runs: list[dict]) -> dict:
    """One object's runs: how many converged, settle times, the worst figures; printed."""
    ok = [r for r in runs if r["converged"]]
    settle = [r["settle_time_s"] for r in ok]
    nominal = next(r for r in runs if r["seed"] is None)
    s = {
        "runs": len(runs), "converged": len(ok),
        "seeds": sorted(r["seed"] for r in runs if r["seed"] is not None),
        "nominal": nominal,
        "settle_time_s": {"median": float(np.median(settle)) if settle else None,
                          "max": max(settle) if settle else None},
        "worst": {key: max(r[key] for r in runs if key in r)
                  for key in ("force_error_rel", "parallel_angle_deg", "final_joint_speed_max")},
        "not_converged": [{"seed": r["seed"], "why": r.get("failed_criteria", r.get("error"))}
                          for r in runs if not r["converged"]],
    }
    print(f"{name:14s} {s['converged']}/{s['runs']} converged; settle median "
          f"{s['settle_time_s']['median']} s, max {s['settle_time_s']['max']} s; nominal "
          f"settles at {nominal.get('settle_time_s')} s from "
          f"{nominal.get('initial_parallel_angle_deg', float('nan')):.1f} deg")
    for bad in s["not_converged"]:
        print(f"    seed {bad['seed']}: {bad['why']}")
    return s


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--objects", nargs="+", default=list(OBJECTS))
    parser.add_argument("--seeds", type=int, default=20)
    parser.add_argument("--seed-list", type=int, nargs="+", metavar="SEED",
                        help="run these seeds (and the bundled start) instead of 0..SEEDS-1")
    parser.add_argument("--duration", type=float, help="simulated s (default: the scenario's)")
    parser.add_argument("--tip-jitter", type=float, default=0.003, help="m (default 0.003)")
    parser.add_argument("--object-jitter-deg", type=float, default=0.0)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--runs", metavar="FILE", help="append one JSON line per run")
    parser.add_argument("--merge", metavar="FILE",
                        help="add these runs to FILE (a --json of the same jitter), replacing its "
                             "runs of the same object and seed, and rewrite its summary")
    args = parser.parse_args()

    seeds = args.seed_list or range(args.seeds)
    jobs = [(name, seed) for name in args.objects for seed in [None, *seeds]]
    start = time.perf_counter()
    results = []
    with ProcessPoolExecutor(args.workers) as pool:
        futures = [pool.submit(run_one, name, seed, args.duration, args.tip_jitter,
                               args.object_jitter_deg) for name, seed in jobs]
        for future in as_completed(futures):
            r = future.result()
            results.append(r)
            if args.runs:
                with open(args.runs, "a") as f:
                    f.write(json.dumps(r) + "\n")
            print(f"  {r['object']:14s} seed {str(r['seed']):4s} "
                  f"{'converged' if r['converged'] else 'NOT converged'}"
                  f"  settle {r.get('settle_time_s')}  {r.get('failed_criteria', r.get('error'))}",
                  flush=True)
    wall = time.perf_counter() - start
    print(f"\n{len(results)} runs in {wall:.0f} s with {args.workers} workers")
    header = {"tip_jitter_m": args.tip_jitter, "object_jitter_deg": args.object_jitter_deg}
    if args.merge:
        # A partial rerun: these runs replace the file's runs of the same object and seed.
        with open(args.merge) as f:
            previous = json.load(f)
        for key in header:
            if previous["summary"].get(key) != header[key]:
                print(f"--merge: {args.merge} has {key} {previous['summary'].get(key)}, this run "
                      f"{header[key]}", file=sys.stderr)
                return 2
        new = {(r["object"], r["seed"]) for r in results}
        results += [r for r in previous["runs"] if (r["object"], r["seed"]) not in new]
    names = sorted({r["object"] for r in results})
    summary = {**header, "last_run": {"wall_time_s": wall, "workers": args.workers,
                                      "objects": args.objects,
                                      "seeds": list(seeds)},
               "objects": {name: summarize(name, [r for r in results if r["object"] == name])
                           for name in names}}
    out = args.merge or args.json
    if out:
        with open(out, "w") as f:
            json.dump({"summary": summary, "runs": sorted(
                results, key=lambda r: (r["object"], -1 if r["seed"] is None else r["seed"]))},
                f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
