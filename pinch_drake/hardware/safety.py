"""The guards on both ends of the wire (hardware/README.md, "Safety" and "Timing").

Controller side: StatusMonitor reads every hand status in arrival order and keeps the newest
valid one and how old it may be; PoseMonitor does the same for a tactile pose; EstopLatch latches
the e-stop and repeats it on the bus; CommandGuard turns the controller's wish into the command
that is published (hold when the status may be stale, the loop overran, the contact frames are
missing or an e-stop is latched; torques rate limited and clamped, targets clamped to the joint
ranges). Hand side: HandDriver reads every command, accepts or rejects each and computes the
joint torques the hand applies (hold when commands are stale, e-stop, guard time after start).

Freshness is judged on a clock (bus.MonotonicClock in the programs: wall time at the real-time
rate; bus.ManualClock in lock-step tests), never on the diagram's own time, which falls behind
the wall clock whenever a loop does. Each guard keeps its state in its discrete state vector
(the read position in its bus.Inbox included) and logs a Reason (protocol.py) as an output.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, LeafSystem, ValueProducer

from pinch_drake.control.modes import MODE_HOLD, MODE_NONE, MODE_POSITION, MODE_TORQUE, MODES
from pinch_drake.hardware.lcmtypes import estop_t, hand_command_t, hand_status_t, tactile_pose_t
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hardware.translators import (command_problem, decoded, pose_problem,
                                              status_problem)
from pinch_drake.hand import finger_joints, tip_frames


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
    the update stores next_state, the outputs read the decision (no extra delay).

    A guard that reads a bus.Inbox reads it in ``_decide`` from the position kept in its state:
    the decision made when the outputs are first evaluated at a period (by the command
    publisher) is the one the update commits, so each message is read by exactly one committed
    decision."""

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




# How old a message may be, given when the decision that first read it was made. A decision
# polls its inbox (bus.Inbox.since; over memq:// the diagram hands messages over just before),
# so a message first read by a decision arrived after the previous decision read its inbox; it
# is taken to have arrived then (the earliest it can have: an age is never under-estimated).
# Before the first decision a message may have waited for any time (the program waiting for the
# hand, building, initialising): it is never fresh.
UNKNOWN_ARRIVAL = -np.inf
# Clock readings are floats: two ages closer than this are the same age (so that lock-step runs,
# whose clocks are sums of periods, decide the same way on every machine).
RESOLUTION = 1e-9


def _arrival_bound(previous_decision: float) -> float:
    return UNKNOWN_ARRIVAL if np.isnan(previous_decision) else previous_decision


