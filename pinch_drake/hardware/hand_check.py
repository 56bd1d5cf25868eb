"""`pinch-drake hand-check`: a hand driver checked against hardware/README.md from the
controller's side of the wire.

A HandChecker plays the controller against a running hand driver: it sends commands through a
fixed script (within the guard time, then POSITION, TORQUE, HOLD, MODE_NONE, invalid commands,
silence, an e-stop and its release) and records every status and e-stop message with the time
it arrived; ``results()`` then judges, check by check (CHECKS), whether the driver did what the
README says a hand must. It shares no code with the fake hand's HandDriver beyond the wire types
and the README's constants: a second reading of the protocol. ``run_real_time`` drives it
against a bus (the command, `pinch-drake hand-check`, in hardware/commands.py); the tests also
step it in lock step with a hand on memq://.

The script moves the fingers a little: POSITION commands hold them where they are, the TORQUE
step adds ``check_torque`` (0.05 N m) to each joint's measured torque for 30 ms, and HOLD keeps
that torque. Run it with the fingers free (no object) and an e-stop at hand. Start it before the
hand driver: the guard time can only be checked from the driver's first status.
"""

from __future__ import annotations

import dataclasses as dc
import math
import select
import time

import numpy as np

from pinch_drake.hardware.lcmtypes import estop_t, hand_command_t, hand_status_t
from pinch_drake.control.modes import (MODE_HOLD, MODE_NAMES, MODE_NONE, MODE_POSITION,
                                       MODE_TORQUE, MODES)
from pinch_drake.hardware.protocol import HAND_FAULTS, wall_utime
from pinch_drake.hardware.translators import decoded

# What each check asks of the hand (hardware/README.md), in the order of the report.
CHECKS = {
    "status_fields": "every status decodes, with num_joints > 0 joint names and values, the same "
                     "names throughout, finite values, a known mode and fault, and a command_seq "
                     "that is -1 or the seq of a command sent",
    "status_seq": "seq +1 per status (gaps, i.e. lost messages, at most 1 %), never repeated or "
                  "going back",
    "status_rate": "one status per control period (within 5 %), by the hand's utime",
    "status_gaps": "no gap between statuses longer than stale_status (the controller would "
                   "hold), by the hand's utime",
    "utime": "utime the wall clock (median within 1 s of this machine's on arrival), never "
             "going back",
    "starts_holding": "from its first status (seq 0) until it accepts a command: mode HOLD, "
                      "command_seq -1, fault no_command (guard_time once commands arrived)",
    "guard_time": "commands rejected for command_guard_time after the first status (fault "
                  "guard_time), the first one accepted then",
    "position_mode": "POSITION commands obeyed: mode POSITION, fault \"\", command_seq following "
                     "the commands",
    "torque_mode": "TORQUE commands obeyed: mode TORQUE, fault \"\", torque_measured the "
                   "commanded torque",
    "hold_latching": "HOLD latches the position and the torque applied on entering it: "
                     "torque = latched + hold_kp (q_latched - q) - hold_kd v",
    "none_holds": "a MODE_NONE command is not obeyed: mode HOLD, fault no_command",
    "invalid_rejected": "commands with NaN, the wrong num_joints, a status_seq the hand never "
                        "sent, or a seq below the newest, are not accepted",
    "stale_command_hold": "stale_command after the last command: mode HOLD, fault "
                          "stale_command, not earlier",
    "estop_hold": "an e-stop: mode HOLD, fault estop, commands not obeyed while it lasts",
    "estop_repeated": "the latched e-stop re-published unchanged every estop_repeat_period",
    "estop_release": "after its release: commands obeyed again, the e-stop no longer repeated",
}

CHECK_TORQUE = 0.05  # N m added to each joint's measured torque in the TORQUE step

# After the first command was accepted: (segment, duration [s], what is sent each period).
SCRIPT = (("position", 0.05, "position"), ("torque", 0.03, "torque"), ("hold", 0.1, "hold"),
          ("none", 0.03, "none"), ("recover", 0.03, "position"), ("invalid", 0.03, "invalid"),
          ("valid", 0.03, "position"), ("silence", 0.1, None), ("resume", 0.05, "position"),
          ("estop", 0.12, "position"), ("release", 0.06, "position"))
