"""Message <-> vector translation for the LCM channels, like Drake's iiwa status receiver and
command sender. Units and signs are converted here and nowhere else: on the wire, as in the
diagram, joint angles are in rad, velocities in rad/s and torques in N m, positive along each
joint's axis, in the fixed joint order of hand.finger_joints (finger 1 first). The translators keep
no state; they only mark a message they cannot translate as invalid (``valid`` = 0), and the
guards in safety.py decide what to do about it.
"""

from __future__ import annotations

import math
import struct

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake.hardware.lcmtypes import (estop_t, hand_command_t, hand_status_t,
                                           tactile_image_t, tactile_pose_t)
from pinch_drake.control.modes import MODE_HOLD, MODE_NONE, MODES
from pinch_drake.hardware.protocol import wall_utime

PROCESSED_SIZE = (240, 135)  # (width, height) of a processed TacTip frame (section dnn)


def shared(lcm_type):
    """``lcm_type``, with received messages that deep-copy as themselves, for LcmSubscriberSystem.

    Drake deep-copies a Python abstract value each time the subscriber's state is copied (three
    times per message, 0.15 ms for a hand status); nothing here mutates a received message.
    """

    class Shared(lcm_type):
        __slots__ = ()

        def __deepcopy__(self, memo):
            return self

        @staticmethod
        def decode(data):
            msg = lcm_type.decode(data)
            msg.__class__ = Shared
            return msg

    Shared.__name__ = Shared.__qualname__ = lcm_type.__name__
    return Shared


def decoded(lcm_type, data: bytes):
    """``lcm_type.decode(data)``, or None when the bytes are not such a message (another type's
    fingerprint, truncated, corrupt)."""
    try:
        return lcm_type.decode(data)
    except (ValueError, struct.error, UnicodeDecodeError, IndexError, TypeError, OverflowError,
            MemoryError):
        return None


def status_problem(msg: hand_status_t, joint_names) -> str | None:
    """Why a status cannot be used (negative seq, wrong size or joint order, non-finite, unknown
    mode), or None."""
    n = len(joint_names)
    if msg.seq < 0:
        return f"seq {msg.seq} < 0"
    if msg.num_joints != n:
        return f"num_joints {msg.num_joints} != {n}"
    if list(msg.joint_name) != list(joint_names):
        return "joint names or order differ"
    if any(len(a) != n for a in (msg.position, msg.velocity, msg.torque_measured)):
        return "array length differs from num_joints"
    if not math.isfinite(sum(msg.position) + sum(msg.velocity) + sum(msg.torque_measured)):
        return "non-finite value"  # (a NaN or inf anywhere makes the sum so; cheaper per tick)
    if msg.mode not in MODES:
        return f"mode {msg.mode} out of range"
    return None


def command_problem(msg: hand_command_t, num_joints: int) -> str | None:
    """Why a command cannot be applied (negative seq, wrong size, non-finite, unknown mode), or
    None. (Whether its status_seq names a status the hand sent is the hand's to judge.)"""
    if msg.seq < 0:
        return f"seq {msg.seq} < 0"
    if msg.num_joints != num_joints:
        return f"num_joints {msg.num_joints} != {num_joints}"
    if len(msg.position) != num_joints or len(msg.torque) != num_joints:
        return "array length differs from num_joints"
    if not math.isfinite(sum(msg.position) + sum(msg.torque)):
        return "non-finite value"
    if msg.mode not in MODES:
        return f"mode {msg.mode} out of range"
    return None


class HandStatusReceiver(LeafSystem):
    """hand_status_t -> vectors.

    Input ``lcm_message``. Outputs ``state`` [q; v] (2n), ``torque_measured`` (n) and ``header``
    [present, valid, seq, mode, command_seq]; present = 0 before the first message; an invalid
    message (status_problem) gives valid = 0 and zeros.
    """

    def __init__(self, joint_names):
        super().__init__()
        self._names = list(joint_names)
        n = len(self._names)
        self._message = self.DeclareAbstractInputPort(
            "lcm_message", AbstractValue.Make(hand_status_t()))
        self._parsed = self.DeclareCacheEntry(
            "parsed", ValueProducer(allocate=AbstractValue.Make(()).Clone, calc=self._parse),
            {self._message.ticket()})
        deps = {self._parsed.ticket()}
        for name, size in (("state", 2 * n), ("torque_measured", n), ("header", 5)):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, name=name: o.SetFromVector(self._parsed.Eval(c)[name]),
                deps)

    def _parse(self, context, value) -> None:
        msg = self._message.Eval(context)
        n = len(self._names)
        if status_problem(msg, self._names) is None:
            x, tau = np.concatenate((msg.position, msg.velocity)), msg.torque_measured
            header = [float(msg.utime != 0), 1.0, msg.seq, msg.mode, msg.command_seq]
        else:
            x, tau = np.zeros(2 * n), np.zeros(n)
            header = [float(msg.utime != 0), 0.0, msg.seq, 0.0, msg.command_seq]
        value.set_value({"state": x, "torque_measured": tau, "header": header})


