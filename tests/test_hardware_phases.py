"""The grasp's phases on the deploy path (section "System Integration"): `pinch-drake hardware` on
a scenario with ``phases`` closes in position mode and switches to torque mode when the tactile
poses on the wire report contact on both tips, through the lock-step mock peer
(tests/hardware_peer.py: both diagrams on memq://, every message relayed through Python)."""

import numpy as np
import pytest

from hardware_peer import LockstepPeer
from pinch_drake.control.grasp_phase import Phase
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.control.modes import MODE_HOLD, MODE_POSITION, MODE_TORQUE

CONFIG = HardwareConfig(command_guard_time=0.02)
PERIOD = 0.001
LOG_PERIOD = 0.002  # the fake hand's


@pytest.fixture(scope="module")
def peer():
    peer = LockstepPeer("grasp_cube", CONFIG)
    peer.run(1.0)  # grasp_cube touches at about 0.38 s
    return peer


def test_closing_is_position_commands_from_where_the_hand_is(peer):
    phases = peer.scenario.phases
    closing = [m for m in peer.commands if m.mode == MODE_POSITION]
    assert len(closing) > 300
    targets = np.array([m.position for m in closing])
    q0 = np.asarray(peer.first_status.position)
    assert np.max(np.abs(targets[0] - q0)) <= phases.closing_speed * PERIOD + 1e-12
    steps = np.abs(np.diff(targets, axis=0))
    assert np.all(steps <= phases.closing_speed * PERIOD + 1e-12)
    to_go = np.abs(targets - np.asarray(phases.closing_q))
    assert np.all(np.diff(to_go, axis=0) <= 1e-12)  # every joint heads for closing_q
    assert not any(np.any(m.torque) for m in closing)  # position mode carries no torque


def test_closing_switches_to_torque_once_both_tips_touch(peer):
    modes = np.array([m.mode for m in peer.commands])
    switch = int(np.argmax(modes == MODE_TORQUE))
    # The first command holds (the statuses it read had waited for the controller to start).
    assert modes[0] == MODE_HOLD and switch > 1 and np.all(modes[1:switch] == MODE_POSITION)
    assert np.all(modes[switch:] == MODE_TORQUE)  # no lost contact, no re-closing
    distance = peer.hand_log("signed_distance")
    t_hand = np.arange(distance.shape[1]) * LOG_PERIOD
    both = t_hand[np.argmax(np.all(distance <= 0, axis=0))]
    t_switch = peer.commands[switch].seq * PERIOD
    # Flags come with the tactile poses (every tactile_pose_period, sensor i's (2 i - 1) periods
    # into it), then must hold for the debounce; a tick each way for the wire.
    latest = (both + CONFIG.tactile_pose_period + 3 * PERIOD + peer.scenario.phases.contact_debounce
              + 2 * PERIOD)
    print(f"both tips touch at {both:.3f} s, first torque command at {t_switch:.3f} s")
    assert both < t_switch <= latest
    phase = peer.controller_log("phase")[:, -1]
    assert phase[0] == Phase.GRASPING and phase[4] == 0
    assert phase[3] <= t_switch <= phase[3] + PERIOD + 1e-9  # switched, then published


def test_the_hand_obeys_each_phase_and_the_grasp_builds_up(peer):
    applied = peer.hand_log("driver")[0]
    t_hand = np.arange(applied.size) * LOG_PERIOD
    t_switch = peer.controller_log("phase")[3, -1]
    obeying = t_hand > CONFIG.command_guard_time + 2 * LOG_PERIOD
    before, after = obeying & (t_hand < t_switch), t_hand > t_switch + 2 * LOG_PERIOD
    assert np.all(applied[before] == MODE_POSITION)
    assert np.all(applied[after] == MODE_TORQUE)
    forces = peer.hand_log("contact_forces")[:, -1].reshape(2, 3)
    f_d = peer.scenario.controller.f_d
    assert np.all(np.linalg.norm(forces, axis=1) > 0.5 * f_d)
