"""The guards on both ends of the wire, one behaviour per test, through the lock-step mock peer
(tests/hardware_peer.py: both diagrams in this process on memq://, every message relayed through
Python, each side on a clock the peer sets). Timing and counting: test_hardware_timing.py;
e-stop: test_hardware_estop.py."""

import dataclasses as dc
import math

import numpy as np
import pytest
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from hardware_peer import LockstepPeer, corrupt_command, corrupt_status
from pinch_drake.control.modes import MODE_HOLD, MODE_NONE, MODE_POSITION, MODE_TORQUE
from pinch_drake.hand import make_finger_plant, make_hand
from pinch_drake.hardware.bus import Inbox, ManualClock
from pinch_drake.hardware.commands import fake_hand_log, wait_for_status
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.controller import build_hardware_controller, start_from_status
from pinch_drake.hardware.lcmtypes import hand_command_t
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hardware.safety import CommandGuard, HandDriver, joint_limits
from pinch_drake.hardware.station import joint_names
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario

# A short guard time so that the grasp starts after 20 ms of hand time.
CONFIG = HardwareConfig(command_guard_time=0.02)
PLANT, INSTANCES = make_finger_plant(make_hand("sim_finger"))
LIMITS = joint_limits(PLANT, INSTANCES, CONFIG, 0.015)
STALE_TICKS = round(CONFIG.stale_status / 0.001)


@pytest.fixture
def peer():
    return LockstepPeer(config=CONFIG)


def assert_commands_safe(commands) -> None:
    """Finite, within the torque limits, and rate limited between torque-mode commands."""
    step = CONFIG.torque_rate_limit * 0.001 + 1e-12
    previous = None
    for msg in commands:
        u = np.asarray(msg.torque)
        assert np.all(np.isfinite(u)) and np.all(np.isfinite(msg.position))
        assert np.all(np.abs(u) <= LIMITS.torque + 1e-12)
        if msg.mode == MODE_TORQUE and previous is not None and previous.mode == MODE_TORQUE:
            assert np.all(np.abs(u - np.asarray(previous.torque)) <= step)
        previous = msg


def reasons(peer) -> np.ndarray:
    return peer.controller_log("reason")[0].astype(int)


def test_no_command_before_the_first_status():
    lcm = DrakeLcm("memq://")
    scenario = load_scenario("sim_cube")
    diagram = build_hardware_controller(resolve(scenario), lcm, CONFIG).diagram
    published = []
    lcm.Subscribe(CONFIG.command_channel, lambda d: published.append(hand_command_t.decode(d)))
    assert not wait_for_status(lcm, CONFIG.status_channel, joint_names(PLANT, INSTANCES), 0.05)
    simulator = Simulator(diagram)  # a diagram run without waiting: it still commands nothing
    simulator.AdvanceTo(0.02)
    lcm.HandleSubscriptions(0)
    assert published and all(m.mode == MODE_NONE and not any(m.torque) for m in published)
    assert set(reasons_of(diagram, simulator)) == {Reason.NO_STATUS}


def reasons_of(diagram, simulator):
    return diagram.GetSubsystemByName("log.reason").FindLog(simulator.get_context()).data()[0]


def test_hand_rejects_commands_within_its_guard_time(peer):
    peer.run(0.05)
    driver = peer.hand_log("driver")
    t = np.arange(driver.shape[1]) * 0.002
    counts = peer.hand_log("driver_counts")[:, -1]
    assert counts[2] > 0  # rejected for the guard time
    early = t < CONFIG.command_guard_time
    assert np.all(driver[1, early] == -1)  # no command accepted
    assert np.all(driver[2, early] != Reason.OK)
    assert driver[0, -1] == MODE_TORQUE and driver[2, -1] == Reason.OK


def test_dropped_statuses_never_make_an_unsafe_command(peer):
    rng = np.random.default_rng(1)
    status = CONFIG.status_channel
    peer.to_controller = lambda ch, d: [] if ch == status and rng.random() < 0.1 else [(ch, d)]
    peer.run(0.5)
    assert_commands_safe(peer.commands)
    assert np.mean(reasons(peer) == Reason.OK) > 0.95


