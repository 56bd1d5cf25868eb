"""`pinch-drake verify-passivity`: the appendix's energy balance and equilibrium, checked on a run."""

from __future__ import annotations

import sys

import numpy as np

from pinch_drake.command_line import (add_quiet_argument, add_scenario_argument, check_outputs,
                                      load_scenario_argument, nonnegative_number, positive_number,
                                      positive_seconds, progress_argument)
from pinch_drake.output import EXIT_FAILED, UserError, write_atomically, write_json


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

    scenario = load_scenario_argument(args)
    check_outputs(args)
    try:
        result = verify_passivity(scenario, args.station, args.duration,
                                  progress=progress_argument(args))
    except SimulationError as e:
        print(f"FAIL: {scenario.name} on the {args.station} station: {e}; no results written",
              file=sys.stderr)
        return EXIT_FAILED
    from pinch_drake.analysis.plots import plot_passivity

    _write_results(args, result, _summary(result.report), plot_passivity)
    return _verdict(f"{scenario.name} on the {args.station} station",
                    [] if result.passed else result.report["reasons"] or ["FAIL"])


def _write_results(args, result, summary: str, plot) -> None:
    """Prints the summary and writes ``--json`` (the report) and ``--plot`` (``plot(result, path)``)."""
    print(summary)
    if args.json:
        write_json(args.json, result.report)
    if args.plot:
        write_atomically(args.plot, lambda tmp: plot(result, tmp))


def _verdict(what: str, reasons: list[str]) -> int:
    """0, or EXIT_FAILED with the failed run's reason as the one line on stderr (the summary
    above, on stdout, has them all)."""
    if not reasons:
        return 0
    more = f" (and {len(reasons) - 1} more above)" if len(reasons) > 1 else ""
    print(f"FAIL: {what}: {reasons[0]}{more}", file=sys.stderr)
    return EXIT_FAILED


