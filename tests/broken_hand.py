"""A hand driver written from hardware/README.md alone, with defects that can be switched on one
by one, for the tests of `pinch-drake hand-check` (tests/test_hand_check.py).

With no defect it follows the README (and hand-check passes it); each defect breaks one rule.
Its "plant" is a damped inertia per joint (no object, no gravity). It runs stepped (``step(now)``,
lock step on memq://) or as a process in real time:

    python tests/broken_hand.py --lcm-url URL --defects hold_drops_torque,never_stale \\
        [--real-time-rate R] [--duration S] [--invalid N] [--duplicate N] [--replay N] [--json F]

(the last ones add invalid, duplicated and replayed statuses, for the controller's counts).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time

import numpy as np

from pinch_drake.hardware.lcmtypes import estop_t, hand_command_t, hand_status_t

# The README's constants (hardware/README.md), written out here as a driver writer would.
PERIOD = 0.001
MODE_NONE, MODE_HOLD, MODE_POSITION, MODE_TORQUE = 0, 1, 2, 3
STALE_COMMAND, GUARD_TIME, ESTOP_REPEAT = 0.05, 0.2, 0.02
HOLD_KP, HOLD_KD, RATE_LIMIT, TORQUE_LIMIT = 2.0, 0.05, 50.0, 0.3
NAMES = [f"finger{f}/j{j}" for f in (1, 2) for j in (1, 2, 3, 4)]
INERTIA, DAMPING = 2e-3, 0.01

# defect -> the hand-check checks it must fail (tests/test_hand_check.py)
DEFECTS = {
    "seq_skips": {"status_seq"},            # seq jumps by 2 every 20th status
    "half_rate": {"status_rate"},           # a status every other period only
    "gaps": {"status_gaps"},                # statuses pause for 8 ms every 250 ms
    "utime_offset": {"utime"},              # utime 5 s ahead of the wall clock
    "idle_fault": {"status_fields", "starts_holding"},  # fault "idle" before any command
    "no_guard": {"guard_time"},             # obeys commands from its first status
    "wrong_mode": {"position_mode", "estop_release"},  # reports TORQUE while in POSITION
    "hold_drops_torque": {"hold_latching"},  # HOLD latches the position, not the torque
    "none_obeyed": {"none_holds"},          # MODE_NONE keeps the previous mode
    "accepts_invalid": {"invalid_rejected"},  # no status_seq range or seq order check
    "never_stale": {"stale_command_hold"},  # no stale-command hold
    "ignores_estop": {"estop_hold", "estop_repeated"},  # neither latches nor repeats it
    "no_estop_repeat": {"estop_repeated"},  # latches it, never re-publishes it
}


class BrokenHand:
    """``step(now)``: reads the commands and e-stops that arrived, decides, applies, publishes one
    status (``now``: this driver's clock [s])."""

    def __init__(self, lcm, defects=(), status_channel="HAND_STATUS",
                 command_channel="HAND_COMMAND", estop_channel="HAND_ESTOP", inject=None):
        unknown = set(defects) - set(DEFECTS)
        if unknown:
            raise ValueError(f"unknown defects {sorted(unknown)}")
        self.defects = set(defects)
        self.lcm, self.status_channel, self.estop_channel = lcm, status_channel, estop_channel
        self.commands, self.estops = [], []
        lcm.Subscribe(command_channel, self.commands.append)
        lcm.Subscribe(estop_channel, self.estops.append)
        n = len(NAMES)
        self.q, self.v, self.tau = np.zeros(n), np.zeros(n), np.zeros(n)
        self.hold_q, self.hold_tau = np.zeros(n), np.zeros(n)
        self.target_q, self.target_tau = np.zeros(n), np.zeros(n)
        self.mode, self.commanded, self.fault = MODE_HOLD, MODE_NONE, "no_command"
        self.seq, self.status_count = 0, 0
        self.command_seq, self.command_arrival = -1, -math.inf
        self.rejected_in_guard = False
        self.started = None
        self.stop_utime, self.stopped, self.stop_message = -1, False, None
        self.last_repeat = -math.inf
        self.latched = False
        # extra messages on the status channel, spread over the first 1000 statuses: invalid
        # ones (NaN position), duplicates of the status just sent, replays of an older one
        self.inject = dict(inject or {})
        self.injected = {"valid": 0, "invalid": 0, "duplicate": 0, "replay": 0}
        self._sent: list[bytes] = []

    def _valid(self, msg) -> bool:
        n = len(NAMES)
        if msg.num_joints != n or len(msg.position) != n or len(msg.torque) != n:
            return False
        if not all(math.isfinite(x) for x in list(msg.position) + list(msg.torque)):
            return False
        if msg.mode not in (MODE_NONE, MODE_HOLD, MODE_POSITION, MODE_TORQUE) or msg.seq < 0:
            return False
        return "accepts_invalid" in self.defects or 0 <= msg.status_seq <= self.seq

    def _read(self, now: float) -> None:
        for data in self.estops:
            try:
                msg = estop_t.decode(data)
            except ValueError:
                continue
            if msg.utime > self.stop_utime and "ignores_estop" not in self.defects:
                self.stop_utime, self.stopped = msg.utime, msg.stop
                self.stop_message = data if msg.stop else None
                self.last_repeat = now
        self.estops.clear()
        for data in self.commands:
            try:
                msg = hand_command_t.decode(data)
            except ValueError:
                continue
            if not self._valid(msg):
                continue
            if now - self.started < GUARD_TIME and "no_guard" not in self.defects:
                self.rejected_in_guard = True
                continue
            if msg.seq <= self.command_seq and "accepts_invalid" not in self.defects:
                continue
            if msg.mode == MODE_NONE and "none_obeyed" in self.defects:
                self.command_seq, self.command_arrival = msg.seq, now
                continue
            self.command_seq, self.command_arrival = msg.seq, now
            self.commanded = msg.mode
            self.target_q, self.target_tau = np.array(msg.position), np.array(msg.torque)
        self.commands.clear()

    def step(self, now: float) -> None:
        if self.started is None:
            self.started = now
        self._read(now)
        if self.stopped:
            fault = "estop"
        elif self.command_seq < 0:
            fault = "guard_time" if self.rejected_in_guard else (
                "idle" if "idle_fault" in self.defects else "no_command")
        elif now - self.command_arrival > STALE_COMMAND and "never_stale" not in self.defects:
            fault = "stale_command"
        elif self.commanded == MODE_NONE:
            fault = "no_command"
        else:
            fault = ""
        mode = self.commanded if fault == "" else MODE_HOLD
        if mode == MODE_HOLD and (self.mode != MODE_HOLD or not self.latched):
            self.hold_q = self.q.copy()
            self.hold_tau = self.tau.copy() if "hold_drops_torque" not in self.defects else 0 * self.tau
            self.latched = True
        if mode == MODE_TORQUE:
            desired = self.target_tau
        elif mode == MODE_HOLD:
            desired = self.hold_tau + HOLD_KP * (self.hold_q - self.q) - HOLD_KD * self.v
        else:
            desired = HOLD_KP * (self.target_q - self.q) - HOLD_KD * self.v
        step = RATE_LIMIT * PERIOD
        self.tau = np.clip(np.clip(desired, self.tau - step, self.tau + step), -TORQUE_LIMIT,
                           TORQUE_LIMIT)
        self.mode, self.fault = mode, fault
        self.v += (self.tau - DAMPING * self.v) / INERTIA * PERIOD
        self.q += self.v * PERIOD
        if self.stopped and self.stop_message is not None and now - self.last_repeat >= \
                ESTOP_REPEAT - 1e-9 and "no_estop_repeat" not in self.defects:
            self.lcm.Publish(self.estop_channel, self.stop_message)
            self.last_repeat = now
        self._publish_status()

    def _publish_status(self) -> None:
        k = self.status_count
        self.status_count += 1
        if "half_rate" in self.defects and k % 2:
            return
        if "gaps" in self.defects and k % 250 >= 242:
            return
        msg = hand_status_t()
        msg.utime = time.time_ns() // 1000 + (5_000_000 if "utime_offset" in self.defects else 0)
        msg.seq = self.seq
        msg.command_seq = self.command_seq
        msg.mode = MODE_TORQUE if "wrong_mode" in self.defects and self.mode == MODE_POSITION \
            else self.mode
        msg.fault = self.fault
        msg.num_joints = len(NAMES)
        msg.joint_name = NAMES
        msg.position, msg.velocity, msg.torque_measured = (self.q.tolist(), self.v.tolist(),
                                                           self.tau.tolist())
        data = msg.encode()
        self.lcm.Publish(self.status_channel, data)
        self.injected["valid"] += 1
        self._sent = (self._sent + [data])[-20:]
        for kind, total in self.inject.items():
            due = -(-total * min(k + 1, 1000) // 1000) - self.injected[kind]  # spread evenly
            for _ in range(max(due, 0)):
                if kind == "invalid":
                    msg.position = [math.nan] * len(NAMES)
                    extra = msg.encode()
                elif kind == "duplicate":
                    extra = data
                elif len(self._sent) > 10:
                    extra = self._sent[-10]
                else:
                    continue
                self.lcm.Publish(self.status_channel, extra)
                self.injected[kind] += 1
        self.seq += 2 if "seq_skips" in self.defects and k % 20 == 19 else 1


class _Lcm:
    """The Python lcm module's LCM with DrakeLcm's three methods, every message queued (a
    driver reads each command)."""

    def __init__(self, url: str):
        import lcm

        self._lcm = lcm.LCM(url)

    def Subscribe(self, channel, handler):
        self._lcm.subscribe(f"^{channel}$", lambda _, data: handler(data)).set_queue_capacity(
            10_000)

    def Publish(self, channel, data):
        self._lcm.publish(channel, data)

    def HandleSubscriptions(self, timeout_ms):
        while self._lcm.handle_timeout(timeout_ms) > 0:
            pass


def main(argv=None) -> int:
    from pinch_drake.hardware.realtime import sleep_until

    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--lcm-url", required=True)
    parser.add_argument("--defects", default="", help="comma-separated names of DEFECTS")
    parser.add_argument("--real-time-rate", type=float, default=1.0)
    parser.add_argument("--duration", type=float, default=10.0, help="hand seconds")
    for kind in ("invalid", "duplicate", "replay"):
        parser.add_argument(f"--{kind}", type=int, default=0,
                            help=f"{kind} statuses to add over the first 1000")
    parser.add_argument("--json", help="write the statuses sent, by kind")
    args = parser.parse_args(argv)
    defects = [d for d in args.defects.split(",") if d]
    lcm = _Lcm(args.lcm_url)
    hand = BrokenHand(lcm, defects, inject={"invalid": args.invalid,
                                            "duplicate": args.duplicate,
                                            "replay": args.replay})
    start = time.monotonic()
    for k in range(int(round(args.duration / PERIOD))):
        sleep_until(start + k * PERIOD / args.real_time_rate)
        lcm.HandleSubscriptions(0)
        hand.step((time.monotonic() - start) * args.real_time_rate)
    if args.json:
        with open(args.json, "w") as f:
            json.dump(hand.injected, f)
    return 0


if __name__ == "__main__":
    sys.exit(main())
