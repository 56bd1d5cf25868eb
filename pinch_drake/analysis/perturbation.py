"""The perturbation experiment (Fig. perturbation): pushes on a finger of a settled grasp.

On the hardware the paper pushed the right finger twice, a large push then a smaller one, and
the joint velocities returned to zero: the grasp recovered to an equilibrium. Here ForcePulses
push on a finger's link through the sim station's ``disturbance.applied_spatial_force`` input and
everything reported is measured on the run: the joint speeds (recovery), the contact results
(force error, lost contact, friction ratio) and the plant's state (object pose, slip).
"""

from __future__ import annotations

import copy
import dataclasses as dc

import numpy as np

from pinch_drake.analysis.equilibrium import equilibrium_series
from pinch_drake.analysis.metrics import (_joint_velocities, compute_metrics, contact_lost_at,
                                          criteria, equilibrium_shift, slip_figures)
from pinch_drake.scenario import (PerturbationConfig, PulseConfig, Scenario, ScenarioError,
                                  validate)
from pinch_drake.simulation import SimulationLog, simulate
from pinch_drake.station.disturbance import PULSE_PERIOD

# The paper's two pushes on the right finger (finger 2, at +x), the second smaller (its Fig.
# perturbation: 15 s after the grasp and 10 s later; here 8 s apart, once the grasps of the
# bundled cube, sphere and soft objects have settled). Each pushes the tip link down, across
# the pinch (tangential to both contacts, so friction has to carry it) for 0.2 s, about as long
# as a poke by hand. 2 N and 1 N are half and a quarter of f_d = 4 N: firm pushes, yet well
# inside the friction cones (mu f_d = 4 N per contact), as on the hardware, where the grasp
# survived them.
DEFAULT_PULSES = (PulseConfig(start=8.0, magnitude=2.0, duration=0.2, direction=[0, 0, -1]),
                  PulseConfig(start=16.0, magnitude=1.0, duration=0.2, direction=[0, 0, -1]))


def default_perturbation() -> PerturbationConfig:
    """DEFAULT_PULSES with the default recovery time-out."""
    return PerturbationConfig(pulses=copy.deepcopy(list(DEFAULT_PULSES)))


@dc.dataclass
class PerturbationResult:
    """The run and its figures (``report``, the experiment's JSON)."""

    log: SimulationLog
    report: dict

    @property
    def passed(self) -> bool:
        return self.report["verdict"] == "PASS"


def with_perturbation(scenario: Scenario, perturbation: PerturbationConfig | None = None,
                      where: str | None = None) -> Scenario:
    """The scenario pushed by ``perturbation`` (default: its own, else default_perturbation()),
    validated (ScenarioError naming the field, prefixed by ``where``); the experiment needs a
    grasp before the first pulse."""
    pushed = dc.replace(scenario, perturbation=copy.deepcopy(
        perturbation or scenario.perturbation or default_perturbation()))
    where = where or scenario.name
    validate(pushed, where=where)
    pulses = pushed.perturbation.pulses
    if not pulses or not pulses[0].start > 0:
        raise ScenarioError(f"{where}: perturbation.pulses: needs at least one pulse, the first "
                            f"after t = 0 (the grasp before it is the reference)")
    return pushed


def pulse_end(pulse: PulseConfig) -> float:
    """When the pulse stops acting: the first PULSE_PERIOD tick at or after start + duration."""
    return float(np.ceil((pulse.start + pulse.duration) / PULSE_PERIOD - 1e-6) * PULSE_PERIOD)


def default_duration(perturbation: PerturbationConfig) -> float:
    """Long enough to see the last pulse's recovery: its end plus the recovery time-out."""
    return pulse_end(perturbation.pulses[-1]) + perturbation.recovery_timeout


def run_perturbation(scenario: Scenario, perturbation: PerturbationConfig | None = None,
                     duration: float | None = None, progress: bool | None = None,
                     where: str | None = None) -> PerturbationResult:
    """Runs the scenario on the sim station with the pulses (``with_perturbation``) for
    ``duration`` s (default: ``default_duration``) and measures its recovery (``report``).
    Raises simulation.SimulationError if it diverges."""
    pushed = with_perturbation(scenario, perturbation, where)
    duration = default_duration(pushed.perturbation) if duration is None else duration
    log = simulate(pushed, duration=duration, progress=progress)
    return PerturbationResult(log, perturbation_report(log))


