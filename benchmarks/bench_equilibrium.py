#!/usr/bin/env python
"""Where the continuous sim plant's grasp ends against the rigid reference station's (issue #12).

    python benchmarks/bench_equilibrium.py [--duration S] [--json FILE] [NAME ...]

For each scenario (default sim_cube, sim_trapezoid, sim_sphere): the same start simulated on the
reference station (the paper's rolling model) and on the sim station with the continuous plant
(CONTINUOUS overrides), and analysis.metrics.equilibrium_shift between their final states:
object position [mm] and orientation [deg], tip centres [mm]. Target: tips within 1 mm, object
within 1 deg (tests/test_sim_speed.py asserts it). Exit status 0 whatever the figures.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from pinch_drake.analysis.metrics import equilibrium_shift
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate

CONTINUOUS = ["plant.time_step=0", "simulator.integration_scheme=implicit_euler",
              "simulator.accuracy=1e-3", "simulator.max_step_size=1e-3"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("names", nargs="*", default=["sim_cube", "sim_trapezoid", "sim_sphere"])
    parser.add_argument("--duration", type=float, default=30.0)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    out = {"duration_s": args.duration, "overrides": CONTINUOUS,
           "loadavg_1min_before": os.getloadavg()[0], "scenarios": {}}
    for name in args.names:
        cpu = time.process_time()
        reference = simulate(load_scenario(name), args.duration, progress=False,
                             station_kind="reference")
        sim = simulate(load_scenario(name, CONTINUOUS), args.duration, progress=False)
        shift = out["scenarios"][name] = equilibrium_shift(reference, sim)
        shift["cpu_s"] = time.process_time() - cpu
        print(f"{name}: tips {shift['tip_positions_mm'][0]:.2f}, "
              f"{shift['tip_positions_mm'][1]:.2f} mm; object "
              f"{shift['object_position_mm']:.2f} mm, {shift['object_rotation_deg']:.2f} deg",
              flush=True)
    out["loadavg_1min_after"] = os.getloadavg()[0]
    if args.json:
        with open(args.json, "w") as f:
            json.dump(out, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
