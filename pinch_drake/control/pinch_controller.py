"""The pinching controller of eq. (control) and eq. (psiall), as a Drake LeafSystem."""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake import contact_frames
from pinch_drake.control import step_kernel
from pinch_drake.hand import Hand
from pinch_drake.scenario import ControllerConfig


class PinchController(LeafSystem):
    """u_i = -K_vi q_i' - (-1)^i f_d J_vi^T t1t2 - r f_d J_wi^T [(-1)^(i+1) t_xi sin psi - t_yi sin phi].

    Input ports: ``finger_state`` [q1; q2; v1; v2] and ``contact_frames`` [t_x1, t_y1, t_x2, t_y2]
    (hand frame). Output ports: ``joint_torques`` [u1; u2] and ``rolling_angles``
    [phi1, phi2, psi1, psi2]. The rolling angles integrate phi1' = t_y1.w_t1, phi2' = -t_y2.w_t2,
    psi1' = t_x1.w_t1, psi2' = t_x2.w_t2. With a ``control_period`` they are discrete state,
    advanced at each period by the tips' rotations since the previous one (w_ti dt = J_wi dq,
    control.step_kernel.step; the discrete state is [phi1, phi2, psi1, psi2, 1, q of that step],
    step_kernel's ``memory``, the tail 0 before a first step), and the torques
    use the angles so advanced; with ``control_period`` 0 they are continuous state, the
    continuous-time controller of the paper's appendix (for the reference station and the
    passivity analysis).

    Optional input ``enabled`` (GraspPhaseLogic ``grasping``; unconnected: always on): below 0.5,
    the torques are zero and each update sets the rolling angles to zero, so they start at zero
    when grasping begins (discrete controller only).

    Of the measured ``contact_frames`` only the normals n_zi = t_xi x t_yi are used: the
    tangents in eq. (control) and in the rolling rates are re-derived from them in the mirror
    convention (contact_frames.mirror_frames), which makes condition 3 the same for both fingers
    at every state where condition 1 holds. Output ``controller_frames`` gives them (zeros while
    not enabled, when the measured frames are not read).

    Beyond the paper (docs/beyond_the_paper.md): optional input ``rolling_setpoint`` [phi*, psi*]
    [rad] (unconnected: ``config.rolling_setpoint``) moves the rolling terms' zero, sin(psi -
    psi*) and sin(phi - phi*), so that the grasp settles at another point of the equilibrium
    manifold (on flat faces: other contact locations, the same orientation); optional input
    ``f_d`` [N] (unconnected: ``config.f_d``) replaces the grasp force at run time (a SlipAdaptiveForce). With
    ``config.gravity_compensation`` the torques add -tau_g(q) of the controller's own plant
    (MultibodyPlant.CalcGravityGeneralizedForces), and with ``config.load_mass`` m each tip adds
    -m g / 2 to the force it applies, carrying the object's weight (at the contact point p_t +
    r n_z, as the grasp-line forces: step_kernel). Optional input ``grasp_line``
    e* (a unit vector, hand frame; an ObjectOrientationController) adds the potential
    ``config.orientation_stiffness`` (1 - t1t2 . e*), which turns the grasp line, and with it the
    object, towards e* (unconnected: no such term). Output ``command`` gives step_kernel's
    command [f_d, phi*, psi*, load force (3), k_line, e* (3)] as used. With zero set-points, no
    load and no compensation the torques are bit for bit those of eq. (control).

    ``hand`` gives the kinematics (pinch_drake.hand; a Rig's ``hand``) and the joint count n per
    finger, so ``config.K_v`` has n gains and the state ports 4 n entries. The
    attribute ``plant`` is the fingers' MultibodyPlant and ``tip_frames`` its tip-centre frames;
    each step runs compiled (control.step_kernel) on the kinematic chains read from them.
    """

    def __init__(self, config: ControllerConfig, hand: Hand):
        super().__init__()
        if len(config.K_v) != hand.joints_per_finger:
            raise ValueError(f"controller.K_v needs {hand.joints_per_finger} per-joint gains for "
                             f"hand {hand.name}, got {len(config.K_v)}")
        self.hand = hand
        self.plant, self.tip_frames = hand.kinematics.plant, hand.kinematics.tip_frames
        n = self._n = hand.num_joints
        self._chains = step_kernel.tip_chains(self.plant, self.tip_frames)
        self._params = step_kernel.params(config.f_d, config.r, hand.tangent_reference,
                                          np.tile(np.asarray(config.K_v, dtype=float), 2))
        self._period = config.control_period
        self._never_stepped = np.zeros(1 + n)  # memory's tail for the continuous controller
        self._state_port = self.DeclareVectorInputPort("finger_state", 2 * n)
        self._frames_port = self.DeclareVectorInputPort("contact_frames", 12)
        self._enabled_port = self.DeclareVectorInputPort("enabled", 1)
        self._setpoint_port = self.DeclareVectorInputPort("rolling_setpoint", 2)
        self._f_d_port = self.DeclareVectorInputPort("f_d", 1)
        self._line_port = self.DeclareVectorInputPort("grasp_line", 3)
        self._line_gain = config.orientation_stiffness
        k = step_kernel
        self._command = np.zeros(k.COMMAND_SIZE)  # the command of unconnected inputs
        self._command[k.CMD_F_D] = config.f_d
        self._command[k.CMD_SETPOINT] = config.rolling_setpoint
        gravity = self.plant.gravity_field().gravity_vector()
        self._command[k.CMD_LOAD] = -0.5 * config.load_mass * gravity
        self._gravity_context = (self.plant.CreateDefaultContext()
                                 if config.gravity_compensation else None)
        if self._period > 0:
            # step_kernel's memory: the rolling angles, then [1, q] of the step that made them.
            self._memory = self.DeclareDiscreteState(k.PREVIOUS_Q + n)
            self.DeclarePeriodicDiscreteUpdateEvent(self._period, 0.0, self._integrate_rolling)
            memory_ticket = self.xd_ticket()
        else:
            self.DeclareContinuousState(4)
            memory_ticket = self.xc_ticket()
        # step_kernel.step's out (torques, rates, controller frames, next memory) and enabled,
        # computed in place once per input and state change, for the outputs and the update alike.
        self._next = slice(n + k.NEXT, n + k.NEXT + k.PREVIOUS_Q + n)
        self._step = self.DeclareCacheEntry(
            "step", ValueProducer(allocate=AbstractValue.Make(np.zeros(self._next.stop + 1)).Clone,
                                  calc=self._calc_step),
            {self._state_port.ticket(), self._frames_port.ticket(), self._enabled_port.ticket(),
             self._setpoint_port.ticket(), self._f_d_port.ticket(), self._line_port.ticket(),
             memory_ticket})
        self.DeclareVectorOutputPort(
            "joint_torques", n, lambda context, output: output.SetFromVector(
                self._step.Eval(context)[:n]),
            prerequisites_of_calc={self._step.ticket()})
        self.DeclareVectorOutputPort(
            "rolling_angles", 4, self._copy_rolling, prerequisites_of_calc={memory_ticket})
        self.DeclareVectorOutputPort(
            "controller_frames", 12, lambda context, output: output.SetFromVector(
                self._step.Eval(context)[n + k.FRAMES:n + k.NEXT]),
            prerequisites_of_calc={self._step.ticket()})
        self.DeclareVectorOutputPort(
            "command", k.COMMAND_SIZE, lambda context, output: output.SetFromVector(
                self._command_of(context)),
            prerequisites_of_calc={self._setpoint_port.ticket(), self._f_d_port.ticket(),
                                   self._line_port.ticket()})

    def _command_of(self, context) -> np.ndarray:
        """step_kernel's command: the connected inputs, else the config's values."""
        line = self._line_port.HasValue(context)
        if not (line or self._setpoint_port.HasValue(context) or self._f_d_port.HasValue(context)):
            return self._command
        command = self._command.copy()
        if line:
            command[step_kernel.CMD_LINE_GAIN] = self._line_gain
            command[step_kernel.CMD_LINE] = self._line_port.Eval(context)
        if self._setpoint_port.HasValue(context):
            command[step_kernel.CMD_SETPOINT] = self._setpoint_port.Eval(context)
        if self._f_d_port.HasValue(context):
            command[step_kernel.CMD_F_D] = self._f_d_port.Eval(context)[0]
        if not (np.all(np.isfinite(command)) and command[step_kernel.CMD_F_D] > 0):
            raise RuntimeError(f"PinchController: non-finite set-point or f_d <= 0 at t = "
                               f"{context.get_time()}: {command.tolist()}")
        return command

    def _memory_of(self, context) -> np.ndarray:
        """[rolling angles; stepped yet; q there] (continuous: the angles, never stepped)."""
        if self._period > 0:
            return context.get_discrete_state(self._memory).value()
        return np.concatenate([context.get_continuous_state_vector().CopyToVector(),
                               self._never_stepped])

    def _enabled(self, context) -> bool:
        return not self._enabled_port.HasValue(context) or self._enabled_port.Eval(context)[0] > 0.5

    def _calc_step(self, context, value) -> None:
        out, n = value.get_mutable_value(), self._n
        if not self._enabled(context):
            out[:] = 0.0  # the angles reset and integrate from this q once enabled
            out[self._next][step_kernel.STEPPED] = 1.0
            out[self._next][step_kernel.PREVIOUS_Q:] = self._state_port.Eval(context)[:n]
            return
        measured = self._frames_port.Eval(context)
        c = self._chains
        x = self._state_port.Eval(context)
        status = step_kernel.step(x, measured, self._memory_of(context), c.joints, c.index,
                                  c.tip, self._params, self._command_of(context), out)
        if status == step_kernel.NONFINITE_STATE:
            raise RuntimeError(f"PinchController: non-finite finger_state at t = {context.get_time()}")
        if status:
            contact_frames.raise_mirror_status(status, measured)
        if self._gravity_context is not None:
            self.plant.SetPositions(self._gravity_context, x[:n])
            out[:n] -= self.plant.CalcGravityGeneralizedForces(self._gravity_context)
        out[-1] = 1.0

    def _integrate_rolling(self, context, discrete_state) -> None:
        discrete_state.set_value(self._memory, self._step.Eval(context)[self._next])

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        if self._period > 0:
            return  # Drake calls it for a system with no continuous state too
        step = self._step.Eval(context)
        if not step[-1]:
            raise RuntimeError("PinchController: the enabled input needs control_period > 0")
        rates = self._n + step_kernel.RATES
        derivatives.get_mutable_vector().SetFromVector(step[rates:rates + 4])

    def _copy_rolling(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._memory_of(context)[step_kernel.ROLLING])
