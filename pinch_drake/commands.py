"""`pinch-drake simulate`: run a scenario in closed loop and report the grasp."""

from __future__ import annotations

import sys
from pathlib import Path

from pinch_drake.command_line import (add_quiet_argument, add_scenario_argument, check_outputs,
                                      load_scenario_argument, positive_seconds,
                                      progress_argument)
from pinch_drake.output import EXIT_FAILED, write_atomically, write_json


def add_commands(sub) -> None:
    sim = sub.add_parser("simulate", help="run a scenario in closed loop and report the grasp")
    add_scenario_argument(sim, default="sim_cube")
    sim.add_argument("--duration", type=positive_seconds,
                     help="simulated seconds (default: the scenario's)")
    sim.add_argument("--json", metavar="FILE", help="write the metrics as JSON")
    sim.add_argument("--plot", metavar="FILE", help="write the time responses (Fig. qdot)")
    sim.add_argument("--meshcat", action="store_true", help="serve the live scene on localhost")
    sim.add_argument("--html", metavar="FILE", help="write a self-contained Meshcat recording")
    add_quiet_argument(sim)
    sim.set_defaults(run=cmd_simulate)


def cmd_simulate(args) -> int:
    from pinch_drake.analysis.equilibrium import equilibrium_series
    from pinch_drake.analysis.metrics import compute_metrics
    from pinch_drake.analysis.summary import simulation_summary
    from pinch_drake.simulation import SimulationError, simulate

    scenario = load_scenario_argument(args)
    check_outputs(args, others={"html": (".html", ".htm")})
    meshcat = None
    if args.meshcat or args.html:
        from pydrake.geometry import Meshcat, MeshcatParams

        meshcat = Meshcat(MeshcatParams(host="localhost"))
        if args.meshcat:
            print(f"Meshcat: {meshcat.web_url()}", flush=True)
    try:
        log = simulate(scenario, duration=args.duration, meshcat=meshcat,
                       progress=progress_argument(args))
    except SimulationError as e:
        print(f"pinch-drake: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    metrics = compute_metrics(log)
    if metrics["contact_lost_at_s"] is not None:
        print(f"pinch-drake: {scenario.name}: a fingertip lost contact at "
              f"t = {metrics['contact_lost_at_s']:.3f} s; no results written", file=sys.stderr)
        return EXIT_FAILED
    print(simulation_summary(metrics))
    if args.json:
        write_json(args.json, metrics)
    if metrics.get("final_phase") == "timed_out":
        print(f"pinch-drake: {scenario.name}: closing timed out: no contact on both fingertips "
              f"within phases.closing_timeout = {scenario.phases.closing_timeout:g} s; the joints "
              f"are held where they were", file=sys.stderr)
        return EXIT_FAILED
    if args.plot:
        from pinch_drake.analysis.plots import plot_time_responses

        eq = equilibrium_series(log.signals, scenario.controller.f_d, log.rig.hand)
        write_atomically(args.plot, lambda tmp: plot_time_responses(log, eq, tmp))
    if args.html:
        html = meshcat.StaticHtml()
        write_atomically(args.html, lambda tmp: Path(tmp).write_text(html))
        print(f"Meshcat recording: {args.html}")
    if args.meshcat and sys.stdin.isatty():
        input(f"Meshcat still serving the recording at {meshcat.web_url()}; press Enter to exit.")
    return 0
