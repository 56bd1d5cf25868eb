"""The e-stop on the deploy path (safety.EstopLatch on both sides), through the lock-step mock peer
(tests/hardware_peer.py), one behaviour per test: latched until a release issued after it,
repeated while latched so that a process that starts later learns of it, a restarted hand
included. Its latency over udpm between processes: test_hardware_e2e.py."""

import numpy as np
import pytest

from hardware_peer import LockstepPeer
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import estop_t
from pinch_drake.control.modes import MODE_HOLD
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hardware.translators import estop_message

CONFIG = HardwareConfig(command_guard_time=0.02)
PERIOD = 0.001


@pytest.fixture
def peer():
    peer = LockstepPeer(config=CONFIG)
    peer.run(0.1)
    return peer


def controller_reason(peer) -> int:
    return int(peer.controller_log("reason")[0, -1])


def test_estop_latches_both_sides_until_released(peer):
    peer.publish_estop(estop_message(True, "test", "button").encode())
    peer.run(0.05)
    assert controller_reason(peer) == Reason.ESTOP and peer.commands[-1].mode == MODE_HOLD
    assert peer.hand_reason() == Reason.ESTOP
    peer.publish_estop(estop_message(False, "test", "released").encode())
    peer.run(0.05)
    assert controller_reason(peer) == Reason.OK and peer.hand_reason() == Reason.OK


def test_both_sides_hold_within_two_periods_of_the_estop(peer):
    peer.publish_estop(estop_message(True, "test", "button").encode())
    sent = len(peer.commands)
    peer.step()
    assert peer.commands[sent].mode == MODE_HOLD  # the controller's next command
    peer.step()
    assert peer.hand_reason() == Reason.ESTOP  # the hand's next decision but one


def test_a_latched_estop_is_repeated_unchanged_every_repeat_period(peer):
    stop = estop_message(True, "test", "button").encode()
    peer.publish_estop(stop)
    peer.run(0.2)
    repeats = [t for t, data in peer.estops_from_controller if data == stop]
    assert len(repeats) == pytest.approx(0.2 / CONFIG.estop_repeat_period, abs=1)
    np.testing.assert_allclose(np.diff(repeats), CONFIG.estop_repeat_period, atol=1e-9)


def test_a_release_is_not_repeated_and_ends_the_repeats(peer):
    peer.publish_estop(estop_message(True, "test", "button").encode())
    peer.run(0.05)
    peer.publish_estop(estop_message(False, "test", "released").encode())
    n = len(peer.estops_from_controller)
    peer.run(0.1)
    assert len(peer.estops_from_controller) == n


def test_a_restarted_hand_learns_the_latched_estop_within_one_repeat_period(peer):
    """Only the controller saw the e-stop (the hand's bus missed it); the hand restarts: the
    controller's next repeat reaches it, within estop_repeat_period, long before its guard time
    would let it obey a command."""
    stop = estop_message(True, "test", "button").encode()
    peer.controller_lcm.Publish(CONFIG.estop_channel, stop)
    peer.run(0.03)
    assert controller_reason(peer) == Reason.ESTOP
    peer.restart_hand()
    for k in range(int(round(CONFIG.estop_repeat_period / PERIOD)) + 2):
        peer.step()
        if peer.hand_reason() == Reason.ESTOP:
            break
    print(f"restarted hand latched the e-stop after {k + 1} periods")
    assert peer.hand_reason() == Reason.ESTOP
    assert (k + 1) * PERIOD <= CONFIG.estop_repeat_period + 2 * PERIOD


def test_a_stop_that_crossed_its_release_does_not_stop_again(peer):
    """A repeat of a stop arriving after the release issued after it (it crossed the release
    on the bus) is older than the release: nothing changes."""
    stop = estop_message(True, "test", "button")
    release = estop_message(False, "test", "released", utime=stop.utime + 1000)
    for msg in (stop, release, stop):
        peer.publish_estop(msg.encode())
    peer.run(0.05)
    assert controller_reason(peer) == Reason.OK and peer.hand_reason() == Reason.OK


def test_one_release_releases_every_stop_issued_before_it(peer):
    first = estop_message(True, "button 1", "pressed")
    second = estop_message(True, "button 2", "pressed", utime=first.utime + 10)
    for msg in (first, second):
        peer.publish_estop(msg.encode())
    peer.run(0.03)
    assert controller_reason(peer) == Reason.ESTOP
    peer.publish_estop(estop_message(False, "button 1", "released",
                                     utime=second.utime + 10).encode())
    peer.run(0.05)
    assert controller_reason(peer) == Reason.OK and peer.hand_reason() == Reason.OK


def test_the_torque_ramps_up_from_zero_after_an_estop(peer):
    peer.publish_estop(estop_message(True, "test", "button").encode())
    peer.run(0.02)
    peer.publish_estop(estop_message(False, "test", "released").encode())
    sent = len(peer.commands)
    peer.run(0.02)
    first = next(m for m in peer.commands[sent:] if m.mode != MODE_HOLD)
    assert np.abs(first.torque).max() <= CONFIG.torque_rate_limit * PERIOD + 1e-12


def test_undecodable_estop_messages_are_counted_and_change_nothing(peer):
    peer.publish_estop(b"not an estop")
    peer.publish_estop(estop_t().encode()[:10])
    peer.run(0.01)
    latch = peer.controller.GetSubsystemByName("station").GetSubsystemByName("estop_latch")
    counts = latch.GetOutputPort("counts").Eval(latch.GetMyContextFromRoot(
        peer.controller_sim.get_context()))
    assert counts[2] == 2 and controller_reason(peer) == Reason.OK