class StatusMonitor(_Guard):
    """Every hand status in arrival order; the newest valid one, and how old it may be.

    Reads the ``inbox`` (bus.Inbox on the status channel) at each period, from where it stopped.
    Each message is rejected (undecodable, or translators.status_problem for ``joint_names``),
    a duplicate (seq equal to the newest accepted), out of order (seq below it: reordered or
    replayed) or accepted, and counted once as such. Its age is judged on ``clock`` from the
    earliest it can have arrived (UNKNOWN_ARRIVAL above): the first decision's statuses, which
    may have waited, are stale. A decision more than ``stale_status`` after the previous one,
    once a status has been read, is an overrun: the loop stalled, and could neither read
    statuses nor publish commands meanwhile (flagged for CommandGuard, counted).

    Outputs ``state_measured`` [q; v] and ``torque_measured`` of the newest accepted status
    (before one, those given to start_from, or zeros), ``status_age`` [s] (inf before the first
    and while its arrival is unknown), ``status_arrival`` (the clock's reading it is taken to
    have arrived at: -inf before the first, or unknown), ``status_seq`` (-1 before the first), ``overrun`` [1 in an
    overrunning decision] and ``counts`` [accepted, rejected, duplicate, out_of_order, overruns,
    lost] (lost: dropped by a full inbox before being read).
    """

    COUNTS = ("accepted", "rejected", "duplicate", "out_of_order", "overruns", "lost")
    # State: [read (inbox position), previous decision's clock, newest seq, its arrival,
    #         counts (6), x (2n), tau (n)]
    _READ, _PREVIOUS, _SEQ, _ARRIVAL, _COUNTS = 0, 1, 2, 3, 4
    _HEAD = 10

    def __init__(self, joint_names, period: float, inbox, clock, stale_status: float):
        super().__init__()
        self._names = list(joint_names)
        n = self._n = len(self._names)
        self.inbox, self._clock, self._stale = inbox, clock, stale_status
        initial = np.zeros(self._HEAD + 3 * n)
        initial[:4] = [0.0, np.nan, -1.0, UNKNOWN_ARRIVAL]
        self._declare_decision(initial.size, period, initial)
        for name, size in (("state_measured", 2 * n), ("torque_measured", n), ("status_age", 1),
                           ("status_arrival", 1), ("status_seq", 1), ("overrun", 1),
                           ("counts", len(self.COUNTS))):
            self.DeclareVectorOutputPort(name, size, self._output(name),
                                         {self._decision.ticket()})

    def start_from(self, context, x: np.ndarray, tau: np.ndarray) -> None:
        """The measured state and torque until a status is read (the status the program waited
        for: never the zeros, which the controller would take for a jump of the joints). Not a
        status read: it is neither counted nor fresh."""
        s = self._state(context).copy()
        H, n = self._HEAD, self._n
        s[H:H + 2 * n], s[H + 2 * n:] = x, tau
        context.SetDiscreteState(self._xd, s)

    def _decide(self, context):
        n, H, C = self._n, self._HEAD, self._COUNTS
        s = self._state(context).copy()
        now = self._clock.now()
        # (not before the first decision, nor after decisions that had no status to hold on:
        # a controller waiting for its hand has not overrun)
        overrun = bool(s[self._SEQ] >= 0 and now - s[self._PREVIOUS] > self._stale + RESOLUTION)
        s[C + 4] += overrun
        arrival = _arrival_bound(s[self._PREVIOUS])
        lost, messages = self.inbox.since(int(s[self._READ]))
        s[self._READ] += lost + len(messages)
        s[C + 5] += lost
        newest = None
        for data in messages:
            msg = decoded(hand_status_t, data)
            if msg is None or status_problem(msg, self._names) is not None:
                s[C + 1] += 1
            elif msg.seq == s[self._SEQ]:
                s[C + 2] += 1
            elif msg.seq < s[self._SEQ]:
                s[C + 3] += 1
            else:
                s[C] += 1
                s[self._SEQ], newest = msg.seq, msg
        if newest is not None:
            s[self._ARRIVAL] = arrival
            s[H:H + n], s[H + n:H + 2 * n] = newest.position, newest.velocity
            s[H + 2 * n:] = newest.torque_measured
        s[self._PREVIOUS] = now
        return s, {"state_measured": s[H:H + 2 * n], "torque_measured": s[H + 2 * n:],
                   "status_age": [now - s[self._ARRIVAL]], "status_arrival": [s[self._ARRIVAL]],
                   "status_seq": [s[self._SEQ]],
                   "overrun": [float(overrun)], "counts": s[C:C + len(self.COUNTS)]}


class PoseMonitor(_Guard):
    """One tactile sensor's newest valid pose, and whether it is fresh enough to grasp on.

    Reads every tactile_pose_t on the ``inbox`` (bus.Inbox on TACTILE_POSE_<sensor_id>) in
    arrival order; a message is rejected when undecodable or translators.pose_problem says so.
    Its age is judged as StatusMonitor's. Output ``pose`` [usable, contact, e_ssim, depth, roll,
    pitch] (TactilePoseReceiver's layout; usable = 1 while the newest valid pose is at most
    ``stale_pose`` s old, else 0 with that pose's values, zeros before one), ``age`` [s] and
    ``counts`` [accepted, rejected].
    """

    # State: [read, previous decision's clock, newest's arrival, accepted, rejected, pose (5)]
    def __init__(self, sensor_id: int, period: float, inbox, clock, stale_pose: float):
        super().__init__()
        self._sensor_id, self.inbox, self._clock, self._stale = sensor_id, inbox, clock, stale_pose
        initial = np.zeros(10)
        initial[1:3] = [np.nan, UNKNOWN_ARRIVAL]
        self._declare_decision(initial.size, period, initial)
        for name, size in (("pose", 6), ("age", 1), ("counts", 2)):
            self.DeclareVectorOutputPort(name, size, self._output(name),
                                         {self._decision.ticket()})

    def _decide(self, context):
        s = self._state(context).copy()
        now = self._clock.now()
        arrival = _arrival_bound(s[1])
        lost, messages = self.inbox.since(int(s[0]))
        s[0] += lost + len(messages)
        for data in messages:
            msg = decoded(tactile_pose_t, data)
            if msg is None or pose_problem(msg, self._sensor_id) is not None:
                s[4] += 1
            else:
                s[3] += 1
                s[2] = arrival
                s[5:] = [float(msg.contact), msg.e_ssim, msg.depth, msg.roll, msg.pitch]
        s[1] = now
        age = now - s[2]
        usable = float(age <= self._stale + RESOLUTION)
        return s, {"pose": np.concatenate(([usable], s[5:])), "age": [age], "counts": s[3:5]}