def test_reordered_statuses_are_dropped_not_used(peer):
    late, count, delivered_late = [], [0], [0]

    def deliver_every_other_one_late(ch, d):
        """Statuses 1, 2, 3, 4, 5 ... arrive as 2, 1, 4, 3, ...: each odd one a tick late."""
        if ch != CONFIG.status_channel:
            return [(ch, d)]
        count[0] += 1
        if count[0] % 2 == 0:
            return [(ch, d)]
        out, late[:] = late[:], [(ch, d)]
        delivered_late[0] += len(out)
        return out

    peer.to_controller = deliver_every_other_one_late
    peer.run(0.3)
    counts = peer.status_counts()
    assert delivered_late[0] > 100
    assert counts["out_of_order"] == delivered_late[0]  # each one behind a newer one, once
    assert counts["accepted"] + counts["out_of_order"] == count[0] - 1  # one still held back
    seqs = [m.status_seq for m in peer.commands]
    assert np.all(np.diff(seqs) >= 0)
    assert_commands_safe(peer.commands)


def test_a_20ms_freeze_of_the_hand_holds_and_recovers_from_the_held_torque(peer):
    peer.run(0.1)
    assert reasons(peer)[-1] == Reason.OK
    last_status_tick = peer.delivered_status_ticks[-1]
    sent_before = len(peer.commands)
    peer.hand_alive = False
    peer.run(0.02)
    peer.hand_alive = True
    peer.run(0.05)
    r = reasons(peer)
    hold_ticks = np.flatnonzero(r == Reason.STALE_STATUS)
    hold_ticks = hold_ticks[hold_ticks > last_status_tick]
    assert hold_ticks.size > 0
    # The last status was read at that tick, so it arrived after the tick before: it may be
    # older than 5 ms from 5 ticks on, and the controller holds then.
    assert hold_ticks[0] - last_status_tick == STALE_TICKS
    assert r[-1] == Reason.OK
    hold = [m for m in peer.commands if m.mode == MODE_HOLD]
    assert hold and all(not any(m.torque) for m in hold)
    # torque mode resumes from the torque the hand held, not from zero (no loosened grasp)
    k = next(i for i, m in enumerate(peer.commands) if m.mode == MODE_HOLD and i >= sent_before)
    before = np.asarray(peer.commands[k - 1].torque)
    after = next(np.asarray(m.torque) for m in peer.commands[k:] if m.mode == MODE_TORQUE)
    step = CONFIG.torque_rate_limit * 0.001
    assert np.abs(before).max() > 3 * step
    assert np.abs(after - before).max() <= step + 1e-12
    assert_commands_safe(peer.commands)


def test_a_killed_hand_leaves_the_controller_holding(peer):
    peer.run(0.1)
    peer.hand_alive = False
    peer.run(0.1)
    r = reasons(peer)
    assert np.all(r[-90:] == Reason.STALE_STATUS)
    assert all(m.mode == MODE_HOLD for m in peer.commands[-90:])


@pytest.mark.parametrize("fields, name", [
    ({"position": [math.nan] + [0.0] * 7}, "nan"),
    ({"num_joints": 7, "joint_name": [f"j{k}" for k in range(7)], "position": [0.0] * 7,
      "velocity": [0.0] * 7, "torque_measured": [0.0] * 7}, "num_joints"),
    ({"mode": 9}, "mode"),
])
def test_a_bad_status_is_rejected(peer, fields, name):
    peer.run(0.1)
    corrupt = [0]

    def inject(ch, d):
        if ch == CONFIG.status_channel and corrupt[0] < 3:
            corrupt[0] += 1
            return [(ch, corrupt_status(d, **fields))]
        return [(ch, d)]

    peer.to_controller = inject
    peer.run(0.05)
    assert peer.status_counts()["rejected"] == 3
    assert np.all(np.isfinite(peer.controller_log("finger_state")))
    assert_commands_safe(peer.commands)


@pytest.mark.parametrize("fields", [
    {"num_joints": 7, "position": [0.0] * 7, "torque": [0.0] * 7},
    {"torque": [math.inf] * 8},
    {"mode": -1},
    {"status_seq": 10 ** 9},
])
def test_a_bad_command_is_rejected_by_the_hand(peer, fields):
    peer.run(0.1)
    before = peer.command_counts()
    peer.to_hand = lambda ch, d: [(ch, corrupt_command(d, **fields))]
    peer.run(0.02)
    peer.to_hand = lambda ch, d: []
    peer.run(0.002)  # the hand reads what was on its way
    counts = peer.command_counts()
    assert counts["invalid"] - before["invalid"] == 20  # each one, once
    assert counts["accepted"] - before["accepted"] == 2  # those on their way before
    torque = peer.hand_log("joint_torques")
    assert np.all(np.isfinite(torque)) and np.all(np.abs(torque) <= LIMITS.torque[:, None] + 1e-12)