def _equilibrium_at(log: SimulationLog, eq, met: dict, k: int) -> dict:
    return {"t_s": float(log.t[k]),
            "force_error_rel": float(eq.force_error_rel[k]),
            "grasp_force_N": eq.grasp_force[:, k].tolist(),
            "parallel_angle_deg": float(eq.parallel_angle_deg[k]),
            "beta_residual_deg": {"psi": float(eq.beta_residual_psi_deg[k]),
                                  "phi": float(eq.beta_residual_phi_deg[k])},
            "joint_speed_max": float(np.abs(_joint_velocities(log)[:, k]).max()),
            "converged": bool(all(ok[k] for ok in met.values()))}


def _recovery(log: SimulationLog, pulses: list[PulseConfig], threshold: float,
              timeout: float, lost: float | None = None) -> list[dict]:
    """Per pulse: the largest joint speed from its start to the next pulse, and how long after
    its end the joint speeds fell below ``threshold`` for good (until the next pulse's start or
    the end of the run); recovered if that took at most ``timeout`` and the grasp did not break
    in between (a contact ``lost`` at that time [s]: joints at rest after letting go are no
    recovery)."""
    speed = np.abs(_joint_velocities(log)).max(axis=0)
    out = []
    for k, pulse in enumerate(pulses):
        end = pulse_end(pulse)
        until = pulses[k + 1].start if k + 1 < len(pulses) else np.inf
        during = (log.t >= pulse.start) & (log.t < until)
        after = np.flatnonzero((log.t >= end) & (log.t < until))
        moving = after[speed[after] >= threshold]
        if after.size == 0 or (moving.size and moving[-1] == after[-1]):
            recovery = None  # still moving when the window closed
        else:
            recovery = float(log.t[moving[-1] + 1] - end) if moving.size else 0.0
        broke = lost is not None and pulse.start <= lost < until
        out.append({"start_s": pulse.start, "end_s": end, "magnitude_N": pulse.magnitude,
                    "direction": (np.asarray(pulse.direction) / np.linalg.norm(pulse.direction))
                    .tolist(),
                    "finger": pulse.finger,
                    "body": pulse.body or log.rig.hand.tip_body,
                    "peak_joint_speed": float(speed[during].max()) if during.any() else None,
                    "recovery_time_s": recovery,
                    "broke_grasp": broke,
                    "recovered": recovery is not None and recovery <= timeout and not broke})
    return out


def perturbation_report(log: SimulationLog) -> dict:
    """The experiment's figures, from a run of a scenario with ``perturbation`` pulses: per
    pulse its recovery, the equilibrium just before the first and at the end, lost contacts
    from the grasp's start, slip and the friction ratio from the first pulse on, and the core
    metrics."""
    scenario = log.scenario
    pulses = scenario.perturbation.pulses
    c = scenario.convergence
    eq = equilibrium_series(log.signals, scenario.controller.f_d, log.rig.hand)
    met = criteria(log, eq)
    metrics = compute_metrics(log)
    grasp_start = metrics.get("phase_switch_time_s") or 0.0
    before = int(np.flatnonzero(log.t < pulses[0].start)[-1])
    at_before = dc.replace(log, t=log.t[:before + 1],
                           signals={name: s[:, :before + 1] for name, s in log.signals.items()})
    shift = equilibrium_shift(at_before, log)
    lost = contact_lost_at(log, grasp_start)
    losses = metrics.get("contact_losses", 0)
    broken = lost is not None or losses > 0
    recovery = _recovery(log, pulses, c.joint_speed, scenario.perturbation.recovery_timeout,
                         lost)
    after = _equilibrium_at(log, eq, met, -1)
    on_manifold = (after["force_error_rel"] <= c.force_error_rel
                   and after["parallel_angle_deg"] <= c.parallel_angle_deg)
    reasons = []
    if broken:
        parts = []
        if lost is not None:
            culprit = [k + 1 for k, p in enumerate(pulses) if p.start <= lost]
            parts.append(f"a fingertip lost contact at t = {lost:.3f} s"
                         + (f" (after pulse {culprit[-1]})" if culprit else ""))
        if losses:
            parts.append(f"contact lost while grasping, the hand re-closed (x{losses})")
        reasons.append("the grasp broke: " + "; ".join(parts))
    for k, r in enumerate(recovery):
        if not r["recovered"] and not r["broke_grasp"]:
            reasons.append(f"pulse {k + 1}: joint speeds not below {c.joint_speed:g} rad/s "
                           + ("before the next pulse or the end of the run"
                              if r["recovery_time_s"] is None else
                              f"until {r['recovery_time_s']:.2f} s after it "
                              f"(recovery_timeout {scenario.perturbation.recovery_timeout:g} s)"))
    if not on_manifold:
        reasons.append(f"not on the equilibrium manifold at the end: force error "
                       f"{100 * after['force_error_rel']:.2f} % (max "
                       f"{100 * c.force_error_rel:g} %), t1t2/c1c2 "
                       f"{after['parallel_angle_deg']:.3f} deg (max {c.parallel_angle_deg:g})")
    return {
        "scenario": scenario.name,
        "duration_s": float(log.t[-1]),
        "wall_time_s": log.wall_time_s,
        "verdict": "FAIL" if reasons else "PASS",
        "reasons": reasons,
        "pulses": recovery,
        "recovered": [r["recovered"] for r in recovery],
        "recovery_time_s": [r["recovery_time_s"] for r in recovery],
        "recovery_threshold_rad_s": c.joint_speed,
        "grasp_broken": broken,
        "contact_lost_at_s": lost,
        "equilibrium_before": _equilibrium_at(log, eq, met, before),
        "equilibrium_after": after,
        "on_manifold": on_manifold,
        "object_pose_change": {"position_mm": shift["object_position_mm"],
                               "rotation_deg": shift["object_rotation_deg"]},
        "tip_position_change_mm": shift["tip_positions_mm"],
        **slip_figures(log, pulses[0].start),
        "metrics": metrics,
    }


