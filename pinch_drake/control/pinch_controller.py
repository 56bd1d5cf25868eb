"""The pinching controller of eq. (control) and eq. (psiall), as a Drake LeafSystem."""

from __future__ import annotations

import numpy as np
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake import contact_frames
from pinch_drake.hand import NUM_JOINTS, make_finger_plant, tip_frames
from pinch_drake.scenario import ControllerConfig


def controller_torques(v, J_tips, p_tips, frames, rolling, f_d, K_v, r):
    """Eq. (control) for both fingers, from tip kinematics.

    v: [v1; v2]; J_tips: the two 6x8 spatial-velocity Jacobians [J_w; J_v] of the tip centres;
    p_tips: (p_t1, p_t2); frames: the 12-vector [t_x1, t_y1, t_x2, t_y2]; rolling: the rolling
    angles [phi1, phi2, psi1, psi2]. Returns u = [u1; u2].
    """
    t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(frames)
    phi1, phi2, psi1, psi2 = rolling
    sin_psi, sin_phi = np.sin(psi1 - psi2), np.sin(phi2 - phi1)  # eq. (psiall)
    d = p_tips[1] - p_tips[0]
    e = d / np.linalg.norm(d)
    # Each finger's term as a spatial force [torque; force] on its tip centre, with the (-1)^i of
    # eq. (control): i = 1 pushes along +t1t2, i = 2 along -t1t2.
    w1 = np.concatenate([-r * f_d * (t_x1 * sin_psi - t_y1 * sin_phi), f_d * e])
    w2 = np.concatenate([-r * f_d * (-t_x2 * sin_psi - t_y2 * sin_phi), -f_d * e])
    return -K_v * v + J_tips[0].T @ w1 + J_tips[1].T @ w2


class PinchController(LeafSystem):
    """u_i = -K_vi q_i' - (-1)^i f_d J_vi^T t1t2 - r f_d J_wi^T [(-1)^(i+1) t_xi sin psi - t_yi sin phi].

    Input ports: ``finger_state`` [q1; q2; v1; v2] and ``contact_frames`` [t_x1, t_y1, t_x2, t_y2]
    (hand frame). Output ports: ``joint_torques`` [u1; u2] and ``rolling_angles``
    [phi1, phi2, psi1, psi2]. The rolling angles are discrete state integrated at the control period
    (forward Euler) from phi1' = t_y1.w_t1, phi2' = -t_y2.w_t2, psi1' = t_x1.w_t1, psi2' = t_x2.w_t2.
    """

    def __init__(self, config: ControllerConfig):
        super().__init__()
        self.plant, instances = make_finger_plant()
        self.tip_frames = tip_frames(self.plant, instances)
        self._plant_context = self.plant.CreateDefaultContext()
        self._f_d = config.f_d
        self._r = config.r
        self._K_v = np.tile(np.asarray(config.K_v, dtype=float), 2)
        self._state_port = self.DeclareVectorInputPort("finger_state", 2 * NUM_JOINTS)
        self._frames_port = self.DeclareVectorInputPort("contact_frames", 12)
        self._rolling = self.DeclareDiscreteState(4)
        self.DeclarePeriodicDiscreteUpdateEvent(config.control_period, 0.0, self._integrate_rolling)
        self._period = config.control_period
        self.DeclareVectorOutputPort(
            "joint_torques", NUM_JOINTS, self._calc_torques,
            prerequisites_of_calc={self._state_port.ticket(), self._frames_port.ticket(),
                                   self.xd_ticket()})
        self.DeclareVectorOutputPort(
            "rolling_angles", 4, self._copy_rolling, prerequisites_of_calc={self.xd_ticket()})

    def _tip_kinematics(self, x: np.ndarray):
        self.plant.SetPositionsAndVelocities(self._plant_context, x)
        world = self.plant.world_frame()
        J = [self.plant.CalcJacobianSpatialVelocity(
                self._plant_context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world)
             for frame in self.tip_frames]
        p = [frame.CalcPoseInWorld(self._plant_context).translation() for frame in self.tip_frames]
        return J, p

    def _calc_torques(self, context, output: BasicVector) -> None:
        x = self._state_port.Eval(context)
        J, p = self._tip_kinematics(x)
        output.SetFromVector(controller_torques(
            x[NUM_JOINTS:], J, p, self._frames_port.Eval(context),
            context.get_discrete_state(self._rolling).value(), self._f_d, self._K_v, self._r))

    def _integrate_rolling(self, context, discrete_state) -> None:
        x = self._state_port.Eval(context)
        J, _ = self._tip_kinematics(x)
        v = x[NUM_JOINTS:]
        w1, w2 = J[0][:3] @ v, J[1][:3] @ v
        t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(self._frames_port.Eval(context))
        rates = np.array([t_y1 @ w1, -t_y2 @ w2, t_x1 @ w1, t_x2 @ w2])
        rolling = context.get_discrete_state(self._rolling).value()
        discrete_state.set_value(self._rolling, rolling + self._period * rates)

    def _copy_rolling(self, context, output: BasicVector) -> None:
        output.SetFromVector(context.get_discrete_state(self._rolling).value())
