"""Subcommands `hardware`, `fake-hand`, `tactile-node`, `estop` and `hand-check`
(hardware/README.md)."""

from __future__ import annotations

import gc
import math
import signal
import sys
import time

import numpy as np

from pinch_drake.command_line import (add_scenario_argument, check_outputs,
                                      load_scenario_argument, positive_number, positive_seconds)
from pinch_drake.output import EXIT_FAILED, UserError, write_json

FIRST_STATUS_TIMEOUT = 10.0  # wall s the controller waits for the hand, at any real-time rate


def add_commands(sub) -> None:
    def common(p, what):
        add_scenario_argument(p)
        p.add_argument("--lcm-url", help="LCM URL (default: the hardware config's lcm_url)")
        p.add_argument("--duration", type=positive_seconds, default=10.0,
                       help="seconds of hand (simulated) time to run (default 10)")
        p.add_argument("--real-time-rate", type=positive_number, default=1.0,
                       help="hand seconds per wall second, the same on both sides (default 1; "
                            "below 1 where the machine cannot keep up, hardware/README.md)")
        p.add_argument("--hardware-config", metavar="FILE",
                       help="YAML of pinch_drake.hardware.config.HardwareConfig fields")
        p.add_argument("--fifo-priority", type=int, metavar="N",
                       help="run under SCHED_FIFO at priority N (1-99) with memory locked; needs "
                            "root or CAP_SYS_NICE (hardware/README.md, \"Real time\")")
        p.add_argument("--cpu", type=int, metavar="K", help="pin the process to CPU K")
        p.add_argument("--json", metavar="FILE", help=f"write {what} as JSON")

    hw = sub.add_parser("hardware", help="run the controller on the hand over LCM, in real time")
    common(hw, "loop timing and safety events")
    hw.set_defaults(run=cmd_hardware)
    fake = sub.add_parser("fake-hand", help="the sim station behind the hand's LCM channels")
    common(fake, "the grasp metrics of its plant")
    fake.set_defaults(run=cmd_fake_hand)
    node = sub.add_parser("tactile-node", help="camera frames -> processed tactile images on LCM")
    node.add_argument("--sensor", type=int, required=True, choices=(1, 2))
    node.add_argument("--camera", required=True, help="a camera device number or a video file")
    node.add_argument("--lcm-url", help="LCM URL (default: the hardware config's lcm_url)")
    node.add_argument("--hardware-config", metavar="FILE")
    node.add_argument("--frames", type=int, help="stop after this many frames")
    node.add_argument("--calibration", metavar="FILE", help="calibrate contact detection on "
                      "the first 10 frames (start with nothing touching); write it to FILE.npz")
    node.set_defaults(run=cmd_tactile_node)
    estop = sub.add_parser("estop", help="publish an e-stop (or its release) on the hand's bus")
    estop.add_argument("--release", action="store_true",
                       help="release every e-stop issued before now instead")
    estop.add_argument("--reason", default="", help="why (carried in the message)")
    estop.add_argument("--lcm-url", help="LCM URL (default: the hardware config's lcm_url)")
    estop.add_argument("--hardware-config", metavar="FILE")
    estop.set_defaults(run=cmd_estop)
    add_hand_check(sub)


def open_bus(args, config):
    """The bus of ``--lcm-url`` or the config's ``lcm_url`` (bus.open_lcm: one line naming the
    option or the config field when LCM cannot use it)."""
    from pinch_drake.hardware.bus import open_lcm

    if args.lcm_url:
        return open_lcm(args.lcm_url, "--lcm-url")
    where = f"{args.hardware_config}: lcm_url" if args.hardware_config else "lcm_url (default)"
    return open_lcm(config.lcm_url, where)


def check_rate(rate: float) -> None:
    if not (math.isfinite(rate) and 0 < rate <= 1):
        raise UserError(f"--real-time-rate: must be in (0, 1], got {rate}")


def _setup(args):
    from pinch_drake.hardware.bus import MonotonicClock
    from pinch_drake.hardware.config import load_hardware_config
    from pinch_drake.hardware.realtime import use_real_time_scheduling

    scenario = load_scenario_argument(args)
    config = load_hardware_config(args.hardware_config)
    check_outputs(args, plot=None)
    if not (math.isfinite(args.duration) and args.duration > 0):
        raise UserError(f"--duration: must be a finite duration > 0 s, got {args.duration}")
    check_rate(args.real_time_rate)
    lcm = open_bus(args, config)
    use_real_time_scheduling(args.fifo_priority, args.cpu)
    return scenario, config, lcm, MonotonicClock(args.real_time_rate)