class EstopLatch(_Guard):
    """The e-stop as this process knows it: latched, and repeated on the bus while it stops.

    Reads every estop_t on the ``inbox`` (bus.Inbox on the e-stop channel) in arrival order. An
    e-stop event is its message's ``utime`` (the issuer's wall clock when it was issued): a
    message newer than the latest event (utime above it) makes ``stop`` the state; one as old or
    older (a repeat, or a stop that crossed a later release on the bus) changes nothing. So a
    stop latches until a release issued after it, and one release releases every stop issued
    before it. While stopped, the latched stop message is re-published unchanged on ``lcm``
    every ``repeat_period`` s, so that a process that starts later (a restarted hand driver, a
    second controller) learns of it within that period; a release is not repeated.

    Outputs ``estop`` [1 while stopped] and ``counts`` [events, repeats or older, rejected].
    """

    # State: [read, stopped, latest event's utime, events, repeats, rejected]
    def __init__(self, lcm, channel: str, inbox, period: float, repeat_period: float):
        super().__init__()
        self._lcm, self._channel, self.inbox = lcm, channel, inbox
        self._stops: dict[float, bytes] = {}  # recent stop messages by utime, for the repeats
        self._declare_decision(6, period, np.array([0.0, 0.0, -np.inf, 0.0, 0.0, 0.0]))
        self.DeclareVectorOutputPort("estop", 1, self._output("estop"), {self._decision.ticket()})
        self.DeclareVectorOutputPort("counts", 3, self._output("counts"),
                                     {self._decision.ticket()})
        self.DeclarePeriodicPublishEvent(repeat_period, 0.0, self._repeat)

    def _decide(self, context):
        s = self._state(context).copy()
        lost, messages = self.inbox.since(int(s[0]))
        s[0] += lost + len(messages)
        s[5] += lost
        for data in messages:
            msg = decoded(estop_t, data)
            if msg is None:
                s[5] += 1
            elif msg.utime > s[2]:
                s[1], s[2] = float(msg.stop), float(msg.utime)
                s[3] += 1
                if msg.stop:
                    self._stops[s[2]] = data
                    while len(self._stops) > 8:
                        del self._stops[min(self._stops)]
            else:
                s[4] += 1
        return s, {"estop": s[1:2], "counts": s[3:6]}

    def _repeat(self, context) -> None:
        s, _ = self._decision.Eval(context)
        if s[1]:
            self._lcm.Publish(self._channel, self._stops[s[2]])


