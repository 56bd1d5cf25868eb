"""Paces a Simulator against the wall clock, one control period per tick, and times the ticks;
optionally under SCHED_FIFO on a pinned CPU with its memory locked (hardware/README.md, "Real
time"). Hand-written rather than Simulator.set_target_realtime_rate, which paces the simulation
but records no tick timing and, once behind, catches up without limit, where a controller must
skip stale ticks (tests/test_realtime.py).
"""

from __future__ import annotations

import ctypes
import dataclasses as dc
import errno
import gc
import os
import time

import numpy as np

from pinch_drake.output import UserError

# Periods a late tick catches up at most: the controller's stale-status limit (5 control periods);
# longer bursts hold the exchange of messages back for longer than the guards allow, and a loop
# that cannot keep up would spend every tick in one (hardware/README.md, "Real time").
CATCH_UP = 5
SPIN = 0.0003  # s: sleep until this close to a tick, then spin (wake-up latency p99 0.1-0.2 ms
#                 under SCHED_FIFO on this machine, a few ms without)
_TIMER_ABSTIME = 1
_MCL_CURRENT, _MCL_FUTURE = 1, 2
_libc = ctypes.CDLL(None, use_errno=True)


class _Timespec(ctypes.Structure):
    _fields_ = [("tv_sec", ctypes.c_long), ("tv_nsec", ctypes.c_long)]


def sleep_until(deadline: float) -> None:
    """Sleeps until time.monotonic() reaches ``deadline`` [s]: clock_nanosleep on CLOCK_MONOTONIC
    (the clock of time.monotonic) with an absolute deadline, so no relative delay is computed and
    an interrupted sleep resumes towards the same instant."""
    seconds = int(deadline)
    request = _Timespec(seconds, int((deadline - seconds) * 1e9))
    while _libc.clock_nanosleep(time.CLOCK_MONOTONIC, _TIMER_ABSTIME, ctypes.byref(request),
                                None) == errno.EINTR:
        pass


def wait_until(due: float) -> None:
    """The loop's wait for a tick: sleep_until SPIN before ``due``, then spin (a sleep alone wakes
    up to a timer slack late)."""
    sleep_until(due - SPIN)
    while time.monotonic() < due:
        pass


def use_real_time_scheduling(fifo_priority: int | None, cpu: int | None) -> None:
    """Opt-in (``--fifo-priority``, ``--cpu``): pins this process to ``cpu`` and runs its thread
    under SCHED_FIFO at ``fifo_priority`` with all its memory locked (no page faults in the
    loop). Raises UserError naming the flag when the OS refuses (SCHED_FIFO and mlockall need
    root or CAP_SYS_NICE / CAP_IPC_LOCK)."""
    if cpu is not None:
        try:
            os.sched_setaffinity(0, {cpu})
        except (OSError, ValueError) as e:
            raise UserError(f"--cpu {cpu}: cannot pin to it ({e}); this machine has CPUs "
                            f"{sorted(os.sched_getaffinity(0))}") from None
    if fifo_priority is None:
        return
    low, high = (os.sched_get_priority_min(os.SCHED_FIFO),
                 os.sched_get_priority_max(os.SCHED_FIFO))
    if not low <= fifo_priority <= high:
        raise UserError(f"--fifo-priority: must be in {low}..{high}, got {fifo_priority}")
    try:
        os.sched_setscheduler(0, os.SCHED_FIFO, os.sched_param(fifo_priority))
    except PermissionError:
        raise UserError("--fifo-priority: SCHED_FIFO not permitted (run as root or grant "
                        "CAP_SYS_NICE, e.g. an rtprio limit in /etc/security/limits.conf)") from None
    if _libc.mlockall(_MCL_CURRENT | _MCL_FUTURE) != 0:
        raise UserError(f"--fifo-priority: mlockall failed ({os.strerror(ctypes.get_errno())}); "
                        f"raise the memlock limit (ulimit -l) or grant CAP_IPC_LOCK")


