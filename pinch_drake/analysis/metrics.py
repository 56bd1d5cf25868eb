"""The figures `pinch-drake simulate` reports, all computed from the logged run."""

from __future__ import annotations

import numpy as np

from pinch_drake.analysis.equilibrium import equilibrium_series, tip_positions
from pinch_drake import contact_frames
from pinch_drake.simulation import SimulationLog

CONTACT_LOSS_TIME = 0.01  # s without force on a tip that counts as a lost contact
SLIP_SPEED = 1e-3  # m/s: a loaded tip sliding on the object faster than this for SLIP_TIME slips
SLIP_TIME = 0.01  # s (the sim station's stuck contacts creep at about 1e-4 m/s)
# A tip pushing less than this fraction of f_d is letting go: its friction ratio is not counted
# (the sim's lagged friction bounds f_t by the previous step's f_n, so a contact that opens
# within a step shows ratios far above mu).
LOADED_FORCE = 0.05


def _joint_velocities(log: SimulationLog) -> np.ndarray:
    """[v1; v2] from the logged [q1; q2; v1; v2]."""
    x = log.signals["finger_state"]
    return x[x.shape[0] // 2:]


def criteria(log: SimulationLog, eq=None) -> dict[str, np.ndarray]:
    """Per criterion of the scenario's ``convergence`` block: does it hold at each sample?"""
    c = log.scenario.convergence
    eq = eq or equilibrium_series(log.signals, log.scenario.controller.f_d,
                                  log.rig.hand, log.scenario.controller.rolling_setpoint)
    joint_speed = np.max(np.abs(_joint_velocities(log)), axis=0)
    w, v = log.signals["object_velocity"][:3], log.signals["object_velocity"][3:]
    return {
        "force_error_rel": eq.force_error_rel <= c.force_error_rel,
        "parallel_angle_deg": eq.parallel_angle_deg <= c.parallel_angle_deg,
        "joint_speed": joint_speed <= c.joint_speed,
        "object_linear_speed": np.linalg.norm(v, axis=0) <= c.object_linear_speed,
        "object_angular_speed": np.linalg.norm(w, axis=0) <= c.object_angular_speed,
        "beta_residual_psi_deg": eq.beta_residual_psi_deg <= c.beta_residual_deg,
        "beta_residual_phi_deg": eq.beta_residual_phi_deg <= c.beta_residual_deg,
    }


def contact_lost_at(log: SimulationLog, start: float = 0.0) -> float | None:
    """The first time from ``start`` on that a tip has applied no force for CONTACT_LOSS_TIME, or
    None."""
    keep = log.t >= start
    f = log.signals["contact_forces"][:, keep]
    touching = np.vstack([np.linalg.norm(f[:3], axis=0), np.linalg.norm(f[3:], axis=0)]) > 0
    touching[:, 0] = True  # contact results are computed from the first step on
    return _first_sustained(log.t[keep], ~touching, CONTACT_LOSS_TIME)


def _first_sustained(t: np.ndarray, event: np.ndarray, duration: float) -> float | None:
    """The first time at which a row of ``event`` (rows x len(t)) starts holding for ``duration``
    [s], or None."""
    if t.size < 2:
        return None
    window = max(1, int(round(duration / np.median(np.diff(t)))))
    starts = [t[np.argmax(run)] for run in
              (np.convolve(row, np.ones(window, dtype=int), "valid") >= window for row in event)
              if run.any()]
    return float(min(starts)) if starts else None


def phase_figures(log: SimulationLog) -> dict:
    """For a scenario with phases: the first switch to grasping and the contact detections that
    led to it (NaN-free: None when it never switched), the number of lost contacts that re-closed
    the hand, and the final phase (control/grasp_phase.py)."""
    from pinch_drake.control.grasp_phase import Phase

    phase = log.signals["phase"]
    grasping = np.flatnonzero(phase[0] == Phase.GRASPING)
    at_switch = phase[:, grasping[0]] if grasping.size else None
    return {
        "phase_switch_time_s": None if at_switch is None else float(at_switch[3]),
        "contact_detected_s": None if at_switch is None else at_switch[1:3].tolist(),
        "contact_losses": int(phase[4, -1]),
        "final_phase": Phase(int(phase[0, -1])).label,
    }


def slip_speed(log: SimulationLog, k: int = -1) -> list[float]:
    """Tangential speed [m/s] of each tip relative to the object at its contact point, sample k.

    Zero for rolling without slip (assumption ii); the sim station's friction creeps a little.
    """
    return slip_speeds(log, [k])[:, 0].tolist()


def slip_speeds(log: SimulationLog, samples=None) -> np.ndarray:
    """``slip_speed`` at each of ``samples`` (default: all), 2 x K, from the plant's state."""
    samples = np.arange(log.t.size) if samples is None else np.asarray(samples)
    plant, fingers = log.plant, log.fingers
    context = plant.CreateDefaultContext()
    bodies = [plant.GetBodyByName(log.rig.hand.tip_body, f) for f in fingers]
    bodies.append(plant.GetBodyByName("object"))
    dv = np.empty((2, 3, samples.size))
    for j, k in enumerate(samples):
        plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, k])
        V = [b.EvalSpatialVelocityInWorld(context) for b in bodies]
        p = [b.EvalPoseInWorld(context).translation() for b in bodies]
        for i in range(2):
            c = log.signals["contact_points"][3 * i:3 * i + 3, k]
            dv[i, :, j] = (V[i].Shift(c - p[i]).translational()
                           - V[2].Shift(c - p[2]).translational())
    out = np.empty((2, samples.size))
    for i in range(2):
        frames = log.signals["contact_frames"][6 * i:6 * i + 6, samples]
        n = np.array([contact_frames.normal(f[:3], f[3:]) for f in frames.T]).T
        out[i] = np.linalg.norm(dv[i] - np.sum(dv[i] * n, axis=0) * n, axis=0)
    return out