class CommandGuard(_Guard):
    """What the controller side publishes, given what the controller wants.

    Inputs ``torque_desired`` (n), optional ``mode_desired`` (default MODE_TORQUE) and
    ``position_desired`` (default: the measured position), ``state_measured`` [q; v],
    ``status_age`` [s], ``status_seq``, ``overrun`` (StatusMonitor), ``estop`` (EstopLatch) and
    ``pose_1``, ``pose_2`` (PoseMonitor). Outputs ``command`` [mode; position; torque] (the
    HandCommandSender's input) and ``reason`` (protocol.Reason).

    No status yet: MODE_NONE. Otherwise MODE_HOLD with zero torque, in this order of reasons,
    on: an e-stop; an overrun; a status older than ``stale_status``; an unknown or NONE mode; a
    TORQUE wish while a pose is not usable (when ``require_contact_frames``; without it the
    controller grasps on its antipodal guess of the normals, hardware/README.md); a non-finite
    torque. Otherwise torques are rate limited then clamped, and position targets clamped to the
    joint ranges. ``position`` is the target in MODE_POSITION and the measured position in
    every other command. After a hold for a stale status, an overrun or missing contact frames
    the torque ramps on from the last one published before it, which the hand kept applying in
    its HOLD (HandDriver latches it), so that a grasp is not loosened by a late status; after
    any other hold it ramps up again from zero at the rate limit.
    """

    _HELD_TORQUE_KEPT = (Reason.STALE_STATUS, Reason.OVERRUN, Reason.NO_CONTACT_FRAMES)

    def __init__(self, limits: JointLimits, period: float, stale_status: float,
                 torque_rate_limit: float, require_contact_frames: bool = True):
        super().__init__()
        n = self._n = limits.torque.size
        self._limits = limits
        self._stale = stale_status
        self._max_step = torque_rate_limit * period
        self._require_frames = require_contact_frames
        self._torque = self.DeclareVectorInputPort("torque_desired", n)
        self._mode = self.DeclareVectorInputPort("mode_desired", 1)
        self._position = self.DeclareVectorInputPort("position_desired", n)
        self._x = self.DeclareVectorInputPort("state_measured", 2 * n)
        self._age = self.DeclareVectorInputPort("status_age", 1)
        self._seq = self.DeclareVectorInputPort("status_seq", 1)
        self._overrun = self.DeclareVectorInputPort("overrun", 1)
        self._estop = self.DeclareVectorInputPort("estop", 1)
        self._poses = [self.DeclareVectorInputPort(f"pose_{i}", 6) for i in (1, 2)]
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
        position = q
        if mode == MODE_POSITION and self._position.HasValue(context):
            position = self._position.Eval(context)
        desired = self._torque.Eval(context)
        if self._seq.Eval(context)[0] < 0:
            reason = Reason.NO_STATUS
        elif self._estop.Eval(context)[0]:
            reason = Reason.ESTOP
        elif self._overrun.Eval(context)[0]:
            reason = Reason.OVERRUN
        elif not self._age.Eval(context)[0] <= self._stale + RESOLUTION:
            reason = Reason.STALE_STATUS
        elif mode not in MODES or mode == MODE_NONE:
            reason = Reason.INVALID_COMMAND
        elif (mode == MODE_TORQUE and self._require_frames
              and not all(p.Eval(context)[0] for p in self._poses)):
            reason = Reason.NO_CONTACT_FRAMES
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
        ramp_from = previous if reason in self._HELD_TORQUE_KEPT else torque
        return (np.concatenate(([float(reason)], ramp_from)),
                {"command": np.concatenate(([float(mode)], position, torque)),
                 "reason": [float(reason)]})