def _stop_on_signals() -> list:
    """SIGINT/SIGTERM end the run cleanly (results still written); returns the flag list."""
    stop = []
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.append(True))
    return stop


def _log(diagram, context, name):
    log = diagram.GetSubsystemByName(f"log.{name}").FindLog(context)
    return log.sample_times().copy(), log.data().copy()


def reason_events(t: np.ndarray, reasons: np.ndarray) -> list[dict]:
    """Each change of a logged Reason: [{"t_s", "reason"}], the first sample included."""
    from pinch_drake.hardware.protocol import Reason

    changes = np.flatnonzero(np.diff(reasons, prepend=np.nan))
    return [{"t_s": float(t[k]), "reason": Reason(int(reasons[k])).label} for k in changes]


def wait_for_status(lcm, channel: str, names, timeout: float, problems: list | None = None,
                    poll=lambda: None):
    """Handles LCM until a valid hand_status_t arrives on ``channel``: returns it, or None after
    ``timeout`` wall seconds; appends why each invalid one was to ``problems``. Calls ``poll``
    meanwhile (the diagram's inboxes: their sockets must not overflow while it waits)."""
    from pinch_drake.hardware.lcmtypes import hand_status_t
    from pinch_drake.hardware.translators import decoded, status_problem

    seen, problems = [], [] if problems is None else problems

    def handle(data):
        if seen:  # still subscribed in the loop (pydrake cannot unsubscribe): no decoding there
            return
        msg = decoded(hand_status_t, data)
        problem = "not a hand_status_t" if msg is None else status_problem(msg, names)
        if problem is None:
            seen.append(msg)
        else:
            problems.append(problem)

    lcm.Subscribe(channel, handle)
    deadline = time.monotonic() + timeout
    while not seen and time.monotonic() < deadline:
        lcm.HandleSubscriptions(1)
        poll()
    return seen[0] if seen else None


def inboxes(diagram) -> list:
    """The bus.Inbox of every guard in ``diagram`` (safety.py's systems keep theirs as
    ``inbox``)."""
    found = []

    def visit(system):
        if hasattr(system, "GetSystems"):
            for sub in system.GetSystems():
                visit(sub)
        elif getattr(system, "inbox", None) is not None:
            found.append(system.inbox)

    visit(diagram)
    return found


def cmd_hardware(args) -> int:
    from pydrake.systems.analysis import Simulator

    from pinch_drake.hardware.controller import build_hardware_controller, start_from_status
    from pinch_drake.hardware.realtime import run_real_time
    from pinch_drake.hardware.station import joint_names
    from pinch_drake.rig import resolve

    scenario, config, lcm, clock = _setup(args)
    rig = resolve(scenario)
    loop = build_hardware_controller(rig, lcm, config, clock=clock)
    diagram = loop.diagram
    simulator = Simulator(diagram)
    stop = _stop_on_signals()
    names = joint_names(rig.hand.kinematics.plant, rig.hand.kinematics.instances)
    # Initialised before the wait (its first command, MODE_NONE, goes out now, and the
    # controller's kernels are compiled now), so that nothing keeps the bus unread between the
    # hand's first status and the loop: the statuses that arrive meanwhile are each read and
    # counted, and the first decision of the loop holds on them (they waited).
    gc.collect()
    simulator.Initialize()
    problems = []
    print(f"waiting for the hand on {config.status_channel} ({lcm.get_lcm_url()})", flush=True)
    readers = inboxes(diagram)
    first = wait_for_status(lcm, config.status_channel, names, FIRST_STATUS_TIMEOUT, problems,
                            poll=lambda: [inbox.poll() for inbox in readers])
    if first is None:
        why = (f"{len(problems)} arrived, none valid (first: {problems[0]}; expected joints "
               f"{', '.join(names)})" if problems else "none arrived")
        print(f"pinch-drake: no valid hand status on {config.status_channel} "
              f"({lcm.get_lcm_url()}) within {FIRST_STATUS_TIMEOUT:g} s: {why}; nothing was "
              f"commanded", file=sys.stderr)
        return EXIT_FAILED
    start_from_status(loop, simulator.get_mutable_context(), first)
    timing = run_real_time(simulator, scenario.controller.control_period, args.duration,
                           args.real_time_rate, should_stop=lambda: bool(stop), initialize=False)
    context = simulator.get_context()
    t, reasons = _log(diagram, context, "reason")
    _, torques = _log(diagram, context, "joint_torques")
    _, rolling = _log(diagram, context, "rolling_angles")
    report = {"scenario": scenario.name, "lcm_url": lcm.get_lcm_url(),
              "real_time_rate": args.real_time_rate, **timing.summary(),
              "safety_events": reason_events(t, reasons[0]),
              **final_counts(diagram, context),
              "ticks_in_safe_mode": int(np.sum(reasons[0] != 0)),
              "controller_torque_max_Nm": float(np.max(np.abs(torques))),
              "final_rolling_angles_deg": np.degrees(rolling[:, -1]).tolist()}
    print(hardware_summary(report))
    if args.json:
        write_json(args.json, report)
    return 0


