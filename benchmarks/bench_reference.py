#!/usr/bin/env python
"""Speed of the reference station (the paper's rigid rolling model) in closed loop, cube scenario.

    python benchmarks/bench_reference.py [--json FILE] [--duration S]

Each run is ``pinch_drake.simulation.simulate`` (the harness of ``pinch-drake simulate``), wall time
from ``time.perf_counter`` around the simulation only, CPU time from ``time.process_time``:

reference_rtf / reference_rtf_cpu
    the reference station with the scenario's controller (1 kHz, torques held in between), as
    ``build_closed_loop(scenario, "reference")`` runs it.
reference_continuous_rtf / ..._cpu
    the same with the continuous-time controller (``control_period`` 0), as verify-passivity runs
    it (its DissipationMeter included).
sim_rtf / sim_rtf_cpu
    the sim station (MultibodyPlant, 0.1 ms steps) on the same scenario, for comparison.

The figures are measurements: the exit status is 0 whatever they are.
"""

from __future__ import annotations

import argparse
import copy
import time

from pinch_drake.output import write_json
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate


def timed(scenario, duration: float, **options) -> dict:
    cpu = time.process_time()
    log = simulate(scenario, duration, progress=False, **options)
    cpu = time.process_time() - cpu
    return {"rtf": duration / log.wall_time_s, "rtf_cpu": duration / cpu}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[1])
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--duration", type=float, default=5.0)
    args = parser.parse_args()
    scenario = load_scenario("sim_cube")
    continuous = copy.deepcopy(scenario)
    continuous.controller.control_period = 0.0
    runs = {"reference": timed(scenario, args.duration, station_kind="reference"),
            "reference_continuous": timed(continuous, args.duration, station_kind="reference",
                                          meter=True),
            "sim": timed(scenario, args.duration)}
    figures = {"scenario": scenario.name, "duration_s": args.duration}
    for name, run in runs.items():
        figures[f"{name}_rtf"] = run["rtf"]
        figures[f"{name}_rtf_cpu"] = run["rtf_cpu"]
        print(f"{name:22s} real-time factor {run['rtf']:.2f} (CPU time: {run['rtf_cpu']:.2f})")
    if args.json:
        write_json(args.json, figures)


if __name__ == "__main__":
    main()
