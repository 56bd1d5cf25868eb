"""`pinch-drake verify-passivity`: the appendix's energy balance and equilibrium, checked on a run."""

from __future__ import annotations

import sys

import numpy as np

from pinch_drake.output import EXIT_FAILED, UserError, write_atomically, write_json
from pinch_drake.scenario import load_scenario


def _summary(report: dict) -> str:
    eq = report["equilibrium"]
    lines = [
        f"{report['scenario']} on the {report['station']} station, {report['duration_s']:.1f} s "
        f"({report['wall_time_s']:.1f} s wall): {report['verdict']}",
        f"  V {report['V0']:.6f} J -> {report['V_end']:.6f} J, int W = "
        f"{report['dissipated_J']:.3e} J",
        f"  max dV/dt {report['max_dVdt']:.3e} J/s, max |V - V0 + int W| = "
        f"{report['energy_residual_rel']:.2e} V0",
        f"  constraint drift max {report['constraint_drift_max']:.2e} m",
        f"  equilibrium: t1t2/c1c2 {eq['parallel_angle_deg']:.3f} deg, force error "
        f"{100 * eq['force_error_rel']:.3f} %, beta residual {eq['beta_residual_deg']:.3f} deg",
    ]
    if report["eig_max_real"] is not None:
        lines.append(f"  linearisation: max Re(eig) {report['eig_max_real']:.2e} 1/s, "
                     f"{report['zero_eigs']} zero eigenvalues, equilibrium manifold of dimension "
                     f"{report['equilibrium_manifold_dim']}")
    if "contact" in report:
        c = report["contact"]
        lines.append(f"  compliant contact: elastic energy up to {c['elastic_energy_max_J']:.2e} J, "
                     f"unaccounted at the end {c['unaccounted_J']:.2e} J, most created "
                     f"{c['energy_created_rel']:.2e} V0")
    lines += [f"  FAIL: {reason}" for reason in report["reasons"]]
    return "\n".join(lines)


def cmd_verify_passivity(args) -> int:
    from pinch_drake.analysis.passivity import verify_passivity
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be > 0 s, got {args.duration}")
    try:
        result = verify_passivity(scenario, args.station, args.duration)
    except SimulationError as e:
        print(f"FAIL: {scenario.name} on the {args.station} station: {e}; no results written",
              file=sys.stderr)
        return EXIT_FAILED
    print(_summary(result.report))
    if args.json:
        write_json(args.json, result.report)
    if args.plot:
        from pinch_drake.analysis.plots import plot_passivity

        write_atomically(args.plot, lambda tmp: plot_passivity(result, tmp))
    return 0 if result.passed else EXIT_FAILED


def equilibrium_shift(baseline, perturbed) -> dict:
    """How far the error moved the equilibrium: object pose and tip centres at the runs' ends."""
    from pinch_drake.analysis.equilibrium import tip_positions
    from pinch_drake.hand import scenario_hand
    from pinch_drake.station.sim import analysis_plant

    poses = []
    for log in (baseline, perturbed):
        plant, _ = analysis_plant(log.scenario)
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, -1])
        poses.append(plant.GetBodyByName("object").EvalPoseInWorld(context))
    tips = [tip_positions(log.signals["finger_state"][:, -1:], scenario_hand(log.scenario))[:, 0]
            for log in (baseline, perturbed)]
    turn = poses[0].rotation().InvertAndCompose(poses[1].rotation()).ToAngleAxis().angle()
    return {"object_position_mm": 1e3 * float(np.linalg.norm(
                poses[1].translation() - poses[0].translation())),
            "object_rotation_deg": float(np.degrees(turn)),
            "tip_positions_mm": (1e3 * np.linalg.norm((tips[1] - tips[0]).reshape(2, 3),
                                                      axis=1)).tolist()}


def cmd_frame_error(args) -> int:
    import copy

    from pinch_drake.analysis.passivity import verify_passivity
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario(args.scenario)
    if args.duration is not None and not args.duration > 0:
        raise UserError(f"--duration: must be > 0 s, got {args.duration}")
    if not all(abs(e) < 90 for e in args.errors_deg):
        raise UserError(f"--errors-deg: need angles within +-90 deg, got {args.errors_deg}")
    baseline = copy.deepcopy(scenario)
    baseline.controller.frame_error_deg = [0.0, 0.0]
    perturbed = copy.deepcopy(scenario)
    perturbed.controller.frame_error_deg = list(args.errors_deg)
    results = []
    try:
        for run in (baseline, perturbed):
            results.append(verify_passivity(run, args.station, args.duration))
    except SimulationError as e:
        print(f"FAIL: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    shift = equilibrium_shift(results[0].log, results[1].log)
    for label, result in zip(("without error", f"with errors {args.errors_deg} deg"), results):
        print(f"[{label}]")
        print(_summary(result.report))
    print(f"equilibrium moved: object {shift['object_position_mm']:.2f} mm and "
          f"{shift['object_rotation_deg']:.2f} deg, tips {shift['tip_positions_mm'][0]:.2f} mm "
          f"and {shift['tip_positions_mm'][1]:.2f} mm")
    passed = all(result.passed for result in results)
    if args.json:
        write_json(args.json, {"errors_deg": list(args.errors_deg),
                               "verdict": "PASS" if passed else "FAIL",
                               "without_error": results[0].report,
                               "with_error": results[1].report, "equilibrium_shift": shift})
    if args.plot:
        from pinch_drake.analysis.plots import plot_equilibria

        write_atomically(args.plot, lambda tmp: plot_equilibria(
            [results[0].log, results[1].log],
            ["without error", f"errors {args.errors_deg[0]:g}, {args.errors_deg[1]:g} deg"], tmp))
    return 0 if passed else EXIT_FAILED


def add_commands(subparsers) -> None:
    verify = subparsers.add_parser(
        "verify-passivity", help="check dV/dt = -W and the equilibrium on a run (appendix)")
    verify.add_argument("scenario", help="a scenario YAML file or a bundled name")
    verify.add_argument("--station", choices=("reference", "sim"), default="reference",
                        help="the paper's rigid model (default) or the contact simulation")
    verify.add_argument("--duration", type=float, help="simulated seconds (default: the scenario's)")
    verify.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    verify.add_argument("--plot", metavar="FILE", help="plot V, W, e(t) and the equilibrium")
    verify.set_defaults(run=cmd_verify_passivity)

    experiment = subparsers.add_parser("experiment", help="the paper's experiments")
    experiments = experiment.add_subparsers(dest="experiment", required=True)
    frame_error = experiments.add_parser(
        "frame-error", help="contact-orientation errors: equilibria with and without (Fig. "
                            "sysfp090err)")
    frame_error.add_argument("scenario", nargs="?", default="sim_trapezoid",
                             help="a scenario YAML file or a bundled name (default: sim_trapezoid)")
    frame_error.add_argument("--errors-deg", type=float, nargs=2, default=[-30.0, -15.0],
                             metavar=("E1", "E2"),
                             help="error of each measured contact surface, about its t_y "
                                  "(default: -30 -15, the paper's, which make the prism look "
                                  "like a cube)")
    frame_error.add_argument("--station", choices=("reference", "sim"), default="reference")
    frame_error.add_argument("--duration", type=float, help="simulated seconds per run")
    frame_error.add_argument("--json", metavar="FILE", help="write both runs' figures as JSON")
    frame_error.add_argument("--plot", metavar="FILE", help="draw the two equilibria overlaid")
    frame_error.set_defaults(run=cmd_frame_error)
