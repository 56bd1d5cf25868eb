"""The pinching controller of eq. (control) and eq. (psiall), as a Drake LeafSystem."""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake import contact_frames
from pinch_drake.hand import SIM_HAND, Hand, make_finger_plant, tip_frames
from pinch_drake.scenario import ControllerConfig


_ORIGIN = np.zeros(3)


def controller_torques(v, J_tips, p_tips, frames, rolling, f_d, K_v, r):
    """Eq. (control) for both fingers, from tip kinematics.

    v: [v1; v2]; J_tips: the 12 x n stack of the tips' spatial-velocity Jacobians
    [J_w1; J_v1; J_w2; J_v2]; p_tips: (p_t1, p_t2); frames: the 12-vector [t_x1, t_y1, t_x2, t_y2];
    rolling: the rolling angles [phi1, phi2, psi1, psi2]. Returns u = [u1; u2].
    """
    phi1, phi2, psi1, psi2 = rolling
    a = -r * f_d * math.sin(psi1 - psi2)  # eq. (psiall)
    b = r * f_d * math.sin(phi2 - phi1)
    d = p_tips[1] - p_tips[0]
    force = (f_d / math.sqrt(d @ d)) * d  # f_d t1t2
    # (-1)^i: finger 1 pushes along +t1t2, finger 2 along -t1t2; the rolling terms are the torques
    # -r f_d [(-1)^(i+1) t_xi sin(psi) - t_yi sin(phi)] on each tip, as spatial forces [tau; f].
    # Written into one buffer: on 3-vectors numpy's per-call overhead is the whole cost.
    wrenches = np.empty(12)
    wrenches[0:3] = a * frames[0:3] + b * frames[3:6]
    wrenches[3:6] = force
    wrenches[6:9] = b * frames[9:12] - a * frames[6:9]
    wrenches[9:12] = -force
    return wrenches @ J_tips - K_v * v


def rolling_rates(v, J_tips, frames) -> np.ndarray:
    """[phi1', phi2', psi1', psi2'] = [t_y1.w_t1, -t_y2.w_t2, t_x1.w_t1, t_x2.w_t2]."""
    w1, w2 = J_tips[0:3] @ v, J_tips[6:9] @ v
    return np.array([frames[3:6] @ w1, -(frames[9:12] @ w2), frames[0:3] @ w1, frames[6:9] @ w2])


