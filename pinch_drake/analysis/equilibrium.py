"""The equilibrium conditions of section "Controller for stable pinching", over a logged run.

(1) t1t2 parallel to c1c2; (2) contact forces of magnitude f_d; (3) psi = beta_psi, phi = beta_phi
with sin(beta_psi) = t_yi . t1t2 and sin(beta_phi) = (-1)^(i+1) t_xi . t1t2. With rolling
set-points (docs/beyond_the_paper.md) condition 3 is psi - psi* = beta_psi, phi - phi* = beta_phi.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np

from pinch_drake import contact_frames
from pinch_drake.hand import Hand


def tip_positions(finger_state: np.ndarray, hand: Hand) -> np.ndarray:
    """Tip-centre positions (6 x T, [p_t1; p_t2]) from logged [q1; q2; v1; v2] (4n x T)."""
    return hand.kinematics.tip_positions(finger_state)


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.linalg.norm(x, axis=0, keepdims=True)


def _angle_deg(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Angle between the lines spanned by columns of a and b (0..90 deg)."""
    c = np.abs(np.sum(_unit(a) * _unit(b), axis=0))
    return np.degrees(np.arccos(np.clip(c, 0.0, 1.0)))


@dc.dataclass
class EquilibriumSeries:
    """Each condition as a time series (length T)."""

    parallel_angle_deg: np.ndarray
    grasp_force: np.ndarray  # 2 x T, |f_i| from the contact results
    force_error_rel: np.ndarray
    beta_residual_psi_deg: np.ndarray
    beta_residual_phi_deg: np.ndarray


def rolling_setpoints(signals: dict, rolling_setpoint=(0.0, 0.0)) -> np.ndarray:
    """[phi*; psi*] (2 x T or 2 x 1): the controller's logged command (``controller_command``,
    PinchController's ``command`` output) where a run logged it, else ``rolling_setpoint``."""
    if "controller_command" in signals:
        return signals["controller_command"][1:3]
    return np.asarray(rolling_setpoint, dtype=float).reshape(2, 1)


def equilibrium_series(signals: dict, f_d: float, hand: Hand,
                       rolling_setpoint=(0.0, 0.0)) -> EquilibriumSeries:
    """Evaluates the three conditions on logged signals of a closed-loop run of ``hand``, with
    the rolling set-points of ``rolling_setpoints``."""
    p_t = tip_positions(signals["finger_state"], hand)
    t1t2 = _unit(p_t[3:] - p_t[:3])
    c = signals["contact_points"]
    parallel = _angle_deg(t1t2, c[3:] - c[:3])
    f = signals["contact_forces"]
    force = np.vstack([np.linalg.norm(f[:3], axis=0), np.linalg.norm(f[3:], axis=0)])
    force_error = np.max(np.abs(force - f_d), axis=0) / f_d
    # The true frames, also when the controller was given erroneous ones (measured_frames): the
    # equilibrium manifold is the physical one (section "Simulation results", Fig. sysfp090err).
    # ... in the controller's convention (contact_frames.mirror_frames), in which the two
    # fingers' beta agree wherever condition 1 holds.
    frames = np.column_stack([
        contact_frames.mirror_frames(f, t, hand.tangent_reference)
        for f, t in zip(signals["contact_frames"].T, t1t2.T)])
    t_x = (frames[0:3], frames[6:9])
    t_y = (frames[3:6], frames[9:12])
    phi1, phi2, psi1, psi2 = signals["rolling_angles"]
    setpoint = rolling_setpoints(signals, rolling_setpoint)
    psi, phi = psi1 - psi2 - setpoint[1], phi2 - phi1 - setpoint[0]  # eq. (psiall), less psi*, phi*
    res_psi = np.zeros_like(psi)
    res_phi = np.zeros_like(phi)
    for i, sign in ((0, 1.0), (1, -1.0)):  # (-1)^(i+1) for fingers 1 and 2
        beta_psi = np.arcsin(np.clip(np.sum(t_y[i] * t1t2, axis=0), -1, 1))
        beta_phi = np.arcsin(np.clip(sign * np.sum(t_x[i] * t1t2, axis=0), -1, 1))
        res_psi = np.maximum(res_psi, np.abs(psi - beta_psi))
        res_phi = np.maximum(res_phi, np.abs(phi - beta_phi))
    return EquilibriumSeries(parallel, force, force_error, np.degrees(res_psi),
                             np.degrees(res_phi))
