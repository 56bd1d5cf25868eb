"""The 1 kHz deploy loop with both processes running: `fake-hand` and `hardware` on the cube grasp
over udpm://...?ttl=0 in a network namespace made for the run (needs root), for 60 s.

Prints, for each side, the achieved rate, period jitter p50/p99/max, missed deadlines and the
longest period, against the targets (p99 jitter <= 0.2 ms, no period over 5 ms), and the grasp
metrics of the fake hand's plant. `--json FILE` writes both programs' reports.

    python benchmarks/bench_hardware_loop.py [--duration 60] [--real-time-rate 1] [--json FILE]
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
from pathlib import Path

from pinch_drake.output import write_json

TARGET_P99_JITTER_MS = 0.2
TARGET_MAX_PERIOD_MS = 5.0
START_LEAD_S = 3.0  # the fake hand starts first; the controller waits for its first status

SCRIPT = """
set -e
trap 'kill $(jobs -p) 2> /dev/null || true' EXIT
ip link set lo up
ip route add 224.0.0.0/4 dev lo
{bin}/pinch-drake fake-hand sim_cube --duration {hand} --real-time-rate {rate} \
    --json {out}/fake_hand.json > {out}/fake_hand.txt 2>&1 & HAND=$!
sleep {lead}
{bin}/pinch-drake hardware sim_cube --duration {duration} --real-time-rate {rate} \
    --json {out}/hardware.json > {out}/hardware.txt 2>&1
wait $HAND
"""


def side(name: str, loop: dict) -> str:
    j = loop["jitter_ms"]
    ok = j["p99"] <= TARGET_P99_JITTER_MS and loop["max_period_ms"] <= TARGET_MAX_PERIOD_MS
    return (f"{name:11s} {loop['rate_hz']:7.1f} Hz  jitter p50 {j['p50']:.3f} / p99 {j['p99']:.3f}"
            f" / max {j['max']:.2f} ms  missed {loop['missed_deadlines']:6d}  skipped "
            f"{loop['skipped_ticks']:6d}  longest {loop['max_period_ms']:.2f} ms  cpu/tick p50 "
            f"{loop['cpu_ms']['p50']:.2f} ms  {'meets' if ok else 'MISSES'} targets")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="controller seconds")
    parser.add_argument("--real-time-rate", type=float, default=1.0)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    if os.geteuid() != 0:
        print("bench_hardware_loop: needs root to create a network namespace", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as out:
        lead = START_LEAD_S * args.real_time_rate  # in hand seconds
        script = SCRIPT.format(bin=Path(sys.executable).parent, out=out,
                               rate=args.real_time_rate, duration=args.duration,
                               hand=args.duration + lead + 2.0, lead=START_LEAD_S)
        env = dict(os.environ, OMP_NUM_THREADS="1")
        subprocess.run(["unshare", "-n", "bash", "-c", script], check=True, env=env)
        hand = json.loads(Path(out, "fake_hand.json").read_text())
        controller = json.loads(Path(out, "hardware.json").read_text())
    print(f"deploy loop, {args.duration:g} s at real-time rate {args.real_time_rate:g} "
          f"(targets: p99 jitter <= {TARGET_P99_JITTER_MS} ms, no period over "
          f"{TARGET_MAX_PERIOD_MS} ms)")
    print(side("controller", controller))
    print(side("fake hand", hand["loop"]))
    print(f"controller safety events: {len(controller['safety_events'])} "
          f"({controller['ticks_in_safe_mode']} ticks in safe mode)")
    print(f"grasp (fake hand's plant): {'converged' if hand['converged'] else 'NOT converged'}, "
          f"force error {100 * hand['force_error_rel']:.2f} %, parallel angle "
          f"{hand['parallel_angle_deg']:.3f} deg, failed {hand['failed_criteria']}")
    if args.json:
        write_json(args.json, {"duration_s": args.duration, "real_time_rate": args.real_time_rate,
                               "targets": {"p99_jitter_ms": TARGET_P99_JITTER_MS,
                                           "max_period_ms": TARGET_MAX_PERIOD_MS},
                               "controller": controller, "fake_hand": hand})
    return 0


if __name__ == "__main__":
    sys.exit(main())