_MODES = {"position": MODE_POSITION, "torque": MODE_TORQUE, "hold": MODE_HOLD, "none": MODE_NONE,
          "invalid": MODE_POSITION}


@dc.dataclass
class Check:
    name: str
    passed: bool
    detail: str

    def __post_init__(self):
        self.passed = bool(self.passed)

    def as_dict(self) -> dict:
        return {"name": self.name, "passed": bool(self.passed), "detail": self.detail,
                "requirement": CHECKS[self.name]}


@dc.dataclass
class _Received:
    arrival: float  # the checker's clock [hand s]
    wall: float  # time.time() on arrival [s]
    msg: object  # the decoded message, None when undecodable


def _shape_problem(msg: hand_status_t) -> str | None:
    n = msg.num_joints
    if n <= 0:
        return f"num_joints {n}"
    if any(len(a) != n for a in (msg.joint_name, msg.position, msg.velocity,
                                 msg.torque_measured)):
        return "an array's length differs from num_joints"
    return None


def _structure_problem(msg: hand_status_t, names) -> str | None:
    n = msg.num_joints
    if n <= 0:
        return f"num_joints {n}"
    if any(len(a) != n for a in (msg.joint_name, msg.position, msg.velocity,
                                 msg.torque_measured)):
        return "an array's length differs from num_joints"
    if len(set(msg.joint_name)) != n:
        return "joint names repeat"
    if names is not None and list(msg.joint_name) != names:
        return "joint names or order changed"
    if not all(math.isfinite(x) for a in (msg.position, msg.velocity, msg.torque_measured)
               for x in a):
        return "non-finite value"
    if msg.mode not in MODES:
        return f"mode {msg.mode} unknown"
    if msg.fault not in HAND_FAULTS:
        return f"fault '{msg.fault}' is not one of the README's"
    return None