def final_counts(diagram, context) -> dict:
    """The controller's message counts at the end (each message counted once, as it was read):
    ``status_counts`` (StatusMonitor.COUNTS), ``pose_counts`` per sensor and ``estop_counts``."""
    from pinch_drake.hardware.safety import StatusMonitor

    station = diagram.GetSubsystemByName("station")

    def values(system, port):
        s = station.GetSubsystemByName(system)
        return s.GetOutputPort(port).Eval(s.GetMyContextFromRoot(context)).astype(int).tolist()

    return {"status_counts": dict(zip(StatusMonitor.COUNTS, values("status_monitor", "counts"))),
            "pose_counts": {str(i): dict(zip(("accepted", "rejected"),
                                             values(f"tactile_{i}_pose_monitor", "counts")))
                            for i in (1, 2)},
            "estop_counts": dict(zip(("events", "repeats_or_older", "rejected"),
                                     values("estop_latch", "counts")))}


def hardware_summary(r: dict) -> str:
    j = r["jitter_ms"]
    events = ", ".join(f"{e['reason']} at {e['t_s']:.3f} s" for e in r["safety_events"])
    c = r["status_counts"]
    return "\n".join([
        f"{r['scenario']} on {r['lcm_url']}: {r['ticks']} ticks at {r['rate_hz']:.1f} Hz",
        f"  period jitter          p50 {j['p50']:.3f} ms, p99 {j['p99']:.3f} ms, max {j['max']:.3f} ms",
        f"  missed deadlines       {r['missed_deadlines']} (longest period "
        f"{r['max_period_ms']:.2f} ms)",
        f"  statuses               {c['accepted']} accepted, {c['rejected']} rejected, "
        f"{c['duplicate']} duplicate, {c['out_of_order']} out of order, {c['lost']} lost",
        f"  overruns               {c['overruns']} (decisions over stale_status apart: held)",
        f"  safety                 {events}",
    ])


def cmd_fake_hand(args) -> int:
    from pinch_drake.analysis.metrics import compute_metrics
    from pinch_drake.analysis.summary import simulation_summary
    from pinch_drake.hardware.fake_hand import build_fake_hand, fake_hand_scenario, reserve_logs
    from pinch_drake.hardware.realtime import run_real_time, warm_up
    from pinch_drake.hardware.safety import HandDriver
    from pinch_drake.rig import resolve
    from pinch_drake.scenario import perturbed
    from pinch_drake.simulation import make_simulator

    scenario, config, lcm, clock = _setup(args)
    scenario = fake_hand_scenario(perturbed(scenario), config)
    loop = build_fake_hand(resolve(scenario), lcm, config, clock=clock)
    simulator = make_simulator(loop)
    reserve_logs(loop, simulator.get_mutable_context(), args.duration)
    warm_up(loop.diagram, simulator.get_context())
    stop = _stop_on_signals()
    start = time.perf_counter()
    timing = run_real_time(simulator, scenario.controller.control_period, args.duration,
                           args.real_time_rate, should_stop=lambda: bool(stop))
    log = fake_hand_log(loop, simulator.get_context(), time.perf_counter() - start)
    metrics = compute_metrics(log)
    t = log.t
    counts = log.signals["driver_counts"][:, -1].astype(int).tolist()  # (the last log sample)
    report = {**metrics, "loop": timing.summary(),
              "safety_events": reason_events(t, log.signals["driver"][2]),
              "command_counts": dict(zip(HandDriver.COUNTS, counts)),
              "final_rolling_angles_deg": np.degrees(log.signals["rolling_angles"][:, -1]).tolist(),
              "plant_time_step_s": scenario.plant.time_step,
              "real_time_rate": args.real_time_rate}
    print(simulation_summary(metrics))
    loop = report["loop"]
    print(f"  loop                   {loop['rate_hz']:.1f} Hz, jitter p99 "
          f"{loop['jitter_ms']['p99']:.3f} ms, {loop['missed_deadlines']} missed deadlines")
    print(f"  commands               {report['command_counts']}")
    if args.json:
        write_json(args.json, report)
    return 0


