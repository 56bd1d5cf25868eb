"""Paces a Simulator against the wall clock, one control period per tick, and times the ticks."""

from __future__ import annotations

import dataclasses as dc
import gc
import time

import numpy as np

SPIN = 0.0003  # s: sleep until this close to a tick, then spin (sleep overshoots by ~0.1 ms)


@dc.dataclass
class LoopTiming:
    """Tick start times [s, monotonic wall clock], how long each tick's work took (wall and this
    thread's CPU time: their difference is time the machine gave to others); ``period``
    is the nominal wall-clock period (the control period / the real-time rate)."""

    period: float
    dues: np.ndarray
    starts: np.ndarray
    work: np.ndarray
    cpu: np.ndarray
    skipped: int

    def summary(self) -> dict:
        """``rate_hz``, ``jitter_ms`` {p50, p99, max} of |period - nominal|, ``missed_deadlines``
        (ticks whose work ended after the next tick was due, plus periods lost when a tick started
        more than a period late), the longest period and the work time per tick."""
        periods = np.diff(self.starts)
        jitter = np.abs(periods - self.period) * 1e3
        ends = self.starts + self.work
        return {
            "rate_hz": float(len(periods) / (self.starts[-1] - self.starts[0])),
            "ticks": int(len(self.starts)),
            "jitter_ms": {"p50": float(np.percentile(jitter, 50)),
                          "p99": float(np.percentile(jitter, 99)), "max": float(jitter.max())},
            "missed_deadlines": int(np.sum(ends > self.dues + self.period)),
            "skipped_ticks": int(self.skipped),
            "max_period_ms": float(periods.max() * 1e3),
            "periods_over_5ms": int(np.sum(periods > 0.005)),
            "work_ms": {"p50": float(np.percentile(self.work, 50) * 1e3),
                        "p99": float(np.percentile(self.work, 99) * 1e3),
                        "max": float(self.work.max() * 1e3)},
            "cpu_ms": {"p50": float(np.percentile(self.cpu, 50) * 1e3),
                       "p99": float(np.percentile(self.cpu, 99) * 1e3)},
        }


def run_real_time(simulator, period: float, duration: float, rate: float = 1.0,
                  should_stop=lambda: False) -> LoopTiming:
    """Advances the simulator to k * period at wall time t_0 + k * period / rate, k = 1, 2, ...,
    until its time has advanced by ``duration``.

    A tick that starts more than a period late does not try to catch up (a burst of ticks would
    advance the hand or the controller by several periods without exchanging a message): the
    schedule restarts from it, so the diagram's time falls behind the wall clock; ``skipped``
    counts the periods lost. The garbage collector is off meanwhile (its pauses are milliseconds).
    """
    n = int(round(duration / period))
    wall_period = period / rate
    dues, starts, work, cpu = np.empty(n), np.empty(n), np.empty(n), np.empty(n)
    t_sim0 = simulator.get_context().get_time()
    gc.collect()
    gc.disable()
    try:
        t0 = time.monotonic()
        k, i, skipped = 1, 0, 0
        while k <= n and not should_stop():
            due = t0 + k * wall_period
            delay = due - time.monotonic() - SPIN
            if delay > 0:
                time.sleep(delay)
            while time.monotonic() < due:
                pass
            start, cpu_start = time.monotonic(), time.thread_time()
            late = int((start - due) / wall_period)
            if late > 0:
                skipped += late
                t0 += late * wall_period
                due += late * wall_period
            simulator.AdvanceTo(t_sim0 + k * period)
            dues[i], starts[i], work[i] = due, start, time.monotonic() - start
            cpu[i] = time.thread_time() - cpu_start
            k, i = k + 1, i + 1
    finally:
        gc.enable()

    return LoopTiming(wall_period, dues[:i], starts[:i], work[:i], cpu[:i], skipped)
