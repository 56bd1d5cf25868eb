"""Tactile poses <-> contact frames, through the fingertips' forward kinematics.

A sensor reports the contacted surface's pose in its frame S (the fingertip's ``tip_center``
frame; pinch_drake.tactile.pose: n_S = R_x(roll) R_y(pitch) e_z). In the hand frame the contact
normal is n_z = R_HS(q) n_S, and (t_x, t_y) follow from pinch_drake.contact_frames.
"""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake import contact_frames
from pinch_drake.hand import Hand
from pinch_drake.tactile.pose import normal_from_pose, pose_from_normal


class _TipKinematics(LeafSystem):
    """The pinching fingers' plant and tip frames; ``finger_state`` input [q1; q2; v1; v2]."""

    def __init__(self, hand: Hand):
        super().__init__()
        self._plant, self._tips = hand.kinematics.plant, hand.kinematics.tip_frames
        self._finger_y = hand.finger_y
        self._plant_context = self._plant.CreateDefaultContext()
        self._n = hand.num_joints
        self._state = self.DeclareVectorInputPort("finger_state", 2 * self._n)

    def _tip_poses(self, context):
        self._plant.SetPositions(self._plant_context, self._state.Eval(context)[:self._n])
        return [tip.CalcPoseInWorld(self._plant_context) for tip in self._tips]


class TactileContactFrames(_TipKinematics):
    """Inputs ``finger_state`` and ``pose_1``, ``pose_2`` [valid, contact, e_ssim, z, roll,
    pitch] (TactilePoseReceiver). Outputs ``contact_frames`` [t_x1, t_y1, t_x2, t_y2] (hand frame)
    and ``contact`` [flag 1, flag 2]. Without a valid pose, a finger's n_z is taken along the line
    between the tip centres (the antipodal guess) and its flag is 0."""

    def __init__(self, hand: Hand):
        super().__init__(hand)
        self._poses = [self.DeclareVectorInputPort(f"pose_{i}", 6) for i in (1, 2)]
        self.DeclareVectorOutputPort("contact_frames", 12, self._calc_frames)
        self.DeclareVectorOutputPort("contact", 2, self._calc_contact,
                                     {p.ticket() for p in self._poses})

    def _calc_frames(self, context, output: BasicVector) -> None:
        X = self._tip_poses(context)
        d = X[1].translation() - X[0].translation()
        guesses = (d, -d)
        frames = []
        for i, (port, X_HS) in enumerate(zip(self._poses, X)):
            valid, _, _, _, roll, pitch = port.Eval(context)
            n_z = X_HS.rotation() @ normal_from_pose(roll, pitch) if valid else guesses[i]
            frames += contact_frames.tangents_from_normal(n_z, self._finger_y[i])
        output.SetFromVector(np.concatenate(frames))

    def _calc_contact(self, context, output: BasicVector) -> None:
        output.SetFromVector([p.Eval(context)[0] * p.Eval(context)[1] for p in self._poses])


class TactilePoseFromTruth(_TipKinematics):
    """The fake hand's ideal tactile estimator: ground truth -> what a sensor would report.

    Inputs ``finger_state``, ``contact_frames`` and ``signed_distance`` (the sim station's cheat
    ports). Outputs ``pose_1``, ``pose_2`` [contact, e_ssim, z, roll, pitch] (TactilePoseSender);
    z = -signed distance, contact = z > 0; e_ssim is not rendered here and is 0."""

    def __init__(self, hand: Hand):
        super().__init__(hand)
        self._frames = self.DeclareVectorInputPort("contact_frames", 12)
        self._distance = self.DeclareVectorInputPort("signed_distance", 2)
        for i in (0, 1):
            self.DeclareVectorOutputPort(f"pose_{i + 1}", 5,
                                         lambda c, o, i=i: self._calc_pose(c, o, i))

    def _calc_pose(self, context, output: BasicVector, i: int) -> None:
        X_HS = self._tip_poses(context)[i]
        f = self._frames.Eval(context)[6 * i:6 * i + 6]
        n_S = X_HS.rotation().inverse() @ contact_frames.normal(f[:3], f[3:])
        roll, pitch = pose_from_normal(n_S)
        z = -self._distance.Eval(context)[i]
        output.SetFromVector([float(z > 0), 0.0, z, roll, pitch])