def cmd_frame_error(args) -> int:
    import copy

    from pinch_drake.analysis.passivity import verify_passivity
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario_argument(args)
    check_outputs(args)
    if not all(abs(e) < 90 for e in args.errors_deg):
        raise UserError(f"--errors-deg: need angles within +-90 deg, got {args.errors_deg}")
    baseline = copy.deepcopy(scenario)
    baseline.controller.frame_error_deg = [0.0, 0.0]
    perturbed = copy.deepcopy(scenario)
    perturbed.controller.frame_error_deg = list(args.errors_deg)
    results = []
    try:
        for run in (baseline, perturbed):
            results.append(verify_passivity(run, args.station, args.duration,
                                            progress=progress_argument(args)))
    except SimulationError as e:
        print(f"FAIL: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    from pinch_drake.analysis.metrics import equilibrium_shift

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
    return _verdict(scenario.name, [] if passed else
                    [reason for r in results for reason in r.report["reasons"]] or ["FAIL"])


def _pulse(text: str):
    """A --pulses item START:NEWTONS:SECONDS as (start, magnitude, duration)."""
    try:
        start, magnitude, duration = (float(x) for x in text.split(":"))
    except ValueError:
        raise UserError(f"--pulses: '{text}' is not START:NEWTONS:SECONDS (e.g. 6:2:0.2)") from None
    return start, magnitude, duration


def _perturbation_from_args(scenario, args):
    """The scenario's pulses, or the default ones, changed as the options say."""
    import copy

    from pinch_drake.analysis.perturbation import default_perturbation
    from pinch_drake.scenario import PulseConfig

    config = copy.deepcopy(scenario.perturbation or default_perturbation())
    if args.pulses:
        config.pulses = [PulseConfig(start=s, magnitude=m, duration=d)
                         for s, m, d in map(_pulse, args.pulses)]
    for pulse in config.pulses:
        if args.direction is not None:
            pulse.direction = list(args.direction)
        if args.finger is not None:
            pulse.finger = args.finger
        if args.body is not None:
            pulse.body = args.body
    if args.recovery_timeout is not None:
        config.recovery_timeout = args.recovery_timeout
    return config


def _perturbation_summary(report: dict) -> str:
    before, after = report["equilibrium_before"], report["equilibrium_after"]

    def state(e):
        return (f"force error {100 * e['force_error_rel']:.3f} %, t1t2/c1c2 "
                f"{e['parallel_angle_deg']:.3f} deg, beta residuals psi "
                f"{e['beta_residual_deg']['psi']:.3f} phi {e['beta_residual_deg']['phi']:.3f} "
                f"deg, joint speed {e['joint_speed_max']:.1e} rad/s")

    lines = [f"{report['scenario']}: {len(report['pulses'])} pushes, {report['duration_s']:.1f} s "
             f"({report['wall_time_s']:.1f} s wall): {report['verdict']}",
             f"  before (t = {before['t_s']:.2f} s)  {state(before)}"]
    for k, p in enumerate(report["pulses"]):
        recovery = ("not recovered" if p["recovery_time_s"] is None else
                    f"back below {report['recovery_threshold_rad_s']:g} rad/s "
                    f"{p['recovery_time_s']:.2f} s after its end")
        lines.append(f"  push {k + 1}: {p['magnitude_N']:g} N on finger {p['finger']} "
                     f"({p['body']}) along {np.round(p['direction'], 3).tolist()}, "
                     f"{p['start_s']:g}-{p['end_s']:g} s: peak joint speed "
                     f"{p['peak_joint_speed']:.3f} rad/s, {recovery}")
    lost, slip = report["contact_lost_at_s"], report["slip_at_s"]
    lines += [f"  after (t = {after['t_s']:.2f} s)   {state(after)}",
              f"  object moved {report['object_pose_change']['position_mm']:.2f} mm, turned "
              f"{report['object_pose_change']['rotation_deg']:.2f} deg",
              f"  contacts {'kept' if lost is None else f'lost at {lost:.3f} s'}, slip "
              f"{'none' if slip is None else f'at {slip:.3f} s'}, largest |f_t|/f_n "
              f"{report['max_friction_ratio']:.3f} (mu {report['friction_coefficient']:g})"]
    return "\n".join(lines + [f"  FAIL: {reason}" for reason in report["reasons"]])


def cmd_perturbation(args) -> int:
    from pinch_drake.analysis.perturbation import run_perturbation, with_perturbation
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario_argument(args)
    check_outputs(args)
    config = _perturbation_from_args(scenario, args)
    where = f"{scenario.name} with the command's pulses"
    with_perturbation(scenario, config, where)  # bad fields: one-line errors before any run
    if args.duration is not None and not args.duration > config.pulses[-1].start:
        raise UserError(f"--duration: must reach past the last pulse's start "
                        f"({config.pulses[-1].start:g} s), got {args.duration}")
    try:
        result = run_perturbation(scenario, config, args.duration, where=where,
                                  progress=progress_argument(args))
    except SimulationError as e:
        print(f"FAIL: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    from pinch_drake.analysis.perturbation import plot_perturbation

    _write_results(args, result, _perturbation_summary(result.report), plot_perturbation)
    return _verdict(scenario.name, [] if result.passed else result.report["reasons"] or ["FAIL"])


def _payload_summary(report: dict) -> str:
    weighs = ("fingers and object" if report["finger_gravity"] else
              "the object; the hand carries its own weight")
    lines = [f"{report['scenario']} with gravity on ({weighs}), {report['duration']:g} s per "
             f"trial; held = no slip, no lost contact, sinking at most "
             f"{1e3 * report['max_drop']:g} mm"]
    for r in report["forces"]:
        trials = {t["mass_kg"]: t for t in r["trials"]}
        if r["heaviest_held_kg"] is None:
            held = "nothing held, not even the model's own mass"
        else:
            held = f"held up to {1e3 * r['heaviest_held_kg']:.1f} g"
        failed = trials.get(r["lightest_failed_kg"])
        if failed is not None:
            detail = (f"{failed['failure']} at {failed['failure_at_s']:.2f} s"
                      if failed.get("failure_at_s") is not None else failed["failure"])
            held += f"; {1e3 * r['lightest_failed_kg']:.1f} g fails first by {detail}"
            if "drop_mm" in failed:
                held += (f" (sank {failed['drop_mm']:.1f} mm, largest |f_t|/f_n "
                         f"{failed['max_friction_ratio']:.2f})")
        lines.append(f"  f_d {r['f_d_N']:g} N: {held}; friction alone could carry "
                     f"{1e3 * r['friction_limit_kg']:.0f} g")
    return "\n".join(lines)


def cmd_payload(args) -> int:
    from pinch_drake.analysis.payload import PayloadConfig, run_payload
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario_argument(args)
    check_outputs(args, plot=None)
    if not args.max_drop > 0:
        raise UserError(f"--max-drop: must be > 0 mm (inf: no limit), got {args.max_drop}")
    config = PayloadConfig(settle=args.settle, duration=args.duration,
                           max_drop=1e-3 * args.max_drop, tolerance=args.tolerance,
                           finger_gravity=args.finger_gravity)
    try:
        result = run_payload(scenario, list(args.fd), config, progress=progress_argument(args))
    except SimulationError as e:
        print(f"FAIL: {scenario.name}: the gravity-free grasp: {e}; no results written",
              file=sys.stderr)
        return EXIT_FAILED
    print(_payload_summary(result.report))
    if args.json:
        write_json(args.json, result.report)
    return _verdict(scenario.name, [f"nothing held at f_d {r['f_d_N']:g} N"
                                    for r in result.report["forces"]
                                    if r["heaviest_held_kg"] is None])


def _target(text: str) -> list[float]:
    """A --targets item A,B [deg] (about the grasp frame's y and z axes)."""
    try:
        a, b = (float(x) for x in text.split(","))
    except ValueError:
        raise UserError(f"--targets: '{text}' is not A,B in degrees (e.g. 20,0)") from None
    if not (np.isfinite(a) and np.isfinite(b) and abs(a) <= 45 and abs(b) <= 45):
        raise UserError(f"--targets: '{text}': angles must be finite and within +-45 deg")
    return [a, b]


def _reorient_summary(report: dict) -> str:
    lines = [f"{report['scenario']} on the {report['station']} station ({report['contact_frames']} "
             f"frames), {len(report['targets'])} targets, {report['duration_s']:.1f} s "
             f"({report['wall_time_s']:.1f} s wall): {report['verdict']}"]
    for k, item in enumerate(report["targets"]):
        settle = ("not settled" if item["settle_time_s"] is None
                  else f"settled in {item['settle_time_s']:.2f} s")
        a, b = item["target_deg"]
        lines.append(f"  {k + 1}. target {a:+6.2f}, {b:+6.2f} deg: error {item['orientation_error_deg']:.3f} deg, {settle}, force off "
                     f"f_d by up to {100 * item['force_error_rel_max']:.2f} %, "
                     f"{'SLIP' if item['slip_detected'] else 'no slip'}, spin about the grasp "
                     f"axis {item['spin_about_grasp_axis_deg']:+.2f} deg")
    return "\n".join(lines + [f"  FAIL: {reason}" for reason in report["reasons"]])


def cmd_reorient(args) -> int:
    from pinch_drake.analysis.reorient import plot_reorient, run_reorient, with_targets
    from pinch_drake.simulation import SimulationError

    scenario = load_scenario_argument(args)
    check_outputs(args, others={"html": (".html", ".htm")})
    targets = [_target(t) for t in args.targets] if args.targets else None
    scenario = with_targets(scenario, targets, where=f"{scenario.name} with --targets",
                            start=args.start, hold=args.hold)
    meshcat = None
    if args.html:
        from pydrake.geometry import Meshcat, MeshcatParams

        meshcat = Meshcat(MeshcatParams(host="localhost"))
    try:
        result = run_reorient(scenario, args.station, meshcat=meshcat,
                              progress=progress_argument(args))
    except SimulationError as e:
        print(f"FAIL: {scenario.name}: {e}; no results written", file=sys.stderr)
        return EXIT_FAILED
    _write_results(args, result, _reorient_summary(result.report), plot_reorient)
    if args.html:
        from pathlib import Path

        html = meshcat.StaticHtml()
        write_atomically(args.html, lambda tmp: Path(tmp).write_text(html))
        print(f"Meshcat recording: {args.html}")
    return _verdict(scenario.name, [] if result.passed else result.report["reasons"] or ["FAIL"])


def add_commands(subparsers) -> None:
    verify = subparsers.add_parser(
        "verify-passivity", help="check dV/dt = -W and the equilibrium on a run (appendix)")
    add_scenario_argument(verify)
    verify.add_argument("--station", choices=("reference", "sim"), default="reference",
                        help="the paper's rigid model (default) or the contact simulation")
    verify.add_argument("--duration", type=positive_seconds,
                        help="simulated seconds (default: the scenario's)")
    verify.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    verify.add_argument("--plot", metavar="FILE", help="plot V, W, e(t) and the equilibrium")
    add_quiet_argument(verify)
    verify.set_defaults(run=cmd_verify_passivity)

    experiment = subparsers.add_parser("experiment", help="the paper's experiments")
    experiments = experiment.add_subparsers(dest="experiment", required=True)
    frame_error = experiments.add_parser(
        "frame-error", help="contact-orientation errors: equilibria with and without (Fig. "
                            "sysfp090err)")
    add_scenario_argument(frame_error, default="sim_trapezoid")
    frame_error.add_argument("--errors-deg", type=float, nargs=2, default=[-30.0, -15.0],
                             metavar=("E1", "E2"),
                             help="error of each measured contact surface, about its t_y "
                                  "(default: -30 -15, the paper's, which make the prism look "
                                  "like a cube)")
    frame_error.add_argument("--station", choices=("reference", "sim"), default="reference")
    frame_error.add_argument("--duration", type=positive_seconds, help="simulated seconds per run")
    frame_error.add_argument("--json", metavar="FILE", help="write both runs' figures as JSON")
    frame_error.add_argument("--plot", metavar="FILE", help="draw the two equilibria overlaid")
    add_quiet_argument(frame_error)
    frame_error.set_defaults(run=cmd_frame_error)

    perturbation = experiments.add_parser(
        "perturbation", help="pushes on a finger of a settled grasp and its recovery (Fig. "
                             "perturbation; sim station)")
    add_scenario_argument(perturbation, default="grasp_cube")
    perturbation.add_argument(
        "--pulses", nargs="+", metavar="START:NEWTONS:SECONDS",
        help="the pushes (default: the scenario's perturbation block, else two like the "
             "paper's: 2 N at 8 s and 1 N at 16 s, 0.2 s each)")
    perturbation.add_argument("--direction", type=float, nargs=3, metavar=("X", "Y", "Z"),
                              help="push direction in the hand frame (default: down, -z)")
    perturbation.add_argument("--finger", type=int, choices=(1, 2),
                              help="the finger pushed (default: 2, the paper's right finger)")
    perturbation.add_argument("--body", help="the finger link pushed (default: its tip link)")
    perturbation.add_argument("--recovery-timeout", type=positive_seconds, metavar="S",
                              help="how soon after a push the joints must be still (default 5)")
    perturbation.add_argument("--duration", type=positive_seconds,
                              help="simulated seconds (default: the last push's end plus the "
                                   "recovery time-out)")
    perturbation.add_argument("--json", metavar="FILE", help="write the figures as JSON")
    perturbation.add_argument("--plot", metavar="FILE",
                              help="plot the joint velocities with the pushes marked")
    add_quiet_argument(perturbation)
    perturbation.set_defaults(run=cmd_perturbation)

    payload = experiments.add_parser(
        "payload", help="the heaviest object held with gravity on, bisecting its mass")
    add_scenario_argument(payload, default="sim_cube")
    payload.add_argument("--fd", type=positive_number, nargs="+", default=[4.0, 10.0], metavar="N",
                         help="grasp forces f_d to try (default: 4 10, the paper's simulation "
                              "and hardware)")
    payload.add_argument("--settle", type=positive_seconds, default=5.0,
                         help="simulated seconds of the gravity-free grasp the trials start "
                              "from (default 5)")
    payload.add_argument("--duration", type=positive_seconds, default=5.0,
                         help="simulated seconds per trial, gravity on (default 5)")
    payload.add_argument("--max-drop", type=float, default=10.0, metavar="MM",
                         help="how far the object may sink and still count as held (default "
                              "10 mm; inf: slip and lost contact only)")
    payload.add_argument("--tolerance", type=positive_number, default=0.05,
                         help="stop when the lightest failure is within this fraction of the "
                              "heaviest hold (default 0.05)")
    payload.add_argument("--finger-gravity", action="store_true",
                         help="let gravity pull on the fingers too (default: the hand carries "
                              "their weight; eq. sys1 has no gravity term)")
    payload.add_argument("--json", metavar="FILE", help="write every trial's figures as JSON")
    add_quiet_argument(payload)
    payload.set_defaults(run=cmd_payload)

    reorient = experiments.add_parser(
        "reorient", help="in-hand reorientation: turn the grasped object to a sequence of "
                         "orientation targets (beyond the paper)")
    add_scenario_argument(reorient, default="sim_cube")
    reorient.add_argument(
        "--targets", nargs="+", metavar="A,B",
        help="targets [deg] about the grasp frame's y and z axes, relative to the grasp's own "
             "orientation (default: 8 on a 20 deg circle, 45 deg apart)")
    reorient.add_argument("--start", type=nonnegative_number, metavar="S",
                          help="simulated seconds of grasping before the first target "
                               "(default: the scenario's reorient.start, else 3)")
    reorient.add_argument("--hold", type=positive_seconds, metavar="S",
                          help="simulated seconds each target is held (default: the scenario's "
                               "reorient.hold, else 3)")
    reorient.add_argument("--station", choices=("sim", "reference"), default="sim")
    add_quiet_argument(reorient)
    reorient.add_argument("--json", metavar="FILE", help="write the per-target figures as JSON")
    reorient.add_argument("--plot", metavar="FILE",
                          help="plot commanded and achieved orientation and the grasp force")
    reorient.add_argument("--html", metavar="FILE", help="write a Meshcat recording of the run")
    reorient.set_defaults(run=cmd_reorient)
