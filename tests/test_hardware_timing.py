"""How old a status may be when a command is computed from it, and how each message is counted:
the controller's StatusMonitor and CommandGuard through the lock-step mock peer
(tests/hardware_peer.py), one behaviour per test. Clocks are the peer's (each side's ticks x
period), so these tests are about the rules, not this machine's timing (test_hardware_e2e.py
measures that over udpm)."""

import dataclasses as dc

import numpy as np
import pytest

from hardware_peer import LockstepPeer, corrupt_status
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_command_t, hand_status_t
from pinch_drake.control.modes import MODE_HOLD, MODE_TORQUE
from pinch_drake.hardware.protocol import Reason

CONFIG = HardwareConfig(command_guard_time=0.02)
PERIOD = 0.001
STEP = CONFIG.torque_rate_limit * PERIOD


def reasons(peer) -> np.ndarray:
    return peer.controller_log("reason")[0].astype(int)


def obeyed(peer) -> list[int]:
    """Indices of the commands that are not HOLD (what a hand obeys as given)."""
    return [k for k, m in enumerate(peer.commands) if m.mode != MODE_HOLD]


def test_the_first_command_holds_on_statuses_that_waited_for_the_controller():
    """The controller starts 300 ms after the hand's first status, which it started from
    (waiting, building, initialising: `pinch-drake hardware` took 134 to 785 ms): the statuses
    queued meanwhile are read by its first decision, which cannot know how long they waited,
    so it holds; no command a hand obeys is computed from the waited-for status or from any
    status older than stale_status."""
    peer = LockstepPeer(config=CONFIG, controller_start_delay=0.3)
    peer.run(0.45)
    waited = peer.first_status.seq
    assert peer.commands[0].mode == MODE_HOLD and reasons(peer)[0] == Reason.STALE_STATUS
    assert any(m.mode == MODE_TORQUE for m in peer.commands)
    assert all(peer.commands[k].status_seq != waited for k in obeyed(peer))
    ages = [peer.status_age_of(k) for k in obeyed(peer)]
    print(f"status ages of the {len(ages)} obeyed commands: max {max(ages) * 1e3:.1f} ms (the "
          f"waited-for status was {peer.command_clock[0] - peer.status_clock[waited]:.3f} s old "
          f"at the first command)")
    assert max(ages) <= CONFIG.stale_status


def test_no_command_is_computed_from_a_status_older_than_the_stale_limit_since_it_arrived():
    """Statuses delayed by 0-8 ms on the wire (so also reordered) and 20 % dropped: every
    command a hand obeys was computed from a status that had arrived at most stale_status
    before. (A delay on the wire itself is invisible to the controller: ages count from
    arrival, hardware/README.md "Timing".)"""
    rng = np.random.default_rng(3)
    peer = LockstepPeer(config=CONFIG)
    in_flight = []

    def delay(ch, d):
        if ch != CONFIG.status_channel:
            return [(ch, d)]
        if rng.random() >= 0.2:
            in_flight.append((peer.clock_time + rng.integers(0, 9) * PERIOD, d))
        due = [item for item in in_flight if item[0] <= peer.clock_time + 1e-12]
        for item in due:
            in_flight.remove(item)
        return [(ch, data) for _, data in due]

    peer.to_controller = delay
    peer.run(0.4)
    ages = [peer.status_age_of(k, since="delivered") for k in obeyed(peer)]
    assert len(ages) > 100
    assert max(ages) <= CONFIG.stale_status + 1e-12
    assert np.any(reasons(peer) == Reason.STALE_STATUS)  # gaps over 5 ms happened and held


def test_a_status_gap_of_stale_status_is_tolerated():
    """Statuses on every 5th tick only: the newest is always at most 5 ms old when the next is
    read, so once the controller has read one fresh status it never holds for a stale one."""
    peer = LockstepPeer(config=CONFIG)
    count = [0]

    def every_fifth(ch, d):
        if ch != CONFIG.status_channel:
            return [(ch, d)]
        count[0] += 1
        return [(ch, d)] if count[0] % 5 == 0 else []

    peer.to_controller = every_fifth
    peer.run(0.2)
    r = reasons(peer)
    fresh = np.argmax(r != Reason.STALE_STATUS)
    assert 0 < fresh <= 5 and not np.any(r[fresh:] == Reason.STALE_STATUS)


def test_a_status_gap_one_period_longer_holds():
    peer = LockstepPeer(config=CONFIG)
    count = [0]

    def every_sixth(ch, d):
        if ch != CONFIG.status_channel:
            return [(ch, d)]
        count[0] += 1
        return [(ch, d)] if count[0] % 6 == 0 else []

    peer.to_controller = every_sixth
    peer.run(0.2)
    r = reasons(peer)[20:]
    assert np.sum(r == Reason.STALE_STATUS) == pytest.approx(r.size / 6, abs=2)