class HandDriver(LeafSystem):
    """The hand's side: which command to obey, and the joint torques that result.

    Reads every hand_command_t on the ``inbox`` (bus.Inbox on the command channel) at each
    period, in arrival order. Inputs ``state_measured`` [q; v] and ``estop`` (EstopLatch).
    Outputs ``torque`` (to the joints), ``driver`` [mode, last accepted command seq, reason]
    (HandStatusSender), ``command_header`` [present, valid, seq, status_seq, mode] of the newest
    command read (obeyed or not; zeros before one) and ``counts`` [accepted, invalid,
    guard_time, duplicate, out_of_order, lost].

    A command is invalid when undecodable, when translators.command_problem says so, or when it
    refers to a status this driver never sent (status_seq out of range: below 0 or above the
    newest status seq, round(t / period)); rejected for the guard time when read within
    ``command_guard_time`` of the driver's first decision (its first status goes out then); a
    duplicate or out of order as for statuses; else accepted. Ages are judged on ``clock`` as
    StatusMonitor's. HOLD (the position and torque latched on entering HOLD, with a PD about
    that position, so that a grasp is held without a jump) until a command is accepted, when the
    newest accepted one is older than ``stale_command`` or is MODE_NONE, and while an e-stop is
    latched. POSITION: PD to the clamped targets. Every torque is rate limited then clamped.
    Like a motor driver's, the torque is computed at each period from that instant's command
    and state, and applied over the next period.
    """

    COUNTS = ("accepted", "invalid", "guard_time", "duplicate", "out_of_order", "lost")
    # State: [reason, applied mode, commanded mode, last seq, its arrival, read, previous
    #         decision's clock, started (first decision's clock), latched, counts (6),
    #         newest command read (5), hold_q (n), target_q (n), target_tau (n), tau (n),
    #         hold_tau (n)]
    (_REASON, _APPLIED, _COMMANDED, _SEQ, _ARRIVAL, _READ, _PREVIOUS, _STARTED,
     _LATCHED) = range(9)
    _COUNTS = 9
    _RECEIVED = 15
    _HEAD = 20

    def __init__(self, limits: JointLimits, period: float, config, inbox, clock):
        super().__init__()
        n = self._n = limits.torque.size
        self._limits = limits
        self._period = period
        self._config = config
        self.inbox, self._clock = inbox, clock
        self._max_step = config.torque_rate_limit * period
        self._x = self.DeclareVectorInputPort("state_measured", 2 * n)
        self._estop = self.DeclareVectorInputPort("estop", 1)
        initial = np.zeros(self._HEAD + 5 * n)
        initial[:9] = [Reason.NO_COMMAND, MODE_HOLD, MODE_NONE, -1.0, UNKNOWN_ARRIVAL, 0.0,
                       np.nan, np.nan, 0.0]
        self._xd = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        H = self._HEAD
        for name, size, part in (("torque", n, slice(H + 3 * n, H + 4 * n)),
                                 ("driver", 3, [self._APPLIED, self._SEQ, self._REASON]),
                                 ("command_header", 5, slice(self._RECEIVED, self._RECEIVED + 5)),
                                 ("counts", 6, slice(self._COUNTS, self._COUNTS + 6))):
            self.DeclareVectorOutputPort(
                name, size, lambda c, o, part=part: o.SetFromVector(
                    c.get_discrete_state(self._xd).value()[part]), {self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        discrete_state.set_value(self._xd, self._decide(context))

    def _read(self, s, now: float, newest_status_seq: int) -> None:
        """Reads the inbox into the state ``s``: counts, newest accepted command, targets."""
        n, H, C, c = self._n, self._HEAD, self._COUNTS, self._config
        arrival = _arrival_bound(s[self._PREVIOUS])
        lost, messages = self.inbox.since(int(s[self._READ]))
        s[self._READ] += lost + len(messages)
        s[C + 5] += lost
        for data in messages:
            msg = decoded(hand_command_t, data)
            valid = msg is not None and command_problem(msg, n) is None
            if msg is not None:
                s[self._RECEIVED:self._RECEIVED + 5] = [1.0, float(valid), msg.seq,
                                                        msg.status_seq, msg.mode]
            if not valid or not 0 <= msg.status_seq <= newest_status_seq:
                s[C + 1] += 1
            elif now - s[self._STARTED] < c.command_guard_time - RESOLUTION:
                s[C + 2] += 1
            elif msg.seq == s[self._SEQ]:
                s[C + 3] += 1
            elif msg.seq < s[self._SEQ]:
                s[C + 4] += 1
            else:
                s[C] += 1
                s[self._COMMANDED], s[self._SEQ], s[self._ARRIVAL] = msg.mode, msg.seq, arrival
                s[H + n:H + 2 * n] = np.clip(msg.position, self._limits.lower, self._limits.upper)
                s[H + 2 * n:H + 3 * n] = msg.torque

    def _decide(self, context):
        n, H, c = self._n, self._HEAD, self._config
        s = context.get_discrete_state(self._xd).value().copy()
        now = self._clock.now()
        if np.isnan(s[self._STARTED]):
            s[self._STARTED] = now
        self._read(s, now, round(context.get_time() / self._period))
        s[self._PREVIOUS] = now
        hold_q, target_q = s[H:H + n], s[H + n:H + 2 * n]
        target_tau, previous = s[H + 2 * n:H + 3 * n], s[H + 3 * n:H + 4 * n]
        hold_tau = s[H + 4 * n:]
        x = self._x.Eval(context)
        q, v = x[:n], x[n:]
        if self._estop.Eval(context)[0]:
            reason = Reason.ESTOP
        elif s[self._SEQ] < 0:
            reason = Reason.GUARD_TIME if s[self._COUNTS + 2] else Reason.NO_COMMAND
        elif not now - s[self._ARRIVAL] <= c.stale_command + RESOLUTION:
            reason = Reason.STALE_COMMAND
        elif s[self._COMMANDED] == MODE_NONE:
            reason = Reason.NO_COMMAND
        else:
            reason = Reason.OK
        mode = int(s[self._COMMANDED]) if reason == Reason.OK else MODE_HOLD
        if mode == MODE_HOLD and (s[self._APPLIED] != MODE_HOLD or not s[self._LATCHED]):
            hold_q[:], hold_tau[:] = q, previous  # latched on entering HOLD
            s[self._LATCHED] = 1.0
        if mode == MODE_TORQUE:
            desired = target_tau
        elif mode == MODE_HOLD:
            desired = hold_tau + c.hold_kp * (hold_q - q) - c.hold_kd * v
        else:
            desired = c.hold_kp * (target_q - q) - c.hold_kd * v
        tau = limit_torque(desired, previous, self._limits, self._max_step)
        s[self._REASON], s[self._APPLIED] = reason, mode
        s[H + 3 * n:H + 4 * n] = tau
        return s
