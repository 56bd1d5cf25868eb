#!/usr/bin/env python
"""Every plant option tried for issue #12, on one scenario's closed loop, one after the other.

    python benchmarks/bench_plant_options.py [--scenario NAME] [--duration S] [--wall-limit S]
                                             [--options A,B,..] [--json FILE]

Each option is a set of scenario overrides (OPTIONS): the discrete SAP and lagged plants at 0.1
and 1 ms, and the continuous plant (``plant.time_step: 0``, Stribeck friction) under Drake's
implicit integrators. Each run is ``simulate``'s closed loop (make_simulator, 0.05 s chunks); a run
still short of ``--duration`` after ``--wall-limit`` wall seconds is stopped between chunks and
recorded as not finished, with the sim time it reached. Recorded per option: wall and CPU time
(``time.process_time``), both real-time factors, the integrator's step and derivative counts, and
at the end of the run the slip speed of each contact, the largest joint speed and the failed
convergence criteria (analysis.metrics). The first option, today's default plant, is the
baseline the others are compared with (``rtf_cpu_vs_default``). The figures are measurements:
the exit status is 0 whatever they are.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.diagram import build_closed_loop
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario, perturbed
from pinch_drake.simulation import SimulationError, collect, make_simulator

CONTINUOUS = ("plant.time_step=0", "plant.stiction_tolerance=1e-5")


def _continuous(scheme: str, accuracy: float = 1e-3, max_step: float = 1e-3,
                error_control: bool = True) -> tuple[str, ...]:
    return (*CONTINUOUS, f"simulator.integration_scheme={scheme}",
            f"simulator.accuracy={accuracy:g}", f"simulator.max_step_size={max_step:g}",
            f"simulator.use_error_control={str(error_control).lower()}")


OPTIONS = {
    "discrete_lagged_0.1ms (default)": (),
    "discrete_sap_0.1ms": ("plant.discrete_contact_approximation=sap",),
    "discrete_lagged_1ms": ("plant.time_step=0.001",),
    "discrete_sap_1ms": ("plant.time_step=0.001", "plant.discrete_contact_approximation=sap"),
    "continuous_implicit_euler": _continuous("implicit_euler"),
    "continuous_implicit_euler_fixed_1ms": _continuous("implicit_euler", error_control=False),
    "continuous_implicit_euler_acc1e-2": _continuous("implicit_euler", accuracy=1e-2),
    "continuous_radau1": _continuous("radau1"),
    "continuous_radau3": _continuous("radau3"),
    "continuous_velocity_implicit_euler": _continuous("velocity_implicit_euler"),
}


def run_option(name: str, overrides, duration: float, wall_limit: float) -> dict:
    scenario = perturbed(load_scenario(name, list(overrides)))
    loop = build_closed_loop(resolve(scenario))
    simulator = make_simulator(loop)
    context = simulator.get_context()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    error = None
    try:
        simulator.Initialize()
        while context.get_time() < duration and time.perf_counter() - wall0 < wall_limit:
            simulator.AdvanceTo(min(duration, context.get_time() + 0.05))
    except (RuntimeError, SimulationError) as e:
        error = str(e).strip().splitlines()[0]
    wall, cpu = time.perf_counter() - wall0, time.process_time() - cpu0
    t = context.get_time()
    integrator = simulator.get_integrator()
    out = {"overrides": list(overrides), "sim_time_s": t, "finished": t >= duration - 1e-9,
           "error": error, "wall_s": wall, "cpu_s": cpu, "rtf": t / wall, "rtf_cpu": t / cpu,
           "integrator_steps": integrator.get_num_steps_taken(),
           "derivative_evaluations": integrator.get_num_derivative_evaluations()}
    if t > 0.01 and error is None:
        m = compute_metrics(collect(loop, context, wall))
        out.update(slip_speed_m_s=m["slip_speed_m_s"],
                   final_joint_speed_max=m["final_joint_speed_max"],
                   final_object_speed=m["final_object_speed"], converged=m["converged"],
                   failed_criteria=m["failed_criteria"])
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--scenario", default="sim_trapezoid")
    parser.add_argument("--duration", type=float, default=3.0, metavar="S",
                        help="sim seconds per option (default 3)")
    parser.add_argument("--wall-limit", type=float, default=120.0, metavar="S",
                        help="stop an option after S wall seconds (default 120)")
    parser.add_argument("--options", default=",".join(OPTIONS), metavar="A,B,..",
                        help="comma-separated option names (default: all)")
    parser.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    args = parser.parse_args(argv)
    names = [n for n in args.options.split(",") if n]
    unknown = [n for n in names if n not in OPTIONS]
    if unknown:
        parser.error(f"--options: unknown {', '.join(unknown)} (choose from {', '.join(OPTIONS)})")
    load_before = os.getloadavg()
    print(f"bench_plant_options: {args.scenario}, {args.duration:g} sim s per option, wall limit "
          f"{args.wall_limit:g} s, load {load_before[0]:.1f}", flush=True)
    results = {}
    for option in names:
        r = results[option] = run_option(args.scenario, OPTIONS[option], args.duration,
                                          args.wall_limit)
        r["loadavg_1min_after"] = os.getloadavg()[0]
        slip = ", ".join(f"{v:.1e}" for v in r.get("slip_speed_m_s", []))
        state = "" if r["finished"] else f" NOT FINISHED (t = {r['sim_time_s']:.2f} s)"
        print(f"  {option:<38} rtf {r['rtf']:.3f} cpu {r['rtf_cpu']:.3f}; slip [{slip}] m/s; "
              f"joints {r.get('final_joint_speed_max', float('nan')):.1e} rad/s; "
              f"{r['integrator_steps']} steps, {r['derivative_evaluations']} derivatives"
              f"{state}{'; ' + r['error'] if r['error'] else ''}", flush=True)
    base = next(iter(results.values()))
    for r in results.values():
        r["rtf_cpu_vs_default"] = r["rtf_cpu"] / base["rtf_cpu"]
    load_after = os.getloadavg()
    print(f"  load {load_before[0]:.1f} -> {load_after[0]:.1f}")
    if args.json:
        with open(args.json, "w") as f:
            json.dump({"scenario": args.scenario, "duration_s": args.duration,
                       "wall_limit_s": args.wall_limit, "baseline": names[0],
                       "options": results, "cpu_count": os.cpu_count(),
                       "loadavg_1min_before_after": [load_before[0], load_after[0]]}, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    sys.exit(main())
