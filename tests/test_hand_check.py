"""`pinch-drake hand-check` (pinch_drake/hardware/hand_check.py) against hands in lock step on
memq:// (the checker and the hand on one bus, each period: the hand steps, the checker reads and
sends): the fake hand and a README-only driver pass every check; each defect of the broken hand
(tests/broken_hand.py) fails exactly the checks it breaks. Over udpm, as processes:
test_hardware_e2e.py."""

import pytest
from pydrake.lcm import DrakeLcm

from broken_hand import DEFECTS, BrokenHand
from pinch_drake.hardware.bus import ManualClock
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.fake_hand import build_fake_hand, fake_hand_scenario
from pinch_drake.hardware.hand_check import CHECKS, SCRIPT, HandChecker
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import make_simulator

CONFIG = HardwareConfig()
PERIOD = 0.001
SECONDS = CONFIG.command_guard_time + sum(d for _, d, _ in SCRIPT) + 0.1


def check_in_lock_step(start_hand, step_hand) -> HandChecker:
    """``start_hand(lcm, clock)`` makes the hand on the bus, ``step_hand(k)`` advances it to
    period k; the checker reads after each step and publishes what the hand reads next."""
    lcm, clock = DrakeLcm("memq://"), ManualClock()
    checker = HandChecker(CONFIG, PERIOD, slack=0.02, wait=1.0, sent_by_utime=False)
    for channel in (CONFIG.status_channel, CONFIG.estop_channel):
        lcm.Subscribe(channel, lambda data, channel=channel:
                      checker.receive(channel, data, clock.t))
    start_hand(lcm, clock)
    for k in range(int(SECONDS / PERIOD)):
        clock.t = k * PERIOD
        step_hand(k)
        lcm.HandleSubscriptions(0)
        for channel, data in checker.tick(clock.t):
            lcm.Publish(channel, data)
        if checker.done:
            break
    assert checker.done and not checker.timed_out
    return checker


def failed(checker) -> set:
    results = checker.results()
    for r in results:
        print(f"{'PASS' if r.passed else 'FAIL'} {r.name}: {r.detail}")
    assert [r.name for r in results] == list(CHECKS)
    return {r.name for r in results if not r.passed}


def broken_hand(defects):
    hand = {}

    def start(lcm, clock):
        hand["hand"], hand["clock"] = BrokenHand(lcm, defects), clock

    return start, lambda k: hand["hand"].step(hand["clock"].t)


def test_fake_hand_passes_every_check():
    hand = {}

    def start(lcm, clock):
        scenario = fake_hand_scenario(load_scenario("sim_cube"), CONFIG)
        simulator = make_simulator(build_fake_hand(resolve(scenario), lcm, CONFIG, clock=clock))
        simulator.Initialize()
        hand["simulator"] = simulator

    assert failed(check_in_lock_step(start, lambda k: hand["simulator"].AdvanceTo(
        k * PERIOD))) == set()


def test_a_driver_written_from_the_readme_passes_every_check():
    assert failed(check_in_lock_step(*broken_hand(()))) == set()


@pytest.mark.parametrize("defect", DEFECTS)
def test_each_defect_fails_the_checks_it_breaks_and_no_other(defect):
    assert failed(check_in_lock_step(*broken_hand((defect,)))) == DEFECTS[defect]


def test_a_hand_that_never_answers_fails_every_check_saying_so():
    checker = HandChecker(CONFIG, PERIOD, wait=0.01)
    for k in range(20):
        checker.tick(k * PERIOD)
    assert checker.done and checker.timed_out
    results = checker.results()
    assert not any(r.passed for r in results)
    assert all("no status" in r.detail for r in results)
