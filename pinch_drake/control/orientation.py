"""The outer loop of in-hand reorientation (docs/beyond_the_paper.md): commanded object
orientations, relative to the grasp's own, turned into PinchController's set-points."""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake.control import step_kernel
from pinch_drake.hand import Hand
from pinch_drake.scenario import ReorientConfig

# Discrete state: [latched, x_g (3), y_g (3), command [a, b] (2), rolling set-points (2),
# the object's axis measured at the latch (3), the integral correction (3, a rotation vector)].
_LATCHED, _X, _Y, _CMD, _ROLL = 0, slice(1, 4), slice(4, 7), slice(7, 9), slice(9, 11)
_AXIS0, _CORRECTION, _SIZE = slice(11, 14), slice(14, 17), 17


def object_axis(frames: np.ndarray) -> np.ndarray:
    """The unit vector along n_z1 - n_z2 of the measured contact frames [t_x1, t_y1, t_x2, t_y2]:
    fixed in an object with flat faces (the bisector of the two faces' inward normals), and along
    t1t2 at every equilibrium (condition 1)."""
    n1, n2 = np.cross(frames[0:3], frames[3:6]), np.cross(frames[6:9], frames[9:12])
    d = n1 / np.linalg.norm(n1) - n2 / np.linalg.norm(n2)
    return d / np.linalg.norm(d)


