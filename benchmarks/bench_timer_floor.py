#!/usr/bin/env python
"""The machine's own floor for the deploy loop's timing targets: an empty 1 kHz loop.

    python benchmarks/bench_timer_floor.py [--duration 30] [--fifo-priority N] [--cpus 0,1]
                                           [--json FILE]

One process per CPU in ``--cpus`` (as `fake-hand` and `hardware` run in bench_hardware_loop), each
pinned to its CPU and, with ``--fifo-priority``, under SCHED_FIFO with its memory locked
(hardware.realtime.use_real_time_scheduling). Each waits for absolute 1 ms deadlines with the
deploy loop's own ``wait_until`` (sleep, then spin the last 0.3 ms), does no work, and reports
the deploy loop's figures (hardware.realtime.LoopTiming.summary: jitter p50/p99/max of the period
between tick starts, the longest period, periods over 5 ms) against bench_hardware_loop's targets
(p99 jitter <= 0.2 ms, no period over 5 ms). Whatever this loop misses, no controller on this
machine can meet.
"""

from __future__ import annotations

import argparse
import json
import multiprocessing
import os
import time

import numpy as np
from bench_hardware_loop import TARGET_MAX_PERIOD_MS, TARGET_P99_JITTER_MS

from pinch_drake.hardware.realtime import (LoopTiming, current_scheduling,
                                           use_real_time_scheduling, wait_until)

PERIOD = 0.001


def empty_loop(cpu: int, fifo_priority: int | None, duration: float, results) -> None:
    use_real_time_scheduling(fifo_priority, cpu)
    n = int(round(duration / PERIOD))
    dues, starts = np.empty(n), np.empty(n)
    t0 = time.monotonic() + 0.01
    for k in range(n):
        dues[k] = t0 + k * PERIOD
        wait_until(dues[k])
        starts[k] = time.monotonic()
    timing = LoopTiming(PERIOD, dues, starts, np.zeros(n), np.zeros(n), 0, 0,
                        current_scheduling())
    results.put((cpu, timing.summary()))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=30.0, help="s (default 30)")
    parser.add_argument("--fifo-priority", type=int)
    parser.add_argument("--cpus", default="0,1", help="comma-separated (default 0,1)")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    cpus = [int(c) for c in args.cpus.split(",")]
    load_before = os.getloadavg()[0]
    results = multiprocessing.Queue()
    probes = [multiprocessing.Process(target=empty_loop,
                                      args=(cpu, args.fifo_priority, args.duration, results))
              for cpu in cpus]
    for p in probes:
        p.start()
    summaries = dict(results.get() for _ in probes)
    for p in probes:
        p.join()
    report = {"duration_s": args.duration, "fifo_priority": args.fifo_priority,
              "load_average": {"before": load_before, "after": os.getloadavg()[0]},
              "targets": {"p99_jitter_ms": TARGET_P99_JITTER_MS,
                          "max_period_ms": TARGET_MAX_PERIOD_MS},
              "cpus": {str(cpu): summaries[cpu] for cpu in cpus}}
    print(f"empty 1 kHz loop, {args.duration:g} s per CPU, SCHED_FIFO priority "
          f"{args.fifo_priority}, load average {load_before:.2f} -> "
          f"{report['load_average']['after']:.2f}")
    for cpu in cpus:
        s = summaries[cpu]
        ok = (s["jitter_ms"]["p99"] <= TARGET_P99_JITTER_MS
              and s["max_period_ms"] <= TARGET_MAX_PERIOD_MS)
        print(f"  cpu {cpu}: {s['rate_hz']:.1f} Hz, jitter p50 {s['jitter_ms']['p50']:.3f} / p99 "
              f"{s['jitter_ms']['p99']:.3f} / max {s['jitter_ms']['max']:.2f} ms, longest period "
              f"{s['max_period_ms']:.2f} ms, {s['periods_over_5ms']} over 5 ms  "
              f"{'meets' if ok else 'MISSES'} the targets")
    if args.json:
        with open(args.json, "w") as f:
            json.dump(report, f, indent=2)
            f.write("\n")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