def fake_hand_log(loop, context, wall_time_s: float):
    """The fake hand's logs as a SimulationLog (the shape analysis.metrics reads), with the
    rolling angles of its own motion (fake_hand.observed_rolling_angles)."""
    from pinch_drake.hardware.fake_hand import observed_rolling_angles
    from pinch_drake.simulation import collect

    log = collect(loop, context, wall_time_s)
    s = log.signals
    s["rolling_angles"] = observed_rolling_angles(
        log.rig, log.t, s["finger_state"], s["contact_frames"], s["command_header"])
    return log


def cmd_tactile_node(args) -> int:
    from pinch_drake.hardware.tactile_node import run_tactile_node

    return run_tactile_node(args)


def cmd_estop(args) -> int:
    from pinch_drake.hardware.config import load_hardware_config
    from pinch_drake.hardware.translators import estop_message

    config = load_hardware_config(args.hardware_config)
    lcm = open_bus(args, config)
    msg = estop_message(not args.release, "pinch-drake estop", args.reason)
    lcm.Publish(config.estop_channel, msg.encode())
    what = "release" if args.release else "e-stop"
    print(f"{what} published on {config.estop_channel} ({lcm.get_lcm_url()}), utime {msg.utime}; "
          f"the controller and the hand latch it and repeat a stop every "
          f"{config.estop_repeat_period:g} s")
    return 0


def add_hand_check(sub) -> None:
    p = sub.add_parser("hand-check", help="check a hand driver against hardware/README.md from "
                                          "the controller's side (start it before the driver)")
    p.add_argument("--lcm-url", help="LCM URL (default: the hardware config's lcm_url)")
    p.add_argument("--hardware-config", metavar="FILE",
                   help="YAML of HardwareConfig fields, the ones the hand was configured with")
    p.add_argument("--real-time-rate", type=positive_number, default=1.0,
                   help="hand seconds per wall second, the hand's (default 1)")
    p.add_argument("--period", type=positive_seconds, default=0.001,
                   help="control period [s] (default 0.001: the wire's 1 kHz)")
    p.add_argument("--slack", type=positive_seconds, default=0.02,
                   help="how much a reaction may be early or late [s of hand time] (default 0.02)")
    p.add_argument("--wait", type=positive_seconds, default=10.0,
                   help="wall seconds to wait for the hand's first status (default 10)")
    p.add_argument("--json", metavar="FILE", help="write the results as JSON")
    p.set_defaults(run=cmd_hand_check)


def cmd_hand_check(args) -> int:
    from pinch_drake.hardware.bus import MonotonicClock
    from pinch_drake.hardware.config import load_hardware_config
    from pinch_drake.hardware.hand_check import HandChecker, run_real_time

    config = load_hardware_config(args.hardware_config)
    check_outputs(args, plot=None)
    check_rate(args.real_time_rate)
    for option, value in (("--period", args.period), ("--slack", args.slack),
                          ("--wait", args.wait)):
        if not (math.isfinite(value) and value > 0):
            raise UserError(f"{option}: must be a finite number > 0, got {value}")
    lcm = open_bus(args, config)
    clock = MonotonicClock(args.real_time_rate)
    checker = HandChecker(config, args.period, args.slack, wait=args.wait * args.real_time_rate,
                          rate=args.real_time_rate)
    stop = _stop_on_signals()
    print(f"hand-check on {lcm.get_lcm_url()}: waiting for the hand on "
          f"{config.status_channel}", flush=True)
    run_real_time(checker, lcm, clock, args.period, should_stop=lambda: bool(stop))
    if stop:
        print("pinch-drake: hand-check interrupted; nothing judged", flush=True)
        return 130
    results = checker.results()
    for r in results:
        print(f"  {'PASS' if r.passed else 'FAIL'} {r.name:20s} {r.detail}")
    failed = [r.name for r in results if not r.passed]
    verdict = (f"hand-check: {len(results) - len(failed)} of {len(results)} checks passed"
               + (f"; failed: {', '.join(failed)}" if failed else ""))
    print(verdict, flush=True)
    if failed:  # the reason of a failed run is also the one line on stderr, as for every command
        silent = all(r.detail.startswith("no status") for r in results)
        print(f"pinch-drake: no status on {config.status_channel} ({lcm.get_lcm_url()}) within "
              f"{args.wait:g} s: is the hand driver running there?" if silent
              else f"pinch-drake: {verdict}", file=sys.stderr)
    if args.json:
        write_json(args.json, {"lcm_url": lcm.get_lcm_url(), "real_time_rate": args.real_time_rate,
                               "slack_s": args.slack, "passed": not failed,
                               "checks": [r.as_dict() for r in results]})
    return EXIT_FAILED if failed else 0
