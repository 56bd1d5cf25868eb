"""The figures `pinch-drake simulate` reports, all computed from the logged run."""

from __future__ import annotations

import numpy as np

from pinch_drake.analysis.equilibrium import equilibrium_series
from pinch_drake.hand import NUM_JOINTS
from pinch_drake.simulation import SimulationLog

CONTACT_LOSS_TIME = 0.01  # s without force on a tip that counts as a lost contact


def criteria_met(log: SimulationLog, eq=None) -> np.ndarray:
    """Per sample: do all the scenario's convergence criteria hold?"""
    c = log.scenario.convergence
    eq = eq or equilibrium_series(log.signals, log.scenario.controller.f_d)
    joint_speed = np.max(np.abs(log.signals["finger_state"][NUM_JOINTS:]), axis=0)
    w, v = log.signals["object_velocity"][:3], log.signals["object_velocity"][3:]
    return ((eq.force_error_rel <= c.force_error_rel)
            & (eq.parallel_angle_deg <= c.parallel_angle_deg)
            & (joint_speed <= c.joint_speed)
            & (np.linalg.norm(v, axis=0) <= c.object_linear_speed)
            & (np.linalg.norm(w, axis=0) <= c.object_angular_speed)
            & (eq.beta_residual_psi_deg <= c.beta_residual_deg)
            & (eq.beta_residual_phi_deg <= c.beta_residual_deg))


def contact_lost_at(log: SimulationLog) -> float | None:
    """The first time a tip has applied no force for CONTACT_LOSS_TIME, or None."""
    f = log.signals["contact_forces"]
    touching = np.vstack([np.linalg.norm(f[:3], axis=0), np.linalg.norm(f[3:], axis=0)]) > 0
    touching[:, 0] = True  # contact results are computed from the first step on
    dt = np.median(np.diff(log.t))
    window = max(1, int(round(CONTACT_LOSS_TIME / dt)))
    for i in range(2):
        lost = np.convolve(~touching[i], np.ones(window, dtype=int), "valid") >= window
        if lost.any():
            return float(log.t[np.argmax(lost)])
    return None


def settle_time(t: np.ndarray, met: np.ndarray) -> float | None:
    """The first time after which the criteria hold until the end of the run."""
    if not met[-1]:
        return None
    failing = np.flatnonzero(~met)
    return float(t[0] if failing.size == 0 else t[failing[-1] + 1])


def compute_metrics(log: SimulationLog) -> dict:
    """The JSON figures of issue #2 (names are a contract)."""
    eq = equilibrium_series(log.signals, log.scenario.controller.f_d)
    met = criteria_met(log, eq)
    start = 1  # the first sample precedes the first contact solve
    w, v = log.signals["object_velocity"][:3, -1], log.signals["object_velocity"][3:, -1]
    settle = settle_time(log.t, met)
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
        "final_joint_speed_max": float(np.max(np.abs(log.signals["finger_state"][NUM_JOINTS:, -1]))),
        "final_object_speed": {"linear": float(np.linalg.norm(v)),
                               "angular": float(np.linalg.norm(w))},
        "beta_residual_deg": {"psi": float(eq.beta_residual_psi_deg[-1]),
                              "phi": float(eq.beta_residual_phi_deg[-1])},
        "contact_lost_at_s": contact_lost_at(log),
    }