class HandChecker:
    """The controller's side of the wire, scripted, and the judge of what the hand did.

    ``receive(channel, data, now)`` for every message on the status and e-stop channels (``now``:
    this checker's clock on arrival, hand seconds); ``tick(now)`` once per ``period`` returns the
    (channel, bytes) to publish then. ``done`` once the script is over or ``wait`` s passed
    without a status; ``results()`` gives one Check per entry of CHECKS. ``slack`` [s]: how much
    earlier or later than the README's instant a reaction may come and still pass; ``rate``: the
    real-time rate, which turns the hand's utime into hand seconds; ``sent_by_utime``: judge the
    hand's status rate and gaps by its utime (its own clock: this checker's delays in reading are
    not the hand's), else by arrival (lock step, where the test's clock is the only one).
    """

    def __init__(self, config, period: float = 0.001, slack: float = 0.02,
                 check_torque: float = CHECK_TORQUE, wait: float = 10.0, rate: float = 1.0,
                 sent_by_utime: bool = True):
        self.config, self.period, self.slack, self.rate = config, period, slack, rate
        self.sent_by_utime = sent_by_utime
        self.check_torque, self.wait = check_torque, wait
        self.statuses: list[_Received] = []
        self.estops: list[_Received] = []
        self.sent: list[tuple[float, hand_command_t, str, bool]] = []  # clock, msg, segment, valid
        self.segments: dict[str, list[float]] = {}  # name -> [start, end]
        self.estop_utime = self.release_utime = None
        self.done = self.timed_out = False
        self._seq = 0
        self._first_tick = self._script_start = self._segment = None
        self._segment_q = self._segment_tau = None

    @property
    def t0(self) -> float | None:
        """The arrival of the first status."""
        return self.statuses[0].arrival if self.statuses else None

    def receive(self, channel: str, data: bytes, now: float) -> None:
        if channel == self.config.status_channel:
            self.statuses.append(_Received(now, time.time(), decoded(hand_status_t, data)))
        elif channel == self.config.estop_channel:
            self.estops.append(_Received(now, time.time(), decoded(estop_t, data)))

    def _latest(self) -> hand_status_t | None:
        for s in reversed(self.statuses):
            if s.msg is not None and _shape_problem(s.msg) is None:
                return s.msg
        return None

    def tick(self, now: float) -> list[tuple[str, bytes]]:
        if self._first_tick is None:
            self._first_tick = now
        latest = self._latest()
        if self.done:
            return []
        if latest is None:
            if now - self._first_tick > self.wait:
                self.done = self.timed_out = True
            return []
        if self._script_start is None:
            accepted = any(s.msg is not None and s.msg.command_seq >= 0 for s in self.statuses)
            if accepted or now > self.t0 + self.config.command_guard_time + self.slack + 0.05:
                self._script_start = now
            else:
                self._enter("guard", now, latest)
                return [self._command("position", latest, now)]
        end = self._script_start
        for name, duration, kind in SCRIPT:
            end += duration
            if now < end:
                self._enter(name, now, latest)
                out = []
                if name == "estop" and self.estop_utime is None:
                    out.append(self._estop(True))
                if name == "release" and self.release_utime is None:
                    out.append(self._estop(False))
                if kind is not None:
                    out.append(self._command(kind, latest, now))
                return out
        self._enter(None, now, latest)
        self.done = True
        return []

    def _enter(self, name, now, latest) -> None:
        if name == self._segment:
            return
        if self._segment is not None:
            self.segments[self._segment][1] = now
        if name is not None:
            self.segments[name] = [now, math.inf]
        self._segment = name
        self._segment_q = np.asarray(latest.position, dtype=float)
        self._segment_tau = np.asarray(latest.torque_measured, dtype=float)

    def _estop(self, stop: bool) -> tuple[str, bytes]:
        msg = estop_t()
        msg.utime, msg.stop = wall_utime(), stop
        msg.source, msg.reason = "pinch-drake hand-check", "conformance check"
        if stop:
            self.estop_utime = msg.utime
        else:
            self.release_utime = msg.utime
        return self.config.estop_channel, msg.encode()

    def _command(self, kind: str, latest: hand_status_t, now: float) -> tuple[str, bytes]:
        n = latest.num_joints
        msg = hand_command_t()
        msg.utime, msg.seq, msg.status_seq, msg.mode = wall_utime(), self._seq, latest.seq, \
            _MODES[kind]
        msg.num_joints, msg.position, msg.torque = n, self._segment_q.tolist(), [0.0] * n
        valid = True
        if kind == "torque":
            msg.torque = (self._segment_tau + self.check_torque).tolist()
        elif kind == "invalid":
            valid = False
            variant = self._seq % 4
            if variant == 0:
                msg.position = [math.nan] * n
            elif variant == 1:
                msg.num_joints, msg.position, msg.torque = n + 1, [0.0] * (n + 1), [0.0] * (n + 1)
            elif variant == 2:
                msg.status_seq = latest.seq + 100_000  # a status the hand never sent
            else:
                msg.seq = max(self._seq - 50, 0)  # below the newest: a replay
        self._seq += 1
        self.sent.append((now, msg, self._segment, valid))
        return self.config.command_channel, msg.encode()

    # -- judging -------------------------------------------------------------------------------

    def results(self) -> list[Check]:
        if not self.statuses:
            why = f"no status on {self.config.status_channel} within {self.wait:g} s"
            return [Check(name, False, why) for name in CHECKS]
        return [getattr(self, f"_check_{name}")() for name in CHECKS]

    def _good(self) -> list[_Received]:
        """Statuses that decode and have a usable structure."""
        names = None
        out = []
        for s in self.statuses:
            if s.msg is not None and _structure_problem(s.msg, names) is None:
                names = names or list(s.msg.joint_name)
                out.append(s)
        return out

    def _in(self, segment: str, skip: float = None, after: float = 0.0) -> list[_Received]:
        """Statuses that arrived in ``segment``, from ``skip`` (default: the slack) after its
        start to ``after`` after its end."""
        if segment not in self.segments:
            return []
        start, end = self.segments[segment]
        skip = self.slack if skip is None else skip
        return [s for s in self._good() if start + skip <= s.arrival <= end + after]

    def _missing(self, *segments) -> str | None:
        absent = [s for s in segments if s not in self.segments]
        if absent:
            return (f"not reached (segment {', '.join(absent)}): the hand accepted no command "
                    f"within command_guard_time + slack")
        return None

    def _check_status_fields(self) -> Check:
        sent = {m.seq for _, m, _, _ in self.sent}
        names, bad = None, []
        for s in self.statuses:
            if s.msg is None:
                bad.append("undecodable")
                continue
            problem = _structure_problem(s.msg, names)
            if problem is None and s.msg.command_seq < -1:
                problem = f"command_seq {s.msg.command_seq}"
            if problem is None and s.msg.command_seq >= 0 and s.msg.command_seq not in sent:
                problem = f"command_seq {s.msg.command_seq} was never sent"
            if problem is None:
                names = names or list(s.msg.joint_name)
            else:
                bad.append(problem)
        detail = f"{len(self.statuses)} statuses, {len(bad)} with a problem"
        return Check("status_fields", not bad, detail + (f" (first: {bad[0]})" if bad else ""))

    def _check_status_seq(self) -> Check:
        seqs = np.array([s.msg.seq for s in self.statuses if s.msg is not None])
        steps = np.diff(seqs)
        back = int(np.sum(steps <= 0))
        lost = int(np.sum(steps[steps > 1] - 1))
        passed = back == 0 and lost <= 0.01 * len(seqs)
        return Check("status_seq", passed, f"{len(seqs)} statuses, seq {seqs[0]}..{seqs[-1]}: "
                     f"{lost} missing, {back} repeated or going back")

    def _sent_times(self) -> np.ndarray:
        """When the hand sent each status, in hand seconds (its utime x the real-time rate, or
        the arrival)."""
        if not self.sent_by_utime:
            return np.array([s.arrival for s in self.statuses])
        return np.array([s.msg.utime for s in self.statuses if s.msg is not None]) * 1e-6 \
            * self.rate

    def _check_status_rate(self) -> Check:
        t = self._sent_times()
        if t.size < 3 or t[-1] <= t[0]:
            return Check("status_rate", False, f"{t.size} statuses")
        rate = (t.size - 1) / (t[-1] - t[0])
        expected = 1.0 / self.period
        return Check("status_rate", abs(rate / expected - 1) <= 0.05,
                     f"{rate:.1f} statuses per hand second (expected {expected:.0f})")

    def _check_status_gaps(self) -> Check:
        gaps = np.diff(self._sent_times()) * 1e3
        if gaps.size == 0:
            return Check("status_gaps", False, "one status")
        limit = self.config.stale_status * 1e3
        over = np.flatnonzero(gaps > limit + 1e-6)
        seqs = [s.msg.seq for s in self.statuses if s.msg is not None]
        where = (f" (the first before status seq {seqs[over[0] + 1]})"
                 if over.size and self.sent_by_utime else "")
        return Check("status_gaps", over.size == 0,
                     f"gaps p50 {np.percentile(gaps, 50):.2f}, p99 {np.percentile(gaps, 99):.2f}, "
                     f"max {gaps.max():.2f} ms of hand time; {over.size} over {limit:g} ms{where}")

    def _check_utime(self) -> Check:
        pairs = [(s.msg.utime * 1e-6, s.wall) for s in self.statuses if s.msg is not None]
        offsets = np.abs([u - w for u, w in pairs])
        back = int(np.sum(np.diff([u for u, _ in pairs]) < 0))
        typical = float(np.median(offsets))
        return Check("utime", typical <= 1.0 and back == 0,
                     f"|utime - this clock on arrival|: median {typical * 1e3:.1f} ms, max "
                     f"{offsets.max() * 1e3:.1f} ms; {back} going back")

    def _first_accepted(self) -> _Received | None:
        return next((s for s in self._good() if s.msg.command_seq >= 0), None)

    def _check_starts_holding(self) -> Check:
        first = self.statuses[0].msg
        if first is None or first.seq != 0:
            seq = "undecodable" if first is None else first.seq
            return Check("starts_holding", False, f"the first status seen has seq {seq}: the "
                         f"hand started before hand-check (start hand-check first)")
        accepted = self._first_accepted()
        before = [s.msg for s in self.statuses if s.msg is not None
                  and _shape_problem(s.msg) is None
                  and (accepted is None or s.arrival < accepted.arrival)]
        bad = [m for m in before if m.mode != MODE_HOLD or m.command_seq != -1
               or m.fault not in ("no_command", "guard_time")]
        detail = f"{len(before)} statuses before the first accepted command"
        if bad:
            m = bad[0]
            detail += (f"; {len(bad)} not holding (first: seq {m.seq} mode "
                       f"{MODE_NAMES.get(m.mode, m.mode)}, command_seq {m.command_seq}, fault "
                       f"'{m.fault}')")
        return Check("starts_holding", not bad and bool(before), detail)

    def _check_guard_time(self) -> Check:
        if self.statuses[0].msg is None or self.statuses[0].msg.seq != 0:
            return Check("guard_time", False, "not observed: the hand started before hand-check")
        guard, accepted = self.config.command_guard_time, self._first_accepted()
        if accepted is None or not self.sent:
            return Check("guard_time", False, "no command accepted")
        after = accepted.arrival - self.t0
        first_sent = self.sent[0][0]
        during = [s.msg for s in self._good()
                  if first_sent + self.slack <= s.arrival <= self.t0 + guard - self.slack]
        wrong = [m for m in during if m.fault != "guard_time"]
        passed = abs(after - guard) <= self.slack and not wrong and bool(during)
        detail = (f"first command accepted {after:.4f} s after the first status (guard time "
                  f"{guard:g} s, slack {self.slack:g} s)")
        if wrong:
            detail += f"; {len(wrong)} statuses in it with fault '{wrong[0].fault}'"
        return Check("guard_time", passed, detail)

    def _last_sent_seq(self, before: float) -> int:
        seqs = [m.seq for t, m, _, valid in self.sent if valid and t <= before]
        return max(seqs) if seqs else -1

    def _obeying(self, name: str, segments, mode: int) -> tuple[Check, list]:
        missing = self._missing(*segments)
        if missing:
            return Check(name, False, missing), []
        statuses = [s for seg in segments for s in self._in(seg)]
        bad = [s.msg for s in statuses
               if s.msg.mode != mode or s.msg.fault != ""
               or s.msg.command_seq < self._last_sent_seq(s.arrival - self.slack)]
        detail = f"{len(statuses)} statuses"
        if bad:
            m = bad[0]
            detail += (f", {len(bad)} not obeying (first: mode {MODE_NAMES.get(m.mode, m.mode)}, "
                       f"fault '{m.fault}', command_seq {m.command_seq})")
        return Check(name, not bad and bool(statuses), detail), statuses

    def _check_position_mode(self) -> Check:
        return self._obeying("position_mode", ("position", "resume"), MODE_POSITION)[0]

    def _check_torque_mode(self) -> Check:
        check, statuses = self._obeying("torque_mode", ("torque",), MODE_TORQUE)
        if not statuses:
            return check
        commanded = {m.seq: np.asarray(m.torque) for _, m, seg, _ in self.sent if seg == "torque"}
        errors = [np.max(np.abs(np.asarray(s.msg.torque_measured) - commanded[s.msg.command_seq]))
                  for s in statuses if s.msg.command_seq in commanded]
        worst = max(errors) if errors else math.inf
        tolerance = 0.2 * self.check_torque
        check.passed = check.passed and worst <= tolerance
        check.detail += f"; torque_measured - commanded: up to {worst:.4f} N m ({tolerance:g})"
        return check

    def _check_hold_latching(self) -> Check:
        missing = self._missing("hold")
        if missing:
            return Check("hold_latching", False, missing)
        start, end = self.segments["hold"]
        good = self._good()
        k = next((i for i, s in enumerate(good) if s.arrival >= start
                  and s.msg.mode == MODE_HOLD), None)
        if k is None or k == 0 or good[k].arrival > start + self.slack:
            return Check("hold_latching", False, f"no status in HOLD within {self.slack:g} s of "
                         f"the first HOLD command")
        # Latched: what the last status before HOLD reported. The first status in HOLD may still
        # report the torque of the period before the switch: judged from the next one.
        latched_q = np.asarray(good[k - 1].msg.position)
        latched_tau = np.asarray(good[k - 1].msg.torque_measured)
        kp, kd = self.config.hold_kp, self.config.hold_kd
        residuals, wrong = [], []
        for j in range(k + 1, len(good)):
            s = good[j]
            if s.arrival > end:
                break
            if s.msg.mode != MODE_HOLD or s.msg.fault != "":
                wrong.append(s.msg)
            tau = np.asarray(s.msg.torque_measured)
            # the torque of a period may be reported with that period's state or the next's
            fits = [np.max(np.abs(tau - (latched_tau + kp * (latched_q - np.asarray(m.position))
                                         - kd * np.asarray(m.velocity))))
                    for m in (s.msg, good[j - 1].msg)]
            residuals.append(min(fits))
        tolerance = 0.2 * self.check_torque
        worst = max(residuals)
        observable = np.max(np.abs(latched_tau)) >= 2 * tolerance
        detail = (f"{len(residuals)} statuses in HOLD, latched torque up to "
                  f"{np.max(np.abs(latched_tau)):.3f} N m: torque - the README's HOLD law up to "
                  f"{worst:.4f} N m ({tolerance:g})")
        if not observable:
            detail += "; the latched torque is too small to tell a latch from none"
        if wrong:
            detail += f"; {len(wrong)} not HOLD with fault '' (first: '{wrong[0].fault}')"
        return Check("hold_latching", worst <= tolerance and observable and not wrong, detail)

    def _holding(self, name: str, segment: str, fault: str, skip: float = None,
                 until: float | None = None) -> tuple[list, list]:
        statuses = [s for s in self._in(segment, skip)
                    if until is None or s.arrival <= until]
        return statuses, [s.msg for s in statuses if s.msg.mode != MODE_HOLD
                          or s.msg.fault != fault]

    def _check_none_holds(self) -> Check:
        missing = self._missing("none")
        if missing:
            return Check("none_holds", False, missing)
        statuses, bad = self._holding("none_holds", "none", "no_command")
        detail = f"{len(statuses)} statuses after MODE_NONE commands"
        if bad:
            detail += (f", {len(bad)} not HOLD with fault no_command (first: mode "
                       f"{MODE_NAMES.get(bad[0].mode, bad[0].mode)}, fault '{bad[0].fault}')")
        return Check("none_holds", not bad and bool(statuses), detail)

    def _check_invalid_rejected(self) -> Check:
        missing = self._missing("invalid", "valid")
        if missing:
            return Check("invalid_rejected", False, missing)
        invalid_seqs = {m.seq for _, m, seg, valid in self.sent if seg == "invalid" and not valid
                        and m.seq >= self._last_sent_seq(self.segments["invalid"][0])}
        start, end = self.segments["invalid"][0], self.segments["valid"][0] + self.slack
        seen = [s.msg.command_seq for s in self._good() if start <= s.arrival <= end]
        accepted = sorted(set(seen) & invalid_seqs)
        back = int(np.sum(np.diff(seen) < 0)) if len(seen) > 1 else 0
        sent = sum(1 for _, _, seg, _ in self.sent if seg == "invalid")
        detail = (f"{sent} invalid commands sent; {len(accepted)} accepted, command_seq went "
                  f"back {back} times")
        return Check("invalid_rejected", not accepted and back == 0 and bool(seen), detail)

    def _check_stale_command_hold(self) -> Check:
        missing = self._missing("silence")
        if missing:
            return Check("stale_command_hold", False, missing)
        start, end = self.segments["silence"]
        last = max(t for t, _, _, _ in self.sent if t < start)
        due = last + self.config.stale_command
        statuses = [s for s in self._good() if start <= s.arrival <= end]
        stale = next((s for s in statuses if s.msg.fault == "stale_command"), None)
        if stale is None:
            return Check("stale_command_hold", False, f"no status with fault stale_command in "
                         f"{end - last:.3f} s after the last command")
        early = [s for s in statuses if s.arrival < due - self.slack
                 and s.msg.fault == "stale_command"]
        held = [s for s in statuses if s.arrival >= stale.arrival]
        not_held = [s.msg for s in held if s.msg.mode != MODE_HOLD
                    or s.msg.fault != "stale_command"]
        after = stale.arrival - last
        passed = abs(stale.arrival - due) <= self.slack and not early and not not_held
        return Check("stale_command_hold", passed,
                     f"held with fault stale_command {after:.4f} s after the last command "
                     f"(stale_command {self.config.stale_command:g} s, slack {self.slack:g} s)"
                     + (f"; {len(not_held)} later statuses not holding" if not_held else ""))

    def _check_estop_hold(self) -> Check:
        missing = self._missing("estop")
        if missing:
            return Check("estop_hold", False, missing)
        start, end = self.segments["estop"]
        first = next((s for s in self._good() if s.arrival >= start
                      and s.msg.fault == "estop"), None)
        if first is None:
            return Check("estop_hold", False, "no status with fault estop while the e-stop was on")
        statuses, bad = self._holding("estop_hold", "estop", "estop")
        latency = first.arrival - start
        detail = (f"fault estop {latency * 1e3:.1f} ms after the e-stop; {len(statuses)} statuses "
                  f"during it")
        if bad:
            detail += (f", {len(bad)} not HOLD with fault estop (first: mode "
                       f"{MODE_NAMES.get(bad[0].mode, bad[0].mode)}, fault '{bad[0].fault}')")
        return Check("estop_hold", latency <= self.slack and not bad, detail)

    def _stop_repeats(self) -> list[_Received]:
        """E-stop messages carrying the checker's stop, less the checker's own (which the bus
        hands back to it once)."""
        same = [e for e in self.estops if e.msg is not None and e.msg.utime == self.estop_utime
                and e.msg.stop]
        return same[1:]

    def _check_estop_repeated(self) -> Check:
        missing = self._missing("estop")
        if missing:
            return Check("estop_repeated", False, missing)
        start, end = self.segments["estop"]
        repeats = [e for e in self._stop_repeats() if e.arrival <= end]
        period = self.config.estop_repeat_period
        if len(repeats) < 2:
            return Check("estop_repeated", False, f"{len(repeats)} repeats of the e-stop in "
                         f"{end - start:.3f} s (every {period:g} s expected)")
        gaps = np.diff([start] + [e.arrival for e in repeats])
        unchanged = all(e.msg.source == "pinch-drake hand-check" for e in repeats)
        passed = gaps.max() <= period + self.slack and unchanged
        return Check("estop_repeated", passed,
                     f"{len(repeats)} repeats, gaps up to {gaps.max() * 1e3:.1f} ms (every "
                     f"{period:g} s + slack)" + ("" if unchanged else "; repeats changed it"))

    def _check_estop_release(self) -> Check:
        missing = self._missing("release")
        if missing:
            return Check("estop_release", False, missing)
        start, end = self.segments["release"]
        check, _ = self._obeying("estop_release", ("release",), MODE_POSITION)
        late = [e for e in self._stop_repeats() if e.arrival > start + self.slack]
        check.passed = check.passed and not late
        check.detail += f" after the release; {len(late)} repeats of the stop after it"
        return check