@dc.dataclass
class LoopTiming:
    """Tick start times [s, monotonic wall clock], how long each tick's work took (wall and this
    thread's CPU time: their difference is time the machine gave to others); ``period``
    is the nominal wall-clock period (the control period / the real-time rate); ``caught_up``
    and ``skipped`` the periods advanced by late ticks and given up (run_real_time);
    ``scheduling`` what the OS says the loop ran under (current_scheduling)."""

    period: float
    dues: np.ndarray
    starts: np.ndarray
    work: np.ndarray
    cpu: np.ndarray
    caught_up: int
    skipped: int
    scheduling: dict

    def summary(self) -> dict:
        """``rate_hz`` (ticks per wall second), ``jitter_ms`` {p50, p99, max} of |period between
        tick starts - nominal|, ``missed_deadlines`` (ticks whose work ended after the next
        period was due), the periods caught up and skipped, the longest period, and the work
        (wall) and CPU time per tick."""
        periods = np.diff(self.starts)
        jitter = np.abs(periods - self.period) * 1e3
        ends = self.starts + self.work
        return {
            "rate_hz": float(len(periods) / (self.starts[-1] - self.starts[0])),
            "ticks": int(len(self.starts)),
            "jitter_ms": {"p50": float(np.percentile(jitter, 50)),
                          "p99": float(np.percentile(jitter, 99)), "max": float(jitter.max())},
            "missed_deadlines": int(np.sum(ends > self.dues + self.period)),
            "caught_up_periods": int(self.caught_up),
            "skipped_ticks": int(self.skipped),
            "max_period_ms": float(periods.max() * 1e3),
            "periods_over_5ms": int(np.sum(periods > 0.005)),
            "work_ms": {"p50": float(np.percentile(self.work, 50) * 1e3),
                        "p99": float(np.percentile(self.work, 99) * 1e3),
                        "max": float(self.work.max() * 1e3)},
            "cpu_ms": {"p50": float(np.percentile(self.cpu, 50) * 1e3),
                       "p99": float(np.percentile(self.cpu, 99) * 1e3)},
            "scheduling": self.scheduling,
        }


def current_scheduling() -> dict:
    """This thread's policy (``fifo`` or ``other``), priority and the CPUs it may run on."""
    policy = os.sched_getscheduler(0)
    return {"policy": "fifo" if policy == os.SCHED_FIFO else "other",
            "priority": os.sched_getparam(0).sched_priority,
            "cpus": sorted(os.sched_getaffinity(0))}


def warm_up(diagram, context) -> None:
    """Computes every discrete update and every output port of ``diagram`` once, on a copy of
    ``context``: the first evaluation of some systems loads compiled code or allocates (0.3-0.8 s
    on this machine for the fake hand), which must not fall between a program's first message
    and its second. Nothing is published and ``context`` is left as it was."""
    scratch = context.Clone()
    diagram.CalcForcedDiscreteVariableUpdate(scratch, diagram.AllocateDiscreteVariables())

    def evaluate(system, system_context):
        for i in range(system.num_output_ports()):
            system.get_output_port(i).Eval(system_context)

    for system in diagram.GetSystems():
        evaluate(system, system.GetMyContextFromRoot(scratch))


def run_real_time(simulator, period: float, duration: float, rate: float = 1.0,
                  should_stop=lambda: False, initialize: bool = True) -> LoopTiming:
    """Initializes the simulator (its first messages go out at t_0, the garbage collected
    before: a collection takes milliseconds, time the peer would spend without an answer; with
    ``initialize`` False the caller has done both, e.g. before waiting for its peer), then
    advances it to k * period at wall time t_0 + k * period / rate, k = 1, 2, ..., until its time
    has advanced by ``duration``.

    A tick that starts late advances the diagram to the period the wall clock is in, so that its
    time keeps up with the wall clock as a hand's and its controller's do (a late controller
    holds its last status over the periods it missed, a late hand its last command; each period
    is still stepped, its events and messages processed in order). Beyond CATCH_UP periods
    (a stall of the machine) the rest is given up: the schedule restarts from that tick, the
    diagram's time falls behind the wall clock, and ``skipped`` counts the periods lost. The
    garbage collector is off meanwhile (its pauses are milliseconds).
    """
    n = int(round(duration / period))
    wall_period = period / rate
    dues, starts, work, cpu = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    if initialize:
        gc.collect()
    gc.disable()
    try:
        if initialize:
            simulator.Initialize()
        t_sim0 = simulator.get_context().get_time()
        t0 = time.monotonic()
        k, i, caught_up, skipped = 1, 0, 0, 0
        while k <= n and not should_stop():
            due = t0 + k * wall_period
            wait_until(due)
            start, cpu_start = time.monotonic(), time.thread_time()
            late = int((start - due) / wall_period)
            if late > CATCH_UP:
                skipped += late - CATCH_UP
                t0 += (late - CATCH_UP) * wall_period
                late = CATCH_UP
            late = min(late, n - k)
            k, caught_up = k + late, caught_up + late
            simulator.AdvanceTo(t_sim0 + k * period)
            dues[i], starts[i], work[i] = t0 + k * wall_period, start, time.monotonic() - start
            cpu[i] = time.thread_time() - cpu_start
            k, i = k + 1, i + 1
    finally:
        gc.enable()

    return LoopTiming(wall_period, dues[:i], starts[:i], work[:i], cpu[:i], caught_up, skipped,
                      current_scheduling())
