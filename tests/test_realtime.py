"""The real-time loop of `hardware` and `fake-hand` (pinch_drake/hardware/realtime.py): absolute
deadlines, catching up late ticks, and the opt-in scheduling flags' errors."""

import ctypes
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import LeafSystem

from pinch_drake.hardware.realtime import CATCH_UP, run_real_time, sleep_until

CLI = str(Path(sys.executable).parent / "pinch-drake")


class StallingCounter(LeafSystem):
    """Counts its periodic updates; the ``stall_at``-th one sleeps ``stall_s`` of wall time."""

    def __init__(self, period: float, stall_at: int, stall_s: float):
        super().__init__()
        self.updates = 0
        self._stall_at, self._stall_s = stall_at, stall_s
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        self.DeclareDiscreteState(1)

    def _update(self, context, state):
        self.updates += 1
        if self.updates == self._stall_at:
            time.sleep(self._stall_s)


def test_sleep_until_wakes_at_an_absolute_deadline():
    deadline = time.monotonic() + 0.02
    sleep_until(deadline)
    woke = time.monotonic()
    assert deadline <= woke < deadline + 0.015
    past = time.monotonic() - 1.0
    start = time.monotonic()
    sleep_until(past)
    assert time.monotonic() - start < 0.005


# Wall period 10 ms (0.1 of real time), so that the machine's own wake-up delays (a few ms when
# shared) stay below a period.
PERIOD, RATE, TICKS = 0.001, 0.1, 30


@pytest.mark.parametrize("stall_periods", [4.5, 25])
def test_a_late_tick_catches_up_then_gives_up_beyond_the_limit(stall_periods):
    counter = StallingCounter(PERIOD, stall_at=10, stall_s=stall_periods * PERIOD / RATE)
    simulator = Simulator(counter)
    timing = run_real_time(simulator, PERIOD, TICKS * PERIOD, RATE)
    summary = timing.summary()
    # Every period is stepped, late or not, and the diagram ends at the duration.
    assert counter.updates == TICKS  # at t = 0, ..., (TICKS - 1) periods
    assert simulator.get_context().get_time() == pytest.approx(TICKS * PERIOD)
    # The stalled tick itself took a period; the next starts int(stall) - 1 periods late.
    assert summary["caught_up_periods"] >= min(int(stall_periods) - 1, CATCH_UP)
    if stall_periods < CATCH_UP:
        assert summary["skipped_ticks"] == 0
        assert summary["ticks"] < TICKS  # fewer loop ticks than periods: one advanced several
    else:
        assert summary["skipped_ticks"] >= int(stall_periods) - CATCH_UP - 1
    assert summary["scheduling"]["policy"] == "other"


def cli(*args, **kwargs):
    return subprocess.run([CLI, "hardware", "sim_cube", "--lcm-url", "memq://", "--duration",
                           "0.01", *args], capture_output=True, text=True, timeout=120, **kwargs)


def assert_user_error(result, *names):
    lines = result.stderr.strip().splitlines()
    assert result.returncode == 2, result.stderr
    assert len(lines) == 1 and "Traceback" not in result.stderr, result.stderr
    for name in names:
        assert name in lines[0], lines[0]


@pytest.mark.slow
def test_bad_priority_and_cpu_are_one_line_errors():
    assert_user_error(cli("--fifo-priority", "0"), "--fifo-priority", "1..99")
    assert_user_error(cli("--cpu", str(os.cpu_count() + 7)), "--cpu")


def drop_cap_sys_nice():
    """In the child, before exec: CAP_SYS_NICE out of the capability bounding set, so the program
    runs as root without the privilege SCHED_FIFO needs (as an ordinary user would)."""
    libc = ctypes.CDLL(None, use_errno=True)
    PR_CAPBSET_DROP, CAP_SYS_NICE = 24, 23
    if libc.prctl(PR_CAPBSET_DROP, CAP_SYS_NICE, 0, 0, 0) != 0:
        raise OSError(ctypes.get_errno(), "prctl(PR_CAPBSET_DROP)")


@pytest.mark.skipif(os.geteuid() != 0 or resource.getrlimit(resource.RLIMIT_RTPRIO)[0] != 0,
                    reason="refusal made by dropping root's CAP_SYS_NICE (rtprio limit 0)")
def test_fifo_refused_without_the_privilege_says_so():
    assert_user_error(cli("--fifo-priority", "10", preexec_fn=drop_cap_sys_nice),
                      "--fifo-priority", "SCHED_FIFO not permitted")