def test_stale_commands_make_the_hand_hold_position(peer):
    peer.run(0.2)
    peer.to_hand = lambda ch, d: []
    peer.run(0.1)
    driver = peer.hand_log("driver")
    stale = np.flatnonzero(driver[2] == Reason.STALE_COMMAND)
    assert stale.size and driver[0, -1] == MODE_HOLD
    # it holds from 50 ms after the last command on (log samples every 2 ms)
    assert abs(stale[0] * 0.002 - (0.2 + CONFIG.stale_command)) <= 0.006
    v = peer.hand_log("finger_state")[8:, -1]
    assert np.max(np.abs(v)) < 0.05


def guard_output(desired, previous=None, mode=MODE_TORQUE, position=None, age=0.0, seq=7,
                 overrun=0.0, poses=(1.0, 1.0), require_contact_frames=True):
    guard = CommandGuard(LIMITS, 0.001, CONFIG.stale_status, CONFIG.torque_rate_limit,
                         require_contact_frames)
    context = guard.CreateDefaultContext()
    if previous is not None:
        context.SetDiscreteState(np.concatenate(([0.0], previous)))
    for port, value in (("torque_desired", desired), ("mode_desired", [mode]),
                        ("state_measured", np.zeros(16)), ("status_age", [age]),
                        ("status_seq", [seq]), ("overrun", [overrun]), ("estop", [0.0]),
                        ("pose_1", [poses[0], 1, 0, 0, 0, 0]),
                        ("pose_2", [poses[1], 1, 0, 0, 0, 0])):
        guard.GetInputPort(port).FixValue(context, value)
    if position is not None:
        guard.GetInputPort("position_desired").FixValue(context, position)
    command = guard.GetOutputPort("command").Eval(context)
    return command[0], command[1:9], command[9:], guard.GetOutputPort("reason").Eval(context)[0]


def test_guard_rate_limits_then_clamps_torque():
    step = CONFIG.torque_rate_limit * 0.001
    _, _, u, _ = guard_output(np.full(8, 100.0))
    np.testing.assert_allclose(u, np.full(8, step))
    _, _, u, _ = guard_output(np.full(8, 100.0), previous=LIMITS.torque)
    np.testing.assert_allclose(u, LIMITS.torque)
    _, _, u, _ = guard_output(np.full(8, -100.0), previous=-LIMITS.torque + step / 2)
    np.testing.assert_allclose(u, -LIMITS.torque)


@pytest.mark.parametrize("inputs, mode, reason", [
    ({"desired": np.full(8, math.nan)}, MODE_HOLD, Reason.NONFINITE_TORQUE),
    ({"age": CONFIG.stale_status + 1e-4}, MODE_HOLD, Reason.STALE_STATUS),
    ({"age": math.inf}, MODE_HOLD, Reason.STALE_STATUS),  # arrival unknown
    ({"overrun": 1.0}, MODE_HOLD, Reason.OVERRUN),
    ({"poses": (1.0, 0.0)}, MODE_HOLD, Reason.NO_CONTACT_FRAMES),
    ({"poses": (0.0, 1.0), "require_contact_frames": False}, MODE_TORQUE, Reason.OK),
    ({"poses": (0.0, 0.0), "mode": MODE_POSITION}, MODE_POSITION, Reason.OK),
    ({"seq": -1, "age": math.inf}, MODE_NONE, Reason.NO_STATUS),
])
def test_guard_decides_mode_and_reason(inputs, mode, reason):
    inputs = {"desired": np.zeros(8), **inputs}
    got_mode, _, u, got_reason = guard_output(**inputs)
    assert (got_mode, got_reason) == (mode, reason)
    if mode != MODE_TORQUE:
        assert not u.any()


def test_guard_clamps_position_targets_to_the_joint_limits():
    mode, q, u, reason = guard_output(np.zeros(8), mode=MODE_POSITION, position=np.full(8, 10.0))
    assert mode == MODE_POSITION and reason == Reason.OK and not u.any()
    np.testing.assert_allclose(q, LIMITS.upper)