class HandCommandSender(LeafSystem):
    """Vectors -> hand_command_t.

    Inputs ``command`` [mode; position (n); torque (n)] and ``status_seq``. Output ``lcm_message``,
    stamped with the wall clock and seq = round(t / period): published every period from t = 0,
    that is the number of commands published before this one (+1 per message, from 0).

    With a ``clock`` and ``stale_status``, input ``status_arrival`` (StatusMonitor: when the
    status the command was computed from arrived, on that clock): a command that is neither
    HOLD nor NONE goes out as HOLD with zero torque when, by the time it is sent, that status
    is older than ``stale_status`` (the process stalled between the decision and the send).
    """

    def __init__(self, num_joints: int, period: float, clock=None,
                 stale_status: float | None = None):
        super().__init__()
        self._n = num_joints
        self._period = period
        self._clock, self._stale = clock, stale_status
        self._command = self.DeclareVectorInputPort("command", 2 * num_joints + 1)
        self._status_seq = self.DeclareVectorInputPort("status_seq", 1)
        self._arrival = self.DeclareVectorInputPort("status_arrival", 1)
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(hand_command_t()), self._calc,
            prerequisites_of_calc={self._command.ticket(), self._status_seq.ticket(),
                                   self._arrival.ticket(), self.time_ticket()})

    def _calc(self, context, output) -> None:
        n = self._n
        u = self._command.Eval(context)
        msg = hand_command_t()
        msg.utime = wall_utime()
        msg.seq = int(round(context.get_time() / self._period))
        msg.status_seq = int(self._status_seq.Eval(context)[0])
        msg.mode = int(u[0])
        msg.num_joints = n
        msg.position = u[1:1 + n].tolist()
        msg.torque = u[1 + n:].tolist()
        if (self._clock is not None and msg.mode not in (MODE_HOLD, MODE_NONE)
                and not self._clock.now() - self._arrival.Eval(context)[0]
                <= self._stale + 1e-9):
            msg.mode, msg.torque = MODE_HOLD, [0.0] * n
        output.set_value(msg)


class HandCommandReceiver(LeafSystem):
    """hand_command_t -> vectors (the hand's side).

    Input ``lcm_message``. Outputs ``header`` [present, valid, seq, status_seq, mode],
    ``position`` and ``torque`` (n each); present = 0 before the first message; an invalid message
    (command_problem) gives valid = 0 and zeros.
    """

    def __init__(self, num_joints: int):
        super().__init__()
        self._n = num_joints
        self._message = self.DeclareAbstractInputPort(
            "lcm_message", AbstractValue.Make(hand_command_t()))
        self._parsed = self.DeclareCacheEntry(
            "parsed", ValueProducer(allocate=AbstractValue.Make(()).Clone, calc=self._parse),
            {self._message.ticket()})
        deps = {self._parsed.ticket()}
        for name, size in (("header", 5), ("position", num_joints), ("torque", num_joints)):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, name=name: o.SetFromVector(self._parsed.Eval(c)[name]),
                deps)

    def _parse(self, context, value) -> None:
        msg = self._message.Eval(context)
        present = float(msg.utime != 0)
        if command_problem(msg, self._n) is None:
            value.set_value({"header": [present, 1.0, msg.seq, msg.status_seq, msg.mode],
                             "position": msg.position, "torque": msg.torque})
        else:
            value.set_value({"header": [present, 0.0, msg.seq, msg.status_seq, 0.0],
                             "position": np.zeros(self._n), "torque": np.zeros(self._n)})


class HandStatusSender(LeafSystem):
    """Vectors -> hand_status_t (the hand's side).

    Inputs ``state`` [q; v] (2n), ``torque_measured`` (n) and ``driver`` [mode, command_seq,
    reason] (safety.HandDriver). Output ``lcm_message``, seq = round(t / period) (+1 per message
    from 0, as HandCommandSender's); ``fault`` is ``reason_labels(reason)``.
    """

    def __init__(self, joint_names, period: float, reason_labels):
        super().__init__()
        self._names = list(joint_names)
        self._period = period
        self._labels = reason_labels
        n = len(self._names)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self._torque = self.DeclareVectorInputPort("torque_measured", n)
        self._driver = self.DeclareVectorInputPort("driver", 3)
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(hand_status_t()), self._calc,
            prerequisites_of_calc={self._state.ticket(), self._torque.ticket(),
                                   self._driver.ticket(), self.time_ticket()})

    def _calc(self, context, output) -> None:
        n = len(self._names)
        x = self._state.Eval(context)
        mode, command_seq, reason = self._driver.Eval(context)
        msg = hand_status_t()
        msg.utime = wall_utime()
        msg.seq = int(round(context.get_time() / self._period))
        msg.command_seq = int(command_seq)
        msg.mode = int(mode)
        msg.fault = self._labels(int(reason))
        msg.num_joints = n
        msg.joint_name = self._names
        msg.position = x[:n].tolist()
        msg.velocity = x[n:].tolist()
        msg.torque_measured = self._torque.Eval(context).tolist()
        output.set_value(msg)


