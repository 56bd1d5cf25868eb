#!/usr/bin/env python
"""verify-passivity on every bundled object, both stations, full scenario duration.

    python benchmarks/bench_passivity.py [--json FILE] [--duration S] [--stations reference sim]
                                         [--scenarios sim_cube ...]

Prints one line per run (verdict, energy residual, drift, equilibrium, eigenvalues, reasons) and
writes every run's verify-passivity report under its "<scenario>/<station>" key. The exit status
is 0 whatever the verdicts: they are the measurement.
"""

from __future__ import annotations

import argparse

from pinch_drake.analysis.passivity import verify_passivity
from pinch_drake.output import write_json
from pinch_drake.scenario import load_scenario

SCENARIOS = ("sim_cube", "sim_trapezoid", "sim_sphere", "sim_ellipsoid")


def line(report: dict) -> str:
    eq = report["equilibrium"]
    energy = (f"|e| {report['energy_residual_rel']:.1e} V0" if report["station"] == "reference"
              else f"created {report['contact']['energy_created_rel']:.1e} V0")
    eig = ("" if report["eig_max_real"] is None else
           f" eig {report['eig_max_real']:.1e}, zero {report['zero_eigs']}/"
           f"{report['equilibrium_manifold_dim']}")
    return (f"{report['scenario']:14s} {report['station']:9s} {report['verdict']}  {energy}, "
            f"drift {report['constraint_drift_max']:.1e} m, parallel "
            f"{eq['parallel_angle_deg']:.3f} deg, force {100 * eq['force_error_rel']:.3f} %, "
            f"beta {eq['beta_residual_deg']:.3f} deg, joints "
            f"{report['final_joint_speed_max']:.1e} rad/s{eig}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--duration", type=float, help="default: each scenario's (30 s)")
    parser.add_argument("--stations", nargs="+", default=["reference", "sim"])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS))
    args = parser.parse_args()
    reports = {}
    for name in args.scenarios:
        for station in args.stations:
            result = verify_passivity(load_scenario(name), station, args.duration, progress=False)
            reports[f"{name}/{station}"] = result.report
            print(line(result.report), flush=True)
            for reason in result.reasons:
                print(f"    {reason}")
    if args.json:
        write_json(args.json, reports)


if __name__ == "__main__":
    main()