def test_a_stalled_controller_counts_the_overrun_holds_and_resumes_from_the_held_torque():
    """The controller stops for 20 ms (as under SIGSTOP) while the hand goes on: its next
    decision comes 21 ms after the last one, so it cannot have read statuses or published in
    between; it holds (reason overrun), counts it once, and its torques then ramp on from those
    it published before the stall, which the hand kept applying."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.1)
    before = len(peer.commands)
    last_torque = np.asarray(peer.commands[-1].torque)
    assert peer.commands[-1].mode == MODE_TORQUE and np.abs(last_torque).max() > 3 * STEP
    peer.stall_controller(0.02)
    peer.run(0.05)
    after = peer.commands[before:]
    assert after[0].mode == MODE_HOLD and not any(after[0].torque)
    assert peer.command_clock[before] - peer.command_clock[before - 1] == pytest.approx(0.021)
    assert peer.status_counts()["overruns"] == 1
    assert Reason.OVERRUN in reasons(peer)
    resumed = next(m for m in after if m.mode == MODE_TORQUE)
    assert np.abs(np.asarray(resumed.torque) - last_torque).max() <= STEP + 1e-12
    assert peer.commands[-1].mode == MODE_TORQUE


def test_each_invalid_status_is_counted_once():
    """82 invalid statuses, up to 5 in one tick between the valid ones: 82 rejected."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.05)
    sent = [0]

    def add_invalid(ch, d):
        if ch != CONFIG.status_channel or sent[0] >= 82:
            return [(ch, d)]
        k = min(5, 82 - sent[0])
        sent[0] += k
        bad = corrupt_status(d, position=[float("nan")] * 8)
        return [(ch, bad)] * k + [(ch, d)]

    before = peer.status_counts()
    peer.to_controller = add_invalid
    peer.run(0.05)
    counts = peer.status_counts()
    assert sent[0] == 82
    assert counts["rejected"] - before["rejected"] == 82
    assert counts["accepted"] - before["accepted"] == 50  # every valid one, once