def plot_perturbation(result: PerturbationResult, path: str) -> None:
    """Fig. perturbation: joint velocities with the pulses marked, the largest joint speed against
    the recovery threshold (log scale), and the grasp forces against f_d."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    log, report = result.log, result.report
    t, v = log.t, _joint_velocities(log)
    per_finger = v.shape[0] // 2
    fig, axes = plt.subplots(3, 1, figsize=(7, 8), sharex=True)
    for k in range(v.shape[0]):
        axes[0].plot(t, v[k], lw=1, ls="-" if k < per_finger else "--",
                     label=f"$\\dot q_{{{k // per_finger + 1}{k % per_finger + 1}}}$")
    axes[0].set_ylabel("joint velocity [rad/s]")
    axes[1].semilogy(t[1:], np.abs(v[:, 1:]).max(axis=0), lw=1, label="max $|\\dot q|$")
    axes[1].axhline(report["recovery_threshold_rad_s"], color="k", ls=":", lw=0.8,
                    label="recovered below")
    axes[1].set_ylabel("joint speed [rad/s]")
    eq = equilibrium_series(log.signals, log.scenario.controller.f_d, log.rig.hand)
    axes[2].plot(t[1:], eq.grasp_force[0, 1:], label="$|f_1|$ (contact results)")
    axes[2].plot(t[1:], eq.grasp_force[1, 1:], "--", label="$|f_2|$ (contact results)")
    axes[2].axhline(log.scenario.controller.f_d, color="k", ls=":", lw=0.8, label="$f_d$")
    axes[2].set_ylabel("grasp force [N]")
    axes[2].set_xlabel("time [s]")
    applied = np.linalg.norm(log.signals["disturbance"], axis=0) > 0
    for k, pulse in enumerate(report["pulses"]):
        span = t[applied & (t >= pulse["start_s"]) & (t <= pulse["end_s"])]
        start, end = (span[0], span[-1]) if span.size else (pulse["start_s"], pulse["end_s"])
        for ax in axes:
            ax.axvspan(start, max(end, start + 0.05), color="tab:red", alpha=0.25, lw=0)
        axes[0].annotate(f"push {k + 1}: {pulse['magnitude_N']:g} N", (start, 1.0),
                         xycoords=("data", "axes fraction"), va="top", fontsize=7,
                         color="tab:red")
        if pulse["recovery_time_s"] is not None:
            axes[1].axvline(pulse["end_s"] + pulse["recovery_time_s"], color="tab:green",
                            lw=0.8, ls="--", label="recovered" if k == 0 else None)
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7, ncol=4)
    fig.suptitle(f"{log.scenario.name}: pushes on a finger, {report['verdict']} "
                 f"(cf. the paper's Fig. perturbation)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