class PinchController(LeafSystem):
    """u_i = -K_vi q_i' - (-1)^i f_d J_vi^T t1t2 - r f_d J_wi^T [(-1)^(i+1) t_xi sin psi - t_yi sin phi].

    Input ports: ``finger_state`` [q1; q2; v1; v2] and ``contact_frames`` [t_x1, t_y1, t_x2, t_y2]
    (hand frame). Output ports: ``joint_torques`` [u1; u2] and ``rolling_angles``
    [phi1, phi2, psi1, psi2]. The rolling angles are discrete state integrated at the control period
    (forward Euler) from phi1' = t_y1.w_t1, phi2' = -t_y2.w_t2, psi1' = t_x1.w_t1, psi2' = t_x2.w_t2;
    with ``control_period`` 0 they are continuous state, the continuous-time controller of the
    paper's appendix (for the reference station and the passivity analysis).

    Optional input ``enabled`` (GraspPhaseLogic ``grasping``; unconnected: always on): below 0.5,
    the torques are zero and each update sets the rolling angles to zero, so they start at zero
    when grasping begins (discrete controller only).

    Of the measured ``contact_frames`` only the normals n_zi = t_xi x t_yi are used: the
    tangents in eq. (control) and in the rolling rates are re-derived from them in the mirror
    convention (contact_frames.mirror_frames), which makes condition 3 the same for both fingers
    at every state where condition 1 holds. Output ``controller_frames`` gives them.

    ``hand`` gives the kinematics (pinch_drake.hand; ``scenario_hand(scenario)``) and the joint
    count n per finger, so ``config.K_v`` has n gains and the state ports 4 n entries.
    """

    def __init__(self, config: ControllerConfig, hand: Hand = SIM_HAND):
        super().__init__()
        if len(config.K_v) != hand.joints_per_finger:
            raise ValueError(f"controller.K_v needs {hand.joints_per_finger} per-joint gains for "
                             f"hand {hand.name}, got {len(config.K_v)}")
        self.hand = hand
        self.plant, instances = make_finger_plant(hand)
        n = self._n = hand.num_joints
        self.tip_frames = tip_frames(self.plant, instances)
        self._plant_context = self.plant.CreateDefaultContext()
        self._f_d = config.f_d
        self._r = config.r
        self._K_v = np.tile(np.asarray(config.K_v, dtype=float), 2)
        self._period = config.control_period
        self._state_port = self.DeclareVectorInputPort("finger_state", 2 * n)
        self._frames_port = self.DeclareVectorInputPort("contact_frames", 12)
        self._enabled_port = self.DeclareVectorInputPort("enabled", 1)
        if self._period > 0:
            self._rolling = self.DeclareDiscreteState(4)
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._integrate_rolling)
            rolling_ticket = self.xd_ticket()
        else:
            self.DeclareContinuousState(4)
            rolling_ticket = self.xc_ticket()
        # Tip Jacobians and positions, computed once per finger state for the output and update.
        self._kinematics = self.DeclareCacheEntry(
            "tip_kinematics",
            ValueProducer(allocate=AbstractValue.Make(()).Clone, calc=self._calc_kinematics),
            {self._state_port.ticket()})
        self._reference = hand.tangent_reference
        # The controller frames, once per finger state and measured frames.
        self._frames = self.DeclareCacheEntry(
            "controller_frames",
            ValueProducer(allocate=AbstractValue.Make(np.zeros(12)).Clone,
                          calc=self._calc_frames),
            {self._state_port.ticket(), self._frames_port.ticket()})
        self.DeclareVectorOutputPort(
            "joint_torques", n, self._calc_torques,
            prerequisites_of_calc={self._state_port.ticket(), self._frames_port.ticket(),
                                   self._enabled_port.ticket(), rolling_ticket})
        self.DeclareVectorOutputPort(
            "rolling_angles", 4, self._copy_rolling, prerequisites_of_calc={rolling_ticket})
        self.DeclareVectorOutputPort(
            "controller_frames", 12, lambda context, output: output.SetFromVector(
                self._frames.Eval(context)),
            prerequisites_of_calc={self._state_port.ticket(), self._frames_port.ticket()})

    def _calc_kinematics(self, context, value) -> None:
        x = self._state_port.Eval(context)
        if not math.isfinite(x.sum()):  # NaN or inf anywhere (cheaper than np.isfinite on 16)
            raise RuntimeError(f"PinchController: non-finite finger_state at t = {context.get_time()}")
        plant, plant_context, world = self.plant, self._plant_context, self.plant.world_frame()
        plant.SetPositionsAndVelocities(plant_context, x)
        J = np.empty((12, x.size // 2))
        for i, frame in enumerate(self.tip_frames):
            J[6 * i:6 * i + 6] = plant.CalcJacobianSpatialVelocity(
                plant_context, JacobianWrtVariable.kV, frame, _ORIGIN, world, world)
        p = tuple(frame.CalcPoseInWorld(plant_context).translation() for frame in self.tip_frames)
        value.set_value((J, p))

    def _calc_frames(self, context, value) -> None:
        _, (p_t1, p_t2) = self._kinematics.Eval(context)
        d = p_t2 - p_t1
        value.set_value(contact_frames.mirror_frames(
            self._frames_port.Eval(context), d / math.sqrt(d @ d), self._reference))

    def _rolling_angles(self, context) -> np.ndarray:
        if self._period > 0:
            return context.get_discrete_state(self._rolling).value()
        return context.get_continuous_state_vector().CopyToVector()

    def _rolling_rates(self, context) -> np.ndarray:
        J, _ = self._kinematics.Eval(context)
        v = self._state_port.Eval(context)[self._n:]
        return rolling_rates(v, J, self._frames.Eval(context))

    def _enabled(self, context) -> bool:
        return not self._enabled_port.HasValue(context) or self._enabled_port.Eval(context)[0] > 0.5

    def _calc_torques(self, context, output: BasicVector) -> None:
        if not self._enabled(context):
            output.SetZero()
            return
        J, p = self._kinematics.Eval(context)
        v = self._state_port.Eval(context)[self._n:]
        output.SetFromVector(controller_torques(
            v, J, p, self._frames.Eval(context), self._rolling_angles(context),
            self._f_d, self._K_v, self._r))

    def _integrate_rolling(self, context, discrete_state) -> None:
        if not self._enabled(context):
            discrete_state.get_mutable_vector(self._rolling).SetZero()
            return
        discrete_state.set_value(
            self._rolling, self._rolling_angles(context) + self._period * self._rolling_rates(context))

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        if self._period > 0:
            return  # Drake calls it for a system with no continuous state too
        if not self._enabled(context):
            raise RuntimeError("PinchController: the enabled input needs control_period > 0")
        derivatives.get_mutable_vector().SetFromVector(self._rolling_rates(context))

    def _copy_rolling(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._rolling_angles(context))
