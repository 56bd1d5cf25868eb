"""The `pinch-drake` command line."""

from __future__ import annotations

import argparse
import importlib
import sys
from pathlib import Path

from pinch_drake.output import (EXIT_FAILED, EXIT_USER_ERROR, UserError, write_atomically,
                               write_json)
from pinch_drake.resources import ResourceError
from pinch_drake.scenario import ScenarioError, load_scenario

def _summary(m: dict) -> str:
    verdict = "converged" if m["converged"] else "NOT converged"
    settle = "-" if m["settle_time_s"] is None else f"{m['settle_time_s']:.2f} s"
    f1, f2 = m["grasp_force_N"]
    return "\n".join([
        f"{m['scenario']}: {verdict} after {m['sim_time_s']:.2f} s simulated "
        f"({m['wall_time_s']:.1f} s wall, real-time factor {m['real_time_factor']:.2f})",
        f"  settle time            {settle}",
        f"  parallel angle t1t2/c1c2  {m['initial_parallel_angle_deg']:.2f} -> "
        f"{m['parallel_angle_deg']:.3f} deg",
        f"  grasp force (contact)  {f1:.3f} N, {f2:.3f} N (error {100 * m['force_error_rel']:.2f} %)",
        f"  joint speed max        {m['final_joint_speed_max']:.2e} rad/s",
        f"  object speed           {m['final_object_speed']['linear']:.2e} m/s, "
        f"{m['final_object_speed']['angular']:.2e} rad/s",
        f"  beta residuals         psi {m['beta_residual_deg']['psi']:.3f} deg, "
        f"phi {m['beta_residual_deg']['phi']:.3f} deg",
        f"  slip at the contacts   {m['slip_speed_m_s'][0]:.1e} m/s, {m['slip_speed_m_s'][1]:.1e} m/s",
    ] + _phase_lines(m) + _frame_error_lines(m["measured_frame_error_deg"]) + (
        [f"  not met                {', '.join(m['failed_criteria'])}"]
        if m["failed_criteria"] else []))


def _phase_lines(m: dict) -> list[str]:
    if "final_phase" not in m:
        return []
    if m["phase_switch_time_s"] is None:
        return [f"  phases                 never switched to grasping (final: {m['final_phase']})"]
    c1, c2 = m["contact_detected_s"]
    return [f"  phases                 contact at {c1:.3f} s, {c2:.3f} s; grasping from "
            f"{m['phase_switch_time_s']:.3f} s; {m['contact_losses']} re-closings; "
            f"final: {m['final_phase']}"]


def _frame_error_lines(errors) -> list[str]:
    if errors is None:
        return []
    return [f"  measured frames off    {errors[0]['final']:.2f} deg, {errors[1]['final']:.2f} deg "
            f"at the end (max {errors[0]['max']:.2f}, {errors[1]['max']:.2f}; mean "
            f"{errors[0]['mean']:.2f}, {errors[1]['mean']:.2f})"]


def cmd_simulate(args) -> int:
    from pinch_drake.analysis.equilibrium import equilibrium_series
    from pinch_drake.analysis.metrics import compute_metrics
    from pinch_drake.hand import scenario_hand
    from pinch_drake.simulation import SimulationError, simulate

    scenario = load_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be > 0 s, got {args.duration}")
    meshcat = None
    if args.meshcat or args.html:
        from pydrake.geometry import Meshcat, MeshcatParams

        meshcat = Meshcat(MeshcatParams(host="localhost"))
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
    try:
        log = simulate(scenario, duration=args.duration, meshcat=meshcat)
    except SimulationError as e:
        print(f"pinch-drake: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    metrics = compute_metrics(log)
    if metrics["contact_lost_at_s"] is not None:
        print(f"pinch-drake: {scenario.name}: a fingertip lost contact at "
              f"t = {metrics['contact_lost_at_s']:.3f} s; no results written", file=sys.stderr)
        return EXIT_FAILED
    print(_summary(metrics))
    if args.json:
        write_json(args.json, metrics)
    if metrics.get("final_phase") == "timed_out":
        print(f"pinch-drake: {scenario.name}: closing timed out: no contact on both fingertips "
              f"within phases.closing_timeout = {scenario.phases.closing_timeout:g} s; the joints "
              f"are held where they were", file=sys.stderr)
        return EXIT_FAILED
    if args.plot:
        from pinch_drake.analysis.plots import plot_time_responses

        eq = equilibrium_series(log.signals, scenario.controller.f_d, scenario_hand(scenario))
        write_atomically(args.plot, lambda tmp: plot_time_responses(log, eq, tmp))
    if args.html:
        html = meshcat.StaticHtml()
        write_atomically(args.html, lambda tmp: Path(tmp).write_text(html))
        print(f"Meshcat recording: {args.html}")
    if args.meshcat and sys.stdin.isatty():
        input(f"Meshcat still serving the recording at {meshcat.web_url()}; press Enter to exit.")
    return 0


# Each subsystem registers its own subcommands: add_commands(subparsers) sets `run` on each parser.
_COMMAND_MODULES: list[str] = [
    "pinch_drake.analysis.commands",
    "pinch_drake.tactile.commands",
    "pinch_drake.hardware.commands",
    "pinch_drake.reproduce.commands",
    "pinch_drake.sweep.commands",
]


def make_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="pinch-drake", description=__doc__)
    sub = parser.add_subparsers(dest="command", required=True)
    sim = sub.add_parser("simulate", help="run a scenario in closed loop and report the grasp")
    sim.add_argument("scenario", nargs="?", default="sim_cube",
                     help="a scenario YAML file or a bundled name (default: sim_cube)")
    sim.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    sim.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    sim.add_argument("--plot", metavar="FILE", help="write the time responses (Fig. qdot)")
    sim.add_argument("--meshcat", action="store_true", help="serve the live scene on localhost")
    sim.add_argument("--html", metavar="FILE", help="write a self-contained Meshcat recording")
    sim.set_defaults(run=cmd_simulate)
    for commands in _COMMAND_MODULES:
        importlib.import_module(commands).add_commands(sub)
    return parser


def main(argv=None) -> int:
    args = make_parser().parse_args(argv)
    try:
        return args.run(args)
    except (UserError, ScenarioError, ResourceError) as e:
        print(f"pinch-drake: error: {e}", file=sys.stderr)
        return EXIT_USER_ERROR


if __name__ == "__main__":
    sys.exit(main())
