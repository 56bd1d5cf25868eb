"""The 1 kHz deploy loop with both processes running: `fake-hand` and `hardware` on the cube grasp
over udpm://...?ttl=0 in a network namespace made for the run (needs root), for 60 s.

Prints, for each side, the achieved rate, period jitter p50/p99/max, missed deadlines and the
longest period, against the targets (p99 jitter <= 0.2 ms, no period over 5 ms), the CPU time per
tick against the period, and the grasp metrics of the fake hand's plant. `--fifo-priority N` runs
both under SCHED_FIFO (`--hand-fifo-priority 0`: only the controller), the hand pinned to the
first of `--cpus` and the controller to the second.
`--profile` samples both processes with py-spy (`pip install py-spy`; native frames included,
which pauses a process for each sample: that run's timings are not the benchmark's) and prints,
per process, the share of its tick's samples spent in its biggest parts. `--json FILE` writes both programs' reports, the load average before and after
and the profiles.

    python benchmarks/bench_hardware_loop.py [--duration 60] [--real-time-rate 1]
        [--scenario sim_cube] [--controller SCENARIO] [--fifo-priority N]
        [--hand-fifo-priority N] [--cpus 1,0] [--start-lead S]
        [--profile] [--json FILE]
"""

import argparse
import collections
import json
import os
import re
import shutil
import sys
import tempfile
from pathlib import Path

from pinch_drake.hardware.netns import can_make_namespaces, deploy_commands, run_in_namespace
from pinch_drake.output import write_json

TARGET_P99_JITTER_MS = 0.2
TARGET_MAX_PERIOD_MS = 5.0
START_LEAD_S = 3.0  # the fake hand starts first; the controller waits for its first status


PROFILE_TOP = 25
# Native frames worth naming in a profile: the plant's step and the framework's per-tick work.
NATIVE = ("MultibodyPlant<double>::CalcStepUnrestricted", "SapSolver<double>::SolveWithGuess",
          "VectorLogSink<double>::WriteToLog", "LcmPublisherSystem::PublishInputAsLcmMessage",
          "LcmSubscriberSystem::ProcessMessageAndStoreToAbstractState",
          "Diagram<double>::DoGetWitnessFunctions", "Context<double>::PropagateTimeChange",
          "DependencyTracker::NoteValueChange", "DependencyTracker::NotifySubscribers",
          "Simulator<double>::HandlePublish", "Simulator<double>::HandleDiscreteUpdate",
          "Simulator<double>::HandleUnrestrictedUpdate")


def profile_shares(raw: Path) -> dict[str, float]:
    """py-spy's raw (collapsed) stacks -> the share [%] of the tick's samples (those inside
    Simulator::AdvanceTo) under each Python function and each NATIVE frame it calls, largest
    first."""
    inside, total = collections.Counter(), 0
    for line in raw.read_text().splitlines():
        stack, count = line.rsplit(" ", 1)
        frames = stack.split(";")
        tick = [i for i, f in enumerate(frames) if "Simulator<double>::AdvanceTo" in f]
        if not tick:
            continue
        total += int(count)
        named = set()
        for frame in frames[tick[0] + 1:]:
            python = re.match(r"(\S+) \((\S+\.py):\d+\)$", frame)
            if python:
                named.add(f"{python[1]} ({Path(python[2]).name})")
            named.update(n for n in NATIVE if n in frame)
        for name in named:
            inside[name] += int(count)
    return {name: round(100.0 * n / total, 1) for name, n in inside.most_common(PROFILE_TOP)}