class TactileImageReceiver(LeafSystem):
    """tactile_image_t -> ``image`` (a height x width uint8 numpy array, the input of
    tactile.systems.TactileEstimator; 135 x 240 zeros before the first frame) and ``valid`` (1 for
    a mono8 frame of consistent size from this sensor; otherwise 0 and the image is zeros)."""

    def __init__(self, sensor_id: int):
        super().__init__()
        self._sensor_id = sensor_id
        self._message = self.DeclareAbstractInputPort(
            "lcm_message", AbstractValue.Make(tactile_image_t()))
        deps = {self._message.ticket()}
        blank = np.zeros(PROCESSED_SIZE[::-1], np.uint8)
        self.DeclareAbstractOutputPort("image", lambda: AbstractValue.Make(blank),
                                       self._calc_image, prerequisites_of_calc=deps)
        self.DeclareVectorOutputPort("valid", 1, self._calc_valid, deps)

    def _usable(self, msg: tactile_image_t) -> bool:
        return (msg.sensor_id == self._sensor_id and msg.encoding == "mono8" and msg.width > 0
                and msg.height > 0 and msg.size == msg.width * msg.height == len(msg.data))

    def _calc_image(self, context, output) -> None:
        msg = self._message.Eval(context)
        if self._usable(msg):
            output.set_value(np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.width))
        else:
            output.set_value(np.zeros(PROCESSED_SIZE[::-1], np.uint8))

    def _calc_valid(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self._usable(self._message.Eval(context))))


def image_message(sensor_id: int, image: np.ndarray, utime: int | None = None) -> tactile_image_t:
    """A processed uint8 greyscale image (height x width) as a tactile_image_t."""
    if image.dtype != np.uint8 or image.ndim != 2:
        raise ValueError(f"tactile image: expected 2-D uint8, got {image.dtype} {image.shape}")
    msg = tactile_image_t()
    msg.utime = wall_utime() if utime is None else utime
    msg.sensor_id = sensor_id
    msg.height, msg.width = image.shape
    msg.encoding = "mono8"
    msg.data = np.ascontiguousarray(image).tobytes()
    msg.size = len(msg.data)
    return msg


def pose_problem(msg: tactile_pose_t, sensor_id: int) -> str | None:
    """Why a tactile pose cannot be used (no utime, another sensor's, non-finite), or None."""
    if msg.utime <= 0:
        return f"utime {msg.utime} <= 0"
    if msg.sensor_id != sensor_id:
        return f"sensor_id {msg.sensor_id} != {sensor_id}"
    if not math.isfinite(msg.e_ssim + msg.depth + msg.roll + msg.pitch):
        return "non-finite value"
    return None


class TactilePoseReceiver(LeafSystem):
    """tactile_pose_t -> ``pose`` [valid, contact, e_ssim, z, roll, pitch] (z in m, angles rad;
    zeros when pose_problem finds one)."""

    def __init__(self, sensor_id: int):
        super().__init__()
        self._sensor_id = sensor_id
        self._message = self.DeclareAbstractInputPort(
            "lcm_message", AbstractValue.Make(tactile_pose_t()))
        self.DeclareVectorOutputPort("pose", 6, self._calc, {self._message.ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        msg = self._message.Eval(context)
        if pose_problem(msg, self._sensor_id) is None:
            output.SetFromVector([1.0, float(msg.contact), msg.e_ssim, msg.depth, msg.roll,
                                  msg.pitch])
        else:
            output.SetFromVector(np.zeros(6))


class TactilePoseSender(LeafSystem):
    """``pose`` [contact, e_ssim, z, roll, pitch] -> tactile_pose_t."""

    def __init__(self, sensor_id: int):
        super().__init__()
        self._sensor_id = sensor_id
        self._pose = self.DeclareVectorInputPort("pose", 5)
        self.DeclareAbstractOutputPort(
            "lcm_message", lambda: AbstractValue.Make(tactile_pose_t()), self._calc,
            prerequisites_of_calc={self._pose.ticket()})

    def _calc(self, context, output) -> None:
        contact, e_ssim, z, roll, pitch = self._pose.Eval(context)
        msg = tactile_pose_t()
        msg.utime = wall_utime()
        msg.sensor_id = self._sensor_id
        msg.contact = bool(contact > 0.5)
        msg.e_ssim, msg.depth, msg.roll, msg.pitch = e_ssim, z, roll, pitch
        output.set_value(msg)


def estop_message(stop: bool, source: str, reason: str, utime: int | None = None) -> estop_t:
    """An e-stop (``stop``) or a release, issued now (``utime``: the event's identity,
    safety.EstopLatch) by ``source`` for ``reason``."""
    msg = estop_t()
    msg.utime = wall_utime() if utime is None else utime
    msg.stop = stop
    msg.source = source
    msg.reason = reason
    return msg