def test_replays_and_duplicates_are_counted_as_such():
    """1000 duplicates of the newest status (10 per tick) and 21 replays of older ones: 1000
    duplicates, 21 out of order, each valid status accepted once."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.05)
    history, sent = [], {"duplicate": 0, "replay": 0}

    def duplicate_and_replay(ch, d):
        if ch != CONFIG.status_channel:
            return [(ch, d)]
        out = [(ch, d)]
        if sent["duplicate"] < 1000:
            out += [(ch, d)] * 10
            sent["duplicate"] += 10
        if sent["replay"] < 21 and len(history) > 10:
            out.append((ch, history[-10]))
            sent["replay"] += 1
        history.append(d)
        return out

    before = peer.status_counts()
    peer.to_controller = duplicate_and_replay
    peer.run(0.1)
    counts = {k: v - before[k] for k, v in peer.status_counts().items()}
    assert sent == {"duplicate": 1000, "replay": 21}
    assert counts["duplicate"] == 1000 and counts["out_of_order"] == 21
    assert counts["accepted"] == 100 and counts["rejected"] == 0


def test_corrupt_bytes_are_rejected_and_counted_not_raised():
    """Random bytes, a truncated status and a command on the status channel: 3 rejected."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.05)
    rng = np.random.default_rng(0)
    injected = []

    def corrupt(ch, d):
        if ch != CONFIG.status_channel or injected:
            return [(ch, d)]
        injected[:] = [rng.bytes(200), d[:len(d) // 2], hand_command_t().encode()]
        return [(ch, x) for x in injected] + [(ch, d)]

    before = peer.status_counts()
    peer.to_controller = corrupt
    peer.run(0.01)
    assert peer.status_counts()["rejected"] - before["rejected"] == 3
    assert reasons(peer)[-1] == Reason.OK


def test_the_hand_counts_each_command_once():
    """Each command delivered three times, and every 10th followed by a replay of an older one:
    the hand's counts say so."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.05)
    history = []

    def triple_and_replay(ch, d):
        if ch != CONFIG.command_channel:
            return [(ch, d)]
        history.append(d)
        out = [(ch, d)] * 3
        if len(history) % 10 == 0:
            out.append((ch, history[-5]))
        return out

    before = peer.command_counts()
    peer.to_hand = triple_and_replay
    peer.run(0.1)
    peer.to_hand = lambda ch, d: []
    peer.run(0.002)
    counts = {k: v - before[k] for k, v in peer.command_counts().items()}
    # the one or two in flight when the filter started are counted once, as accepted
    assert counts["duplicate"] == 2 * 100 and counts["out_of_order"] == 10
    assert counts["accepted"] in (101, 102) and counts["invalid"] == 0


def test_torque_waits_for_a_usable_pose_from_both_sensors():
    """Sensor 2's poses never arrive: the controller never commands TORQUE (reason
    no_contact_frames); once they come, it does."""
    peer = LockstepPeer(config=CONFIG)
    pose_2 = f"{CONFIG.tactile_pose_channel}2"
    peer.to_controller = lambda ch, d: [] if ch == pose_2 else [(ch, d)]
    peer.run(0.1)
    assert peer.commands and all(m.mode == MODE_HOLD for m in peer.commands)
    assert np.all(reasons(peer)[5:] == Reason.NO_CONTACT_FRAMES)
    peer.to_controller = lambda ch, d: [(ch, d)]
    peer.run(0.03)
    assert peer.commands[-1].mode == MODE_TORQUE


def test_the_antipodal_fallback_grasps_without_poses():
    """contact_frames_fallback: antipodal, no pose ever: TORQUE on the guessed normals (the
    documented risk)."""
    peer = LockstepPeer(config=dc.replace(CONFIG, contact_frames_fallback="antipodal"))
    peer.to_controller = lambda ch, d: [(ch, d)] if ch == CONFIG.status_channel else []
    peer.run(0.05)
    assert peer.commands[-1].mode == MODE_TORQUE
    assert not np.any(reasons(peer) == Reason.NO_CONTACT_FRAMES)


def test_poses_older_than_stale_pose_hold_and_the_torque_resumes_from_the_held_one():
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.1)
    held = np.asarray(peer.commands[-1].torque)
    peer.to_controller = lambda ch, d: [(ch, d)] if ch == CONFIG.status_channel else []
    peer.run(CONFIG.stale_pose + 0.01)
    assert reasons(peer)[-1] == Reason.NO_CONTACT_FRAMES
    first_hold = next(k for k, m in enumerate(peer.commands) if k > 50 and m.mode == MODE_HOLD)
    # held after the last pose that arrived: sensor 1's at 0.091 s, 0.1 s later (+ a tick)
    assert peer.command_clock[first_hold] == pytest.approx(0.091 + CONFIG.stale_pose + PERIOD,
                                                          abs=1.5 * PERIOD)
    last_before = np.asarray(peer.commands[first_hold - 1].torque)
    peer.to_controller = lambda ch, d: [(ch, d)]
    peer.run(0.03)
    resumed = next(m for m in peer.commands[first_hold:] if m.mode == MODE_TORQUE)
    assert np.abs(np.asarray(resumed.torque) - last_before).max() <= STEP + 1e-12
    assert np.abs(held).max() > 0


def test_across_a_hand_restart_the_controller_holds_and_the_new_hand_rejects_its_commands():
    """A new hand driver starts its seq at 0 again: the controller drops its statuses as out of
    order (below the newest it accepted) and holds; the new driver rejects the old controller's
    commands (their status_seq names statuses it never sent). Restart both."""
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.1)
    before = peer.status_counts()
    peer.restart_hand()
    peer.run(0.08)
    counts = {k: v - before[k] for k, v in peer.status_counts().items()}
    assert counts["accepted"] == 0 and counts["out_of_order"] >= 79
    r = reasons(peer)
    assert np.all(r[-70:] == Reason.STALE_STATUS)
    hand = peer.command_counts()
    assert hand["accepted"] == 0 and hand["invalid"] >= 70
    assert peer.hand_reason() != Reason.OK


@pytest.mark.parametrize("sent_at, mode", [(0.004, MODE_TORQUE), (0.0051, MODE_HOLD)])
def test_a_command_whose_status_went_stale_before_it_was_sent_goes_out_as_hold(sent_at, mode):
    """The process stalled between the decision and the send: by the time the sender stamps the
    command, its status (arrived at 0 s) is older than stale_status, so it sends HOLD, zero
    torque, instead."""
    from pinch_drake.hardware.bus import ManualClock
    from pinch_drake.hardware.translators import HandCommandSender

    clock = ManualClock(sent_at)
    sender = HandCommandSender(8, PERIOD, clock, CONFIG.stale_status)
    context = sender.CreateDefaultContext()
    sender.GetInputPort("command").FixValue(context, np.concatenate(([MODE_TORQUE],
                                                                     np.zeros(8), np.ones(8))))
    sender.GetInputPort("status_seq").FixValue(context, [3])
    sender.GetInputPort("status_arrival").FixValue(context, [0.0])
    msg = sender.get_output_port().Eval(context)
    assert msg.mode == mode and (any(msg.torque) == (mode == MODE_TORQUE))