def run_real_time(checker: HandChecker, lcm, clock, period: float,
                  should_stop=lambda: False) -> None:
    """Steps ``checker`` every ``period`` s of ``clock`` against ``lcm`` (a DrakeLcm) until it is
    done, reading the status and e-stop channels through bus.Inbox (every message) in between,
    each message stamped with ``clock`` when it is read."""
    from pinch_drake.hardware.bus import Inbox

    channels = (checker.config.status_channel, checker.config.estop_channel)
    readers = [(channel, Inbox(lcm, channel)) for channel in channels]
    read = {channel: 0 for channel in channels}
    sockets = [inbox.fileno() for _, inbox in readers if inbox.fileno() is not None]

    def take_in():
        lcm.HandleSubscriptions(0)
        now = clock.now()
        for channel, inbox in readers:
            _, messages = inbox.since(read[channel])
            read[channel] = inbox.end
            for data in messages:
                checker.receive(channel, data, now)

    wall_period = period / clock.rate
    due = time.monotonic()
    while not checker.done and not should_stop():
        due = max(due + wall_period, time.monotonic() - wall_period)
        while True:
            take_in()
            remaining = due - time.monotonic()
            if remaining <= 0:
                break
            if sockets:
                select.select(sockets, [], [], remaining)
            else:
                time.sleep(min(remaining, 1e-4))
        for channel, data in checker.tick(clock.now()):
            lcm.Publish(channel, data)
