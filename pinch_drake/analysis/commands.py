"""`pinch-drake verify-passivity`: the appendix's energy balance and equilibrium, checked on a run."""

from __future__ import annotations

import sys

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