def test_hand_clamps_position_targets_to_the_joint_limits():
    config = dc.replace(CONFIG, hold_kp=0.1, hold_kd=0.0, torque_rate_limit=1e6,
                        command_guard_time=0.0)
    lcm, clock = DrakeLcm("memq://"), ManualClock()
    driver = HandDriver(LIMITS, 0.001, config, Inbox(lcm, CONFIG.command_channel), clock)
    context = driver.CreateDefaultContext()
    for port, value in (("state_measured", np.zeros(16)), ("estop", [0.0])):
        driver.GetInputPort(port).FixValue(context, value)
    command = hand_command_t()
    command.utime, command.seq, command.status_seq, command.mode = 1, 1, 0, MODE_POSITION
    command.num_joints, command.position, command.torque = 8, [-10.0] * 8, [0.0] * 8
    simulator = Simulator(driver, context)
    simulator.AdvanceTo(0.0015)  # first decision: the driver starts
    lcm.Publish(CONFIG.command_channel, command.encode())
    lcm.HandleSubscriptions(0)
    clock.t = 0.002
    simulator.AdvanceTo(0.0025)  # reads it, then the next decision applies it
    np.testing.assert_allclose(driver.GetOutputPort("torque").Eval(context),
                               config.hold_kp * LIMITS.lower)
    assert driver.GetOutputPort("driver").Eval(context)[0] == MODE_POSITION


def test_torque_limits_are_derived_from_the_fingertip_force():
    # 10 N at the tip: the distal joint's lever is its 18 mm to the tip centre plus r = 15 mm
    np.testing.assert_allclose(LIMITS.torque[3], 10.0 * (0.018 + 0.015))
    np.testing.assert_allclose(LIMITS.torque[:4], LIMITS.torque[4:])
    given = joint_limits(PLANT, INSTANCES, dc.replace(CONFIG, torque_limits=[1, 2, 3, 4]), 0.015)
    np.testing.assert_allclose(given.torque, [1, 2, 3, 4] * 2)


def test_the_controller_starts_from_the_hands_first_status(peer):
    """`pinch-drake hardware` starts the diagram from the status it waited for: from the first
    tick the controller measures it, even before its own monitor has read one, so its rolling
    angles (which integrate joint displacements) do not jump when one arrives; that status is
    not counted, and not fresh."""
    peer.run(0.002)
    first = peer.first_status
    assert np.linalg.norm(first.position) > 0.5
    lcm = DrakeLcm("memq://")
    clock = ManualClock()
    loop = build_hardware_controller(resolve(peer.scenario), lcm, CONFIG, clock=clock)
    diagram = loop.diagram
    simulator = Simulator(diagram)
    start_from_status(loop, simulator.get_mutable_context(), first)
    for k in range(7):
        clock.t = k * 0.001
        simulator.AdvanceTo(clock.t)
        if k == 3:
            lcm.Publish(CONFIG.status_channel, first.encode())  # the same status, arriving late
    log = {name: diagram.GetSubsystemByName(f"log.{name}").FindLog(simulator.get_context()).data()
           for name in ("finger_state", "rolling_angles", "status_counts", "reason")}
    np.testing.assert_array_equal(log["finger_state"],
                                  np.concatenate([first.position, first.velocity])[:, None]
                                  * np.ones(log["finger_state"].shape[1]))
    np.testing.assert_array_equal(log["rolling_angles"], 0.0)
    assert log["status_counts"][0, -1] == 1  # the one that arrived, not the seeded one
    # Before it: no status read (MODE_NONE); after it: fresh, but no tactile poses yet.
    assert log["reason"][0, 0] == Reason.NO_STATUS
    assert log["reason"][0, -1] == Reason.NO_CONTACT_FRAMES


def test_fake_hands_rolling_angles_are_the_controllers(peer):
    """The fake hand's reconstruction of the rolling angles (observed_rolling_angles, from its own
    log) ends where the controller's own angles do, though the controller started integrating
    inside the hand's guard time, before the hand obeyed it; a hand that never got a command
    reports zeros."""
    peer.run(1.0)
    first_ok = np.argmax(peer.controller_log("reason")[0] == Reason.OK) * 0.001
    assert first_ok < CONFIG.command_guard_time
    assert peer.hand_log("driver_counts")[2, -1] > 0  # commands sent within the guard time
    hand = fake_hand_log(peer.hand_loop, peer.hand_sim.get_context(), 1.0)
    controller = peer.controller_log("rolling_angles")
    difference = np.degrees(np.abs(hand.signals["rolling_angles"][:, -1] - controller[:, -1]))
    print("final rolling angles, hand's reconstruction - controller's [deg]:", difference)
    assert np.max(np.abs(np.degrees(controller[:, -1]))) > 1.0
    assert np.max(difference) < 0.05
    alone = LockstepPeer(config=CONFIG)
    alone.to_hand = lambda channel, data: []
    alone.run(0.1)
    log = fake_hand_log(alone.hand_loop, alone.hand_sim.get_context(), 0.1)
    np.testing.assert_array_equal(log.signals["rolling_angles"], 0.0)