def friction_ratio(log: SimulationLog) -> np.ndarray:
    """|f_t| / f_n of each tip's contact force (2 x T), split along the contact normals of the
    plant's contact results (sim station: ``contact_normal_forces``); 0 where a tip pushes less
    than LOADED_FORCE f_d. Sliding needs it at the friction coefficient (``contact.friction``)."""
    f_n = log.signals["contact_normal_forces"]
    f = log.signals["contact_forces"].reshape(2, 3, -1)
    f_t = np.sqrt(np.maximum(np.sum(f * f, axis=1) - f_n**2, 0.0))
    loaded = f_n >= LOADED_FORCE * log.scenario.controller.f_d
    return np.divide(f_t, f_n, out=np.zeros_like(f_n), where=loaded)


def slip_figures(log: SimulationLog, start: float = 0.0) -> dict:
    """From ``start`` on: ``slip_detected`` (a pushing tip sliding faster than SLIP_SPEED for
    SLIP_TIME, from the plant's state), ``slip_at_s`` (when it began, or None), the largest
    tangential/normal force ratio ``max_friction_ratio`` (friction_ratio) and
    ``friction_coefficient`` for comparison."""
    keep = np.flatnonzero(log.t >= start)
    pushing = log.signals["contact_normal_forces"][:, keep] > 0
    sliding = (slip_speeds(log, keep) > SLIP_SPEED) & pushing
    slip_at = _first_sustained(log.t[keep], sliding, SLIP_TIME)
    return {"slip_detected": slip_at is not None, "slip_at_s": slip_at,
            "max_friction_ratio": float(friction_ratio(log)[:, keep].max()),
            "friction_coefficient": log.scenario.contact.friction}


def frame_errors_deg(log: SimulationLog) -> list[dict] | None:
    """Per finger, how far the frames the controller got (``measured_frames``) were from the true
    ones: the angle of the rotation between the two (t_x, t_y, n_z) frames, over the samples
    from the tactile estimators' first estimate on (max, mean, final). None when the controller
    had the true frames, or the run ended before the first estimate."""
    if "measured_frames" not in log.signals:
        return None
    measured, true = log.signals["measured_frames"], log.signals["contact_frames"]
    first = log.scenario.tactile.estimator_period if log.scenario.contact_frames == "tactile" else 0
    estimated = np.flatnonzero(log.t >= first)
    if estimated.size == 0:
        return None
    out = []
    for i in range(2):
        angles = []
        for k in estimated:
            frames = [np.column_stack([f[6 * i:6 * i + 3, k], f[6 * i + 3:6 * i + 6, k],
                                       contact_frames.normal(f[6 * i:6 * i + 3, k],
                                                             f[6 * i + 3:6 * i + 6, k])])
                      for f in (measured, true)]
            cos = (np.trace(frames[0].T @ frames[1]) - 1.0) / 2.0
            angles.append(np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))))
        out.append({"max": float(np.max(angles)), "mean": float(np.mean(angles)),
                    "final": float(angles[-1])})
    return out


