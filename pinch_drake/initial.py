"""The initial grasp: tip targets moved onto the object surface, then inverse kinematics.

scipy's least squares rather than Drake's InverseKinematics: the latter solves in 1.2 ms against
25 ms, once per run, but resolves the finger's redundant joint up to 0.01 rad differently, which
would move every start the measured results came from.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import least_squares

from pinch_drake.hand import Hand
from pinch_drake.scenario import Scenario, ScenarioError

IK_TOLERANCE = 1e-5  # m
MAX_TARGET_MOVE = 0.01  # m: how far a tip target may be from where it touches the object


def tip_targets_in_contact(scenario: Scenario, query_object, object_geometry,
                           tip_radius: float) -> list[np.ndarray]:
    """Moves each ``initial.tip`` target along the object's closest-point normal so that the tip
    sphere (of ``tip_radius``) penetrates the object by ``initial.penetration``."""
    targets = []
    for i, target in enumerate((scenario.initial.tip1, scenario.initial.tip2)):
        (closest,) = [d for d in query_object.ComputeSignedDistanceToPoint(np.asarray(target))
                      if d.id_G == object_geometry]
        p_WN = query_object.GetPoseInWorld(object_geometry) @ closest.p_GN
        targets.append(touching_target(i, target, p_WN, closest.grad_W,
                                       scenario.initial.penetration, tip_radius))
    return targets


def touching_target(i: int, target, surface_point, outward_normal, depth: float,
                    tip_radius: float) -> np.ndarray:
    """The tip centre touching the object at surface_point with the given penetration.

    Raises ScenarioError naming ``initial.tip<i+1>`` if that is far from the user's target."""
    touching = surface_point + (tip_radius - depth) * outward_normal
    move = np.linalg.norm(touching - np.asarray(target))
    if move > MAX_TARGET_MOVE:
        raise ScenarioError(
            f"initial.tip{i + 1}: target {np.round(target, 4).tolist()} m is "
            f"{1e3 * move:.0f} mm from a tip position touching the object "
            f"(at most {1e3 * MAX_TARGET_MOVE:.0f} mm)")
    return touching


def solve_finger_ik(finger_plant, tip_frames, targets, hand: Hand) -> np.ndarray:
    """Joint angles q = [q1; q2] that put the tip centres at the targets (hand frame).

    Each finger's joints (4 for sim_finger, 3 for smg) reach a 3-D target; any redundant direction
    is resolved by staying close to the hand's nominal posture. Raises ScenarioError for an
    unreachable target.
    """
    n = hand.joints_per_finger
    context = finger_plant.CreateDefaultContext()
    lower = finger_plant.GetPositionLowerLimits()
    upper = finger_plant.GetPositionUpperLimits()
    nominal = hand.nominal_q
    q = nominal.copy()
    for i, (frame, target) in enumerate(zip(tip_frames, targets)):
        rows = slice(i * n, (i + 1) * n)

        def residual(q_i, rows=rows, frame=frame, target=target):
            q_all = q.copy()
            q_all[rows] = q_i
            finger_plant.SetPositions(context, q_all)
            p = frame.CalcPoseInWorld(context).translation()
            return np.concatenate([p - target, 1e-3 * (q_i - nominal[rows])])

        solution = least_squares(residual, nominal[rows], bounds=(lower[rows], upper[rows]),
                                 xtol=1e-12, ftol=1e-12, gtol=1e-12)
        # Drop the posture term and polish the position alone from the regularised solution.
        polish = least_squares(lambda q_i: residual(q_i)[:3], solution.x,
                               bounds=(lower[rows], upper[rows]), xtol=1e-14, ftol=1e-14)
        error = np.linalg.norm(residual(polish.x)[:3])
        if error > IK_TOLERANCE:
            raise ScenarioError(
                f"initial.tip{i + 1}: target {np.round(target, 4).tolist()} m is unreachable "
                f"(closest reach {1e3 * error:.1f} mm away)")
        q[rows] = polish.x
    return q
