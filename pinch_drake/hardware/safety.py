"""The guards on both ends of the wire (hardware/README.md, "Safety").

Controller side: StatusMonitor keeps the newest valid, in-order status and its age; CommandGuard
turns the controller's wish into the command that is published (hold when the status is stale or
an e-stop is latched, torques clamped and rate limited, targets clamped to the joint limits).
Hand side: HandDriver accepts or rejects each command and computes the joint torques the hand
applies (hold when commands are stale, e-stop, guard time after start). Each keeps all its state in
its discrete state vector and logs a Reason (protocol.py) as an output.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake.control.modes import MODE_HOLD, MODE_NONE, MODE_TORQUE, MODES
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hand import finger_joints, tip_frames

NEVER = 1e9  # the age [s] of a status that never came


@dc.dataclass(frozen=True)
class JointLimits:
    """Per joint, in port order: position range [rad] and torque limit [N m]."""

    lower: np.ndarray
    upper: np.ndarray
    torque: np.ndarray


def derived_torque_limits(plant, instances, tip_force: float, tip_radius: float) -> np.ndarray:
    """Estimated torque per joint for a continuous fingertip force ``tip_force`` [N].

    Lever arm: distance from the joint's axis point to the tip centre in the stretched posture
    (q = 0, the longest it gets) plus the tip radius. An estimate, not a motor rating.
    """
    context = plant.CreateDefaultContext()
    tips = tip_frames(plant, instances)
    joints_per_finger = len(finger_joints(plant, instances)) // len(instances)
    levers = []
    for k, joint in enumerate(finger_joints(plant, instances)):
        tip = tips[k // joints_per_finger].CalcPoseInWorld(context).translation()
        axis_point = joint.frame_on_child().CalcPoseInWorld(context).translation()
        levers.append(np.linalg.norm(tip - axis_point) + tip_radius)
    return tip_force * np.asarray(levers)


def joint_limits(plant, instances, config, tip_radius: float) -> JointLimits:
    """Joint ranges from the model; torque limits from the config or derived_torque_limits."""
    joints = finger_joints(plant, instances)
    if config.torque_limits:
        per_finger = np.asarray(config.torque_limits, dtype=float)
        if per_finger.size * len(instances) != len(joints):
            raise ValueError(f"torque_limits: needs {len(joints) // len(instances)} values (one "
                             f"finger's joints), got {per_finger.size}")
        torque = np.tile(per_finger, len(instances))
    else:
        torque = derived_torque_limits(plant, instances, config.tip_force_limit, tip_radius)
    return JointLimits(np.array([j.position_lower_limits()[0] for j in joints]),
                       np.array([j.position_upper_limits()[0] for j in joints]), torque)


def limit_torque(desired, previous, limits: JointLimits, max_step: float) -> np.ndarray:
    """Rate limit (|u - u_prev| <= max_step) then clamp (|u| <= the joint's torque limit)."""
    u = np.minimum(np.maximum(desired, previous - max_step), previous + max_step)
    return np.minimum(np.maximum(u, -limits.torque), limits.torque)


class _Guard(LeafSystem):
    """A periodic guard: ``_decide(context) -> (next_state, outputs)`` once per context, cached;
    the update stores next_state, the outputs read the decision (no extra delay)."""

    def _declare_decision(self, size: int, period: float, initial: np.ndarray):
        self._xd = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self._decision = self.DeclareCacheEntry(
            "decision", ValueProducer(allocate=AbstractValue.Make(()).Clone,
                                      calc=lambda c, v: v.set_value(self._decide(c))),
            {self.all_sources_ticket()})

    def _state(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).value()

    def _update(self, context, discrete_state) -> None:
        next_state, _ = self._decision.Eval(context)
        discrete_state.set_value(self._xd, next_state)

    def _output(self, name: str):
        def calc(context, output: BasicVector) -> None:
            output.SetFromVector(self._decision.Eval(context)[1][name])
        return calc


class StatusMonitor(_Guard):
    """The newest valid, in-order hand status, and how old it is.

    Inputs ``header`` [present, valid, seq, mode, command_seq], ``state`` [q; v] and
    ``torque_measured`` (HandStatusReceiver). Outputs ``state_measured``, ``torque_measured`` (the
    newest accepted status, zeros before the first), ``status_age`` [s since it arrived; NEVER
    before the first], ``status_seq`` and ``counts`` [accepted, rejected, out of order]. A message
    is new when its seq differs from the last one seen; it is rejected when invalid and dropped
    when its seq is not above the newest accepted one (reordered or replayed).
    """

    # State layout: [received, last_seq, t_last, last_seen_seq, accepted, rejected, out_of_order,
    #                x (2n), tau (n)]
    _HEAD = 7

    def __init__(self, num_joints: int, period: float):
        super().__init__()
        n = self._n = num_joints
        self._header = self.DeclareVectorInputPort("header", 5)
        self._x = self.DeclareVectorInputPort("state", 2 * n)
        self._tau = self.DeclareVectorInputPort("torque_measured", n)
        initial = np.zeros(self._HEAD + 3 * n)
        initial[3] = -1.0
        self._declare_decision(initial.size, period, initial)
        for name, size in (("state_measured", 2 * n), ("torque_measured", n), ("status_age", 1),
                           ("status_seq", 1), ("counts", 3)):
            self.DeclareVectorOutputPort(name, size, self._output(name),
                                         {self._decision.ticket()})

    def start_from(self, context, seq: int, x: np.ndarray, tau: np.ndarray) -> None:
        """Makes status ``seq`` (state x, torque tau) the newest accepted, arrived now: one the
        deploy loop received and validated before its first tick, so that ``state_measured`` is
        the hand's from that tick on (never the zeros, which the controller would take for a
        jump of the joints)."""
        n, H = self._n, self._HEAD
        s = self._state(context).copy()
        s[:5] = [1.0, seq, context.get_time(), seq, s[4] + 1]
        s[H:H + 2 * n], s[H + 2 * n:] = x, tau
        context.SetDiscreteState(self._xd, s)

    def _decide(self, context):
        n, H = self._n, self._HEAD
        s = self._state(context).copy()
        t = context.get_time()
        present, valid, seq, _, _ = self._header.Eval(context)
        if present and seq != s[3]:
            s[3] = seq
            if not valid:
                s[5] += 1
            elif s[0] and seq <= s[1]:
                s[6] += 1
            else:
                s[0], s[1], s[2] = 1.0, seq, t
                s[4] += 1
                s[H:H + 2 * n] = self._x.Eval(context)
                s[H + 2 * n:] = self._tau.Eval(context)
        return s, {"state_measured": s[H:H + 2 * n], "torque_measured": s[H + 2 * n:],
                   "status_age": [t - s[2] if s[0] else NEVER], "status_seq": [s[1]],
                   "counts": s[4:7]}


class CommandGuard(_Guard):
    """What the controller side publishes, given what the controller wants.

    Inputs ``torque_desired`` (n), optional ``mode_desired`` (default MODE_TORQUE) and
    ``position_desired`` (default: the measured position), ``state_measured`` [q; v],
    ``status_age`` [s] and ``estop``. Outputs ``command`` [mode; position; torque] (the
    HandCommandSender's input) and ``reason`` (protocol.Reason). No status yet: MODE_NONE. E-stop,
    a status older than ``stale_status``, a non-finite torque or an unknown mode: MODE_HOLD with zero
    torque. Otherwise torques are rate limited then clamped, targets clamped to the joint ranges.
    After a stale-status hold the torque ramps on from the last one published before it, which
    the hand kept applying in its HOLD (HandDriver latches it), so that a grasp is not loosened
    by a late status; after any other hold it ramps up again from zero at the rate limit.
    """

    def __init__(self, limits: JointLimits, period: float, stale_status: float,
                 torque_rate_limit: float):
        super().__init__()
        n = self._n = limits.torque.size
        self._limits = limits
        self._stale = stale_status
        self._max_step = torque_rate_limit * period
        self._torque = self.DeclareVectorInputPort("torque_desired", n)
        self._mode = self.DeclareVectorInputPort("mode_desired", 1)
        self._position = self.DeclareVectorInputPort("position_desired", n)
        self._x = self.DeclareVectorInputPort("state_measured", 2 * n)
        self._age = self.DeclareVectorInputPort("status_age", 1)
        self._estop = self.DeclareVectorInputPort("estop", 1)
        # State: [reason, torque published (n)]
        self._declare_decision(n + 1, period, np.zeros(n + 1))
        self.DeclareVectorOutputPort("command", 2 * n + 1, self._output("command"),
                                     {self._decision.ticket()})
        self.DeclareVectorOutputPort("reason", 1, self._output("reason"),
                                     {self._decision.ticket()})

    def _decide(self, context):
        n = self._n
        q = self._x.Eval(context)[:n]
        previous = self._state(context)[1:]
        mode = int(self._mode.Eval(context)[0]) if self._mode.HasValue(context) else MODE_TORQUE
        position = self._position.Eval(context) if self._position.HasValue(context) else q
        desired = self._torque.Eval(context)
        age = self._age.Eval(context)[0]
        if age >= NEVER:
            reason = Reason.NO_STATUS
        elif self._estop.Eval(context)[0]:
            reason = Reason.ESTOP
        elif age > self._stale:
            reason = Reason.STALE_STATUS
        elif mode not in MODES or mode == MODE_NONE:
            reason = Reason.INVALID_COMMAND
        elif mode == MODE_TORQUE and not np.all(np.isfinite(desired)):
            reason = Reason.NONFINITE_TORQUE
        else:
            reason = Reason.OK
        torque = np.zeros(n)
        if reason == Reason.NO_STATUS:
            mode = MODE_NONE
        elif reason != Reason.OK:
            mode, position = MODE_HOLD, q
        elif mode == MODE_TORQUE:
            torque = limit_torque(desired, previous, self._limits, self._max_step)
        if not np.all(np.isfinite(position)):
            mode, position, reason = MODE_HOLD, q, Reason.INVALID_COMMAND
        position = np.clip(position, self._limits.lower, self._limits.upper)
        ramp_from = previous if reason == Reason.STALE_STATUS else torque
        return (np.concatenate(([float(reason)], ramp_from)),
                {"command": np.concatenate(([float(mode)], position, torque)),
                 "reason": [float(reason)]})


class HandDriver(LeafSystem):
    """The hand's side: which command to obey, and the joint torques that result.

    Inputs ``command_header`` [present, valid, seq, status_seq, mode], ``command_position``,
    ``command_torque`` (HandCommandReceiver), ``state_measured`` [q; v] and ``estop``. Outputs
    ``torque`` (to the joints), ``driver`` [mode, last accepted command seq, reason]
    (HandStatusSender), ``command_mode`` (the newest accepted command's mode; MODE_NONE before
    the first) and ``counts`` [accepted, invalid, guard time, out of order].

    A new command (seq changed) is rejected when invalid, when it refers to a status this driver
    never sent, when it arrives within ``command_guard_time`` of the first status (t = 0), or when
    its seq is not above the newest accepted one. HOLD (the position and torque latched on entering
    HOLD, with a PD about that position, so that a grasp is held without a jump) until a command
    is accepted, when the newest accepted one is older than
    ``stale_command``, and while an e-stop is latched. POSITION: PD to the clamped targets.
    Every torque is rate limited then clamped. Like a motor driver's, the torque is computed at
    each period from that instant's command and state, and applied over the next period.
    """

    # State: [reason, applied mode, commanded mode, last_seq, t_last, last_seen_seq, accepted,
    #         invalid, guard, out_of_order, hold_q (n), target_q (n), target_tau (n), tau (n),
    #         hold_tau (n)]
    _HEAD = 10

    def __init__(self, limits: JointLimits, period: float, config):
        super().__init__()
        n = self._n = limits.torque.size
        self._limits = limits
        self._period = period
        self._config = config
        self._max_step = config.torque_rate_limit * period
        self._header = self.DeclareVectorInputPort("command_header", 5)
        self._position = self.DeclareVectorInputPort("command_position", n)
        self._torque = self.DeclareVectorInputPort("command_torque", n)
        self._x = self.DeclareVectorInputPort("state_measured", 2 * n)
        self._estop = self.DeclareVectorInputPort("estop", 1)
        initial = np.zeros(self._HEAD + 5 * n)
        initial[:6] = [Reason.NO_COMMAND, MODE_NONE, MODE_NONE, -1.0, -np.inf, -1.0]
        self._xd = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        H = self._HEAD
        for name, size, part in (("torque", n, slice(H + 3 * n, H + 4 * n)),
                                 ("driver", 3, [1, 3, 0]), ("command_mode", 1, [2]),
                                 ("counts", 4, slice(6, 10))):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, part=part: o.SetFromVector(
                    c.get_discrete_state(self._xd).value()[part]), {self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        discrete_state.set_value(self._xd, self._decide(context))

    def _decide(self, context):
        n, H, c = self._n, self._HEAD, self._config
        s = context.get_discrete_state(self._xd).value().copy()
        hold_q, target_q = s[H:H + n], s[H + n:H + 2 * n]
        target_tau, previous = s[H + 2 * n:H + 3 * n], s[H + 3 * n:H + 4 * n]
        hold_tau = s[H + 4 * n:]
        t = context.get_time()
        x = self._x.Eval(context)
        q, v = x[:n], x[n:]
        present, valid, seq, status_seq, mode = self._header.Eval(context)
        if present and seq != s[5]:
            s[5] = seq
            if not valid or not 0 <= status_seq <= round(t / self._period):
                s[7] += 1
            elif t < c.command_guard_time:
                s[8] += 1
            elif seq <= s[3]:
                s[9] += 1
            else:
                s[2], s[3], s[4] = mode, seq, t
                s[6] += 1
                target_q[:] = np.minimum(np.maximum(self._position.Eval(context),
                                                    self._limits.lower), self._limits.upper)
                target_tau[:] = self._torque.Eval(context)
        if self._estop.Eval(context)[0]:
            reason = Reason.ESTOP
        elif s[6] == 0:
            reason = Reason.GUARD_TIME if s[8] else Reason.NO_COMMAND
        elif t - s[4] > c.stale_command:
            reason = Reason.STALE_COMMAND
        elif s[2] == MODE_NONE:
            reason = Reason.NO_COMMAND
        else:
            reason = Reason.OK
        mode = int(s[2]) if reason == Reason.OK else MODE_HOLD
        if mode == MODE_HOLD and s[1] != MODE_HOLD:
            hold_q[:], hold_tau[:] = q, previous  # latched on entering HOLD
        if mode == MODE_TORQUE:
            desired = target_tau
        elif mode == MODE_HOLD:
            desired = hold_tau + c.hold_kp * (hold_q - q) - c.hold_kd * v
        else:
            desired = c.hold_kp * (target_q - q) - c.hold_kd * v
        tau = limit_torque(desired, previous, self._limits, self._max_step)
        s[0], s[1] = reason, mode
        s[H + 3 * n:H + 4 * n] = tau
        return s