def grasp_frame(t1t2: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """[x_g, y_g, z_g] as columns: x_g = t1t2, y_g = the tangent reference made orthogonal to it."""
    x = t1t2 / np.linalg.norm(t1t2)
    y = reference - (reference @ x) * x
    y /= np.linalg.norm(y)
    return np.column_stack([x, y, np.cross(x, y)])


def commanded_rotation(frame: np.ndarray, angles: np.ndarray) -> np.ndarray:
    """The rotation [a, b] [rad] of ReorientConfig: about the axis a y_g + b z_g by |(a, b)|."""
    vector = angles[0] * frame[:, 1] + angles[1] * frame[:, 2]
    angle = float(np.linalg.norm(vector))
    if angle == 0.0:
        return np.eye(3)
    return RotationMatrix(AngleAxis(angle, vector / angle)).matrix()


class ObjectOrientationController(LeafSystem):
    """Commanded orientation -> ``grasp_line`` e* and ``rolling_setpoint`` for PinchController.

    Inputs ``finger_state`` [q; v] and ``rolling_angles`` (PinchController's [phi1, phi2, psi1,
    psi2]). Until ``config.start`` it outputs the present grasp line t1t2 (no turning force) and
    rolling set-points [0, 0] (the paper's controller); at ``config.start`` it latches the grasp
    frame (``grasp_frame``: x_g the grasp line, y_g the hand's tangent reference). With
    ``config.follow_rolling``, while the command moves, ``rolling_setpoint`` follows the present
    [phi, psi] = [phi2 - phi1, psi1 - psi2], and it holds the last of them once the command has
    reached its target: the fingers roll on the faces as the turn needs and the paper's rolling
    term then keeps the contacts where the turn left them, instead of rolling them back (on flat
    faces phi and psi select where the contacts sit, not the orientation:
    docs/beyond_the_paper.md). The commanded rotation [a, b] (``commanded_rotation``) moves towards
    ``config.targets_deg[k]``, k = floor((t - start) / hold) (the last one after the end), at
    ``config.rate_deg_s``; e* = R(a, b) x_g: at every equilibrium on flat faces the grasp line is
    fixed in the object (t1t2 parallel to n_z1 - n_z2), so turning it turns the object. With
    ``config.integral_gain`` k_i, e* is turned further by the integral of k_i (a_m x a_c), a_m the
    object's axis measured from the contact normals (input ``contact_frames``, ``object_axis``) and
    a_c = R(a, b) times a_m at ``config.start``: the slow modes of the grasp leave no steady error.
    The correction is kept within ``config.max_correction_deg``. Output ``command`` [a, b, target
    a, target b] [rad]. Updated every ``config.period`` s.
    """

    def __init__(self, config: ReorientConfig, hand: Hand):
        super().__init__()
        self._config = config
        self._targets = np.radians(np.asarray(config.targets_deg, dtype=float))
        self._reference = np.asarray(hand.tangent_reference, dtype=float)
        self._chains = step_kernel.tip_chains(hand.kinematics.plant, hand.kinematics.tip_frames)
        n = hand.num_joints
        self._J, self._p = np.zeros((12, n)), np.empty((2, 3))
        self._state_port = self.DeclareVectorInputPort("finger_state", 2 * n)
        self._rolling_port = self.DeclareVectorInputPort("rolling_angles", 4)
        self._frames_port = self.DeclareVectorInputPort("contact_frames", 12)
        self._x = self.DeclareDiscreteState(_SIZE)
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._update)
        self.DeclareVectorOutputPort("grasp_line", 3, self._calc_line)
        self.DeclareVectorOutputPort(
            "rolling_setpoint", 2, lambda context, output: output.SetFromVector(
                context.get_discrete_state(self._x).value()[_ROLL]),
            prerequisites_of_calc={self.xd_ticket()})
        self.DeclareVectorOutputPort("command", 4, self._calc_command)

    def _t1t2(self, context) -> np.ndarray:
        c, x = self._chains, self._state_port.Eval(context)
        self._J[:] = 0.0
        step_kernel.tip_kinematics(x, c.joints, c.index, c.tip, self._J, self._p)
        d = self._p[1] - self._p[0]
        return d / np.linalg.norm(d)

    def _target(self, t: float) -> np.ndarray:
        k = int((t - self._config.start) // self._config.hold)
        return self._targets[min(max(k, 0), len(self._targets) - 1)]

    def _update(self, context, discrete_state) -> None:
        state = context.get_discrete_state(self._x).value().copy()
        t = context.get_time()
        if t < self._config.start:
            return
        if not state[_LATCHED]:
            frame = grasp_frame(self._t1t2(context), self._reference)
            state[_LATCHED], state[_X], state[_Y] = 1.0, frame[:, 0], frame[:, 1]
            state[_AXIS0] = object_axis(self._frames_port.Eval(context))
        frame = np.column_stack([state[_X], state[_Y], np.cross(state[_X], state[_Y])])
        if self._config.integral_gain > 0:
            # the measured object axis against the commanded one, turned from the latched axis
            wanted = commanded_rotation(frame, state[_CMD]) @ state[_AXIS0]
            error = np.cross(object_axis(self._frames_port.Eval(context)), wanted)
            correction = state[_CORRECTION] + (
                self._config.integral_gain * self._config.period * error)
            # anti-windup: a measured axis that cannot follow (a tactile estimate out of its
            # range) must not turn the grasp without bound
            limit = np.radians(self._config.max_correction_deg)
            size = np.linalg.norm(correction)
            state[_CORRECTION] = correction if size <= limit else correction * (limit / size)
        error = self._target(t) - state[_CMD]
        distance = np.linalg.norm(error)
        reach = np.radians(self._config.rate_deg_s) * self._config.period
        state[_CMD] += error if distance <= reach else error * (reach / distance)
        if distance > 0.0 and self._config.follow_rolling:
            phi1, phi2, psi1, psi2 = self._rolling_port.Eval(context)
            state[_ROLL] = [phi2 - phi1, psi1 - psi2]
        discrete_state.set_value(self._x, state)

    def _calc_line(self, context, output: BasicVector) -> None:
        state = context.get_discrete_state(self._x).value()
        if not state[_LATCHED]:
            output.SetFromVector(self._t1t2(context))
            return
        frame = np.column_stack([state[_X], state[_Y], np.cross(state[_X], state[_Y])])
        line = commanded_rotation(frame, state[_CMD]) @ state[_X]
        c = state[_CORRECTION]
        angle = np.linalg.norm(c)
        if angle > 0:
            line = RotationMatrix(AngleAxis(angle, c / angle)).matrix() @ line
        output.SetFromVector(line)

    def _calc_command(self, context, output: BasicVector) -> None:
        state = context.get_discrete_state(self._x).value()
        output.SetFromVector(np.r_[state[_CMD], self._target(context.get_time())])