def tactile_held_fraction(log: SimulationLog, since: float | None) -> list[float] | None:
    """Per sensor, the fraction of the logged samples from ``since`` on (the switch to grasping
    where the run has phases, else the estimators' first update) in which the estimator held
    its pose instead of making one (no contact, out of range, bad frame: TactileEstimator's
    ``estimate_held``). None without tactile estimators."""
    if "tactile_estimate_held" not in log.signals:
        return None
    if since is None:
        since = log.scenario.tactile.estimator_period
    keep = np.flatnonzero(log.t >= since)
    if keep.size == 0:
        return [1.0, 1.0]
    return log.signals["tactile_estimate_held"][:, keep].mean(axis=1).tolist()


def settle_time(t: np.ndarray, met: np.ndarray) -> float | None:
    """The first time after which the criteria hold until the end of the run."""
    if not met[-1]:
        return None
    failing = np.flatnonzero(~met)
    return float(t[0] if failing.size == 0 else t[failing[-1] + 1])


def compute_metrics(log: SimulationLog) -> dict:
    """The JSON figures of issue #2 (names are a contract)."""
    eq = equilibrium_series(log.signals, log.scenario.controller.f_d, log.rig.hand,
                            log.scenario.controller.rolling_setpoint)
    each = criteria(log, eq)
    met = np.logical_and.reduce(list(each.values()))
    start = 1  # the first sample precedes the first contact solve
    w, v = log.signals["object_velocity"][:3, -1], log.signals["object_velocity"][3:, -1]
    settle = settle_time(log.t, met)
    phases = phase_figures(log) if "phase" in log.signals else {}
    return {
        "scenario": log.scenario.name,
        "sim_time_s": float(log.t[-1]),
        "wall_time_s": log.wall_time_s,
        "real_time_factor": float(log.t[-1] / log.wall_time_s),
        "converged": bool(met[-1]),
        "settle_time_s": settle,
        "initial_parallel_angle_deg": float(eq.parallel_angle_deg[start]),
        "parallel_angle_deg": float(eq.parallel_angle_deg[-1]),
        "grasp_force_N": eq.grasp_force[:, -1].tolist(),
        "force_error_rel": float(eq.force_error_rel[-1]),
        "final_joint_speed_max": float(np.max(np.abs(_joint_velocities(log)[:, -1]))),
        "final_object_speed": {"linear": float(np.linalg.norm(v)),
                               "angular": float(np.linalg.norm(w))},
        "beta_residual_deg": {"psi": float(eq.beta_residual_psi_deg[-1]),
                              "phi": float(eq.beta_residual_phi_deg[-1])},
        "contact_lost_at_s": contact_lost_at(log, phases.get("phase_switch_time_s") or 0.0)
        if not phases or phases["phase_switch_time_s"] is not None else None,
        "slip_speed_m_s": slip_speed(log),
        "failed_criteria": [name for name, ok in each.items() if not ok[-1]],
        "measured_frame_error_deg": frame_errors_deg(log),
        "tactile_held_fraction": tactile_held_fraction(
            log, phases["phase_switch_time_s"] if phases else None),
        **phases,
    }


def equilibrium_shift(baseline, perturbed) -> dict:
    """How far the error moved the equilibrium: object pose and tip centres at the runs' ends."""
    poses = []
    for log in (baseline, perturbed):
        plant = log.plant
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, -1])
        poses.append(plant.GetBodyByName("object").EvalPoseInWorld(context))
    tips = [tip_positions(log.signals["finger_state"][:, -1:], log.rig.hand)[:, 0]
            for log in (baseline, perturbed)]
    turn = poses[0].rotation().InvertAndCompose(poses[1].rotation()).ToAngleAxis().angle()
    return {"object_position_mm": 1e3 * float(np.linalg.norm(
                poses[1].translation() - poses[0].translation())),
            "object_rotation_deg": float(np.degrees(turn)),
            "tip_positions_mm": (1e3 * np.linalg.norm((tips[1] - tips[0]).reshape(2, 3),
                                                      axis=1)).tolist()}