def side(name: str, loop: dict) -> str:
    j = loop["jitter_ms"]
    ok = j["p99"] <= TARGET_P99_JITTER_MS and loop["max_period_ms"] <= TARGET_MAX_PERIOD_MS
    return (f"{name:11s} {loop['rate_hz']:7.1f} Hz  jitter p50 {j['p50']:.3f} / p99 {j['p99']:.3f}"
            f" / max {j['max']:.2f} ms  missed {loop['missed_deadlines']:6d}  caught up "
            f"{loop['caught_up_periods']:6d}  skipped {loop['skipped_ticks']:6d}  longest "
            f"{loop['max_period_ms']:.2f} ms  cpu/tick p50 "
            f"{loop['cpu_ms']['p50']:.2f} / p99 {loop['cpu_ms']['p99']:.2f} ms  "
            f"{'meets' if ok else 'MISSES'} targets")


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=60.0, help="controller seconds")
    parser.add_argument("--real-time-rate", type=float, default=1.0)
    parser.add_argument("--scenario", default="sim_cube", help="the fake hand's scenario")
    parser.add_argument("--controller", help="the controller's scenario (default: --scenario)")
    parser.add_argument("--fifo-priority", type=int, metavar="N",
                        help="SCHED_FIFO priority of the controller (and of the hand, unless "
                             "--hand-fifo-priority says otherwise)")
    parser.add_argument("--hand-fifo-priority", type=int, metavar="N",
                        help="the hand's SCHED_FIFO priority; 0: the hand stays SCHED_OTHER")
    parser.add_argument("--cpus", default="1,0", help="hand,controller CPUs with --fifo-priority")
    parser.add_argument("--start-lead", type=float, default=START_LEAD_S, metavar="S",
                        help="wall seconds the fake hand runs before the controller starts (0: "
                             "the controller starts inside the hand's command guard time)")
    parser.add_argument("--profile", action="store_true", help="sample both with py-spy")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args()
    spy = shutil.which("py-spy") or str(Path(sys.executable).parent / "py-spy")
    if args.profile and not Path(spy).exists():
        print("bench_hardware_loop: --profile needs py-spy (pip install py-spy)", file=sys.stderr)
        return 2
    options = ("", "")  # the hand's, the controller's
    if args.fifo_priority is not None:
        hand = args.fifo_priority if args.hand_fifo_priority is None else args.hand_fifo_priority
        options = tuple(f"{f'--fifo-priority {p}' if p else ''} --cpu {cpu}"
                        for p, cpu in zip((hand, args.fifo_priority), args.cpus.split(",")))
    load_before = os.getloadavg()
    if not can_make_namespaces():
        print("bench_hardware_loop: needs root to create a network namespace", file=sys.stderr)
        return 2
    with tempfile.TemporaryDirectory() as out:
        lead = args.start_lead * args.real_time_rate  # in hand seconds
        wrap = ((lambda who: f"{spy} record --native --rate 250 --format raw "
                             f"--output {who}.raw -- ") if args.profile else (lambda who: ""))
        script = deploy_commands(args.scenario, args.controller or args.scenario,
                                 args.duration + lead + 2.0, args.duration, args.real_time_rate,
                                 args.start_lead, *options, wrap=wrap)
        run_in_namespace(script, Path(out))
        hand = json.loads(Path(out, "fake_hand.json").read_text())
        controller = json.loads(Path(out, "hardware.json").read_text())
        profiles = ({who: profile_shares(Path(out, f"{who}.raw"))
                     for who in ("hardware", "fake_hand")} if args.profile else None)
    load_after = os.getloadavg()
    print(f"deploy loop, {args.duration:g} s at real-time rate {args.real_time_rate:g}, "
          f"options: hand '{options[0]}', controller '{options[1]}', "
          f"load average {load_before[0]:.2f} before, {load_after[0]:.2f} after "
          f"(targets: p99 jitter <= {TARGET_P99_JITTER_MS} ms, no period over "
          f"{TARGET_MAX_PERIOD_MS} ms)")
    print(side("controller", controller))
    print(side("fake hand", hand["loop"]))
    print(f"controller safety events: {len(controller['safety_events'])} "
          f"({controller['ticks_in_safe_mode']} ticks in safe mode)")
    print(f"grasp (fake hand's plant): {'converged' if hand['converged'] else 'NOT converged'}, "
          f"force error {100 * hand['force_error_rel']:.2f} %, parallel angle "
          f"{hand['parallel_angle_deg']:.3f} deg, beta psi / phi "
          f"{hand['beta_residual_deg']['psi']:.4f} / {hand['beta_residual_deg']['phi']:.4f} deg, "
          f"failed {hand['failed_criteria']}")
    for who, shares in (profiles or {}).items():
        print(f"{who}: share of its tick samples (py-spy, inclusive)")
        for name, share in shares.items():
            print(f"  {share:5.1f} %  {name[:110]}")
    if args.json:
        write_json(args.json, {"duration_s": args.duration, "real_time_rate": args.real_time_rate,
                               "start_lead_s": args.start_lead,
                               "options": {"fake_hand": options[0], "hardware": options[1]},
                               "load_average": {"before": load_before, "after": load_after},
                               "targets": {"p99_jitter_ms": TARGET_P99_JITTER_MS,
                                           "max_period_ms": TARGET_MAX_PERIOD_MS},
                               "controller": controller, "fake_hand": hand,
                               "profile_share_percent": profiles})
    return 0


if __name__ == "__main__":
    sys.exit(main())
