#!/usr/bin/env python
"""Speed of the closed loop on the default scenarios, against the plant alone, and of a controller
step; with each scenario's end-of-run slip speeds and convergence.

    python benchmarks/bench_sim.py [--json FILE] [--duration S] [--scenarios A,B,..]
                                   [--set KEY=VALUE ...] [--samples N] [--blocks B]
                                   [--repeats K] [--baseline hold|constant] [--profile S]

Every scenario of ``--scenarios`` (default sim_cube, sim_trapezoid, sim_sphere) is run closed
loop and plant-alone; ``--set`` overrides go to every one (e.g. ``--set plant.time_step=0 --set
simulator.integration_scheme=implicit_euler``: the continuous plant, docs/sim_speed.md). The JSON
has ``scenarios.<name>`` with ``closed_loop_rtf``, ``closed_loop_rtf_cpu``, ``plant_only_rtf``,
``plant_only_rtf_cpu``, ``ratio`` (wall), ``ratio_cpu``, ``slip_speed_m_s`` (one per contact, at
the end of the run, from the plant's state: analysis.metrics), ``converged`` (issue #2's criteria
at the scenario's thresholds), ``final_joint_speed_max`` and ``failed_criteria``; the top-level
keys are those of the first scenario, as before.

Figures (wall time from ``time.perf_counter``; building the diagram is excluded; every run uses
``pinch_drake.simulation.advance``, the harness of ``simulate``: the finite-state monitor and
``AdvanceTo`` in 0.05 s chunks; the Simulator configured by ``scenario.simulator``):

closed_loop_rtf
    sim seconds / wall seconds of ``build_closed_loop(scenario)`` as a user runs it, all eight
    ``log.*`` loggers included.
plant_only_rtf
    the same station, same initial plant state (copied in full from the closed loop after
    ``set_initial_conditions``), same duration, no PinchController, driven by C++ systems only, with
    loggers of the same signals except ``rolling_angles`` (controller state; there is none here);
    ``log.joint_torques`` logs the commanded torques. Two baselines (``--all-baselines``; the
    ``--baseline`` one alone by default):

    ``constant``: a ConstantVectorSource holding u0, the torques the controller outputs at t = 0.
        On the cube the grasp is not stable open loop: contact is lost after ~0.2 s and the cube
        flies off, so this run does almost no contact work and flatters the plant.
    ``hold`` (default for plant_only_rtf): u0 plus a stateless joint-space PD hold about the
        initial joint angles, u = u0 - Kp (q - q0) - K_v v (MatrixGain + Adder, Kp = 1 N m/rad,
        K_v the controller's damping), which keeps both tips in contact at about the controller's
        force, so the plant does similar contact work.

    The summary prints each run's mean tip force, to check that contact was similar.
ratio
    closed_loop_rtf / plant_only_rtf (target >= 0.8).
controller_step_us
    one controller step on a standalone controller context, at states logged in the closed-loop
    run (finger state, contact frames and rolling angles, cycled to ``--samples``): the
    ``joint_torques`` output (``Eval``) plus the periodic discrete update of the rolling angles
    (``EvalUniquePeriodicDiscreteUpdate``, which runs the periodic handler as the Simulator does;
    ``CalcForcedDiscreteVariableUpdate`` would not run it, as the controller declares no forced
    events). Inputs are fixed and the discrete state set before each sample, outside the timed
    region, so neither call is a cache hit. Median and p99 (target p99 <= 50 us) of the best of
    ``--blocks`` blocks of samples (the least disturbed by the rest of the machine, as timeit's
    minimum), every block's p99 and the pooled figures printed beside them.

The machine may be shared: every figure is also given in CPU time (``*_cpu``), which preemption by
other processes does not inflate, and ``--repeats K`` keeps each run's fastest of K.
The figures are measurements: the exit status is 0 whatever they are, non-zero only on an error.
``--profile S`` also runs the closed loop for S sim seconds under cProfile (untimed) and prints the
Python hotspots in the controller and in the contact-truth system.
"""

from __future__ import annotations

import argparse
import cProfile
import io
import json
import os
import platform
import pstats
import sys
import time

import numpy as np
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import Adder, ConstantVectorSource, LogVectorOutput, MatrixGain

from pinch_drake.diagram import build_closed_loop, make_station
from pinch_drake.rig import resolve
from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import advance, collect

SCENARIOS = ("sim_cube", "sim_trapezoid", "sim_sphere")
RATIO_TARGET = 0.8
STEP_P99_TARGET_US = 50.0
RTF_CPU_TARGET = 2.0  # issue #12: 30 sim s in at most 15 s of CPU
SLIP_TARGET = 1e-5  # m/s, issue #12: loaded contacts at rest
JOINT_SPEED_TARGET = 1e-4  # rad/s, issue #12
LOG_PERIOD = 0.002  # build_closed_loop's default
HOLD_KP = 1.0  # N m/rad, the hold baseline's joint stiffness
BASELINES = ("hold", "constant")


# --- simulation runs ------------------------------------------------------------------------------

def _plant(diagram):
    return diagram.GetSubsystemByName("station").GetSubsystemByName("plant")


def _advance(simulator: Simulator, duration: float) -> tuple[float, float]:
    """simulate()'s own harness (monitor, 0.1 s chunks); returns (wall, CPU) seconds."""
    cpu = time.process_time()
    wall = advance(simulator, duration, progress=False)
    return wall, time.process_time() - cpu


def _logs(diagram, context, names) -> dict[str, np.ndarray]:
    out = {}
    for name in names:
        log = diagram.GetSubsystemByName(f"log.{name}").FindLog(context)
        out[name] = log.data().copy()
        out["t"] = log.sample_times().copy()
    return out


def _contact_summary(logs) -> dict:
    """Mean contact force magnitude per tip, time in contact, final signed distances."""
    f = logs["contact_forces"]
    norms = np.array([np.linalg.norm(f[3 * i:3 * i + 3], axis=0) for i in (0, 1)])
    return {
        "mean_force_N": [float(x) for x in norms.mean(axis=1)],
        "fraction_in_contact": float(np.mean(np.all(norms > 1e-6, axis=0))),
        "final_signed_distance_m": [float(d) for d in logs["signed_distance"][:, -1]],
    }


def _run(diagram, init, duration: float, logged, config) -> dict:
    simulator = Simulator(diagram)
    ApplySimulatorConfig(config, simulator)
    context = simulator.get_mutable_context()
    init(context)
    wall, cpu = _advance(simulator, duration)
    return {"context": context, "wall_s": wall, "cpu_s": cpu, "sim_time_s": context.get_time(),
            "logs": _logs(diagram, context, logged)}


def _logger_names(diagram) -> list[str]:
    return [s.get_name().removeprefix("log.") for s in diagram.GetSystems()
            if s.get_name().startswith("log.")]


def run_closed_loop(scenario, duration: float) -> dict:
    start = time.perf_counter()
    loop = build_closed_loop(resolve(scenario), log_period=LOG_PERIOD)
    diagram = loop.diagram
    build = time.perf_counter() - start
    plant, controller = _plant(diagram), diagram.GetSubsystemByName("controller")
    station = diagram.GetSubsystemByName("station")
    n = loop.rig.hand.num_joints
    grab = {}

    def init(context):
        loop.set_initial_conditions(context)
        grab["x0"] = plant.GetPositionsAndVelocities(plant.GetMyContextFromRoot(context)).copy()
        grab["q0"] = station.GetOutputPort("fingers.state_measured").Eval(
            station.GetMyContextFromRoot(context))[:n].copy()
        grab["u0"] = controller.GetOutputPort("joint_torques").Eval(
            controller.GetMyContextFromRoot(context)).copy()

    run = _run(diagram, init, duration, _logger_names(diagram), scenario.simulator)
    run.update(grab, diagram=diagram, controller=controller, build_s=build,
               logged=_logger_names(diagram),
               metrics=compute_metrics(collect(loop, run["context"], run["wall_s"])))
    return run


def build_plant_only(scenario, baseline: str, u0: np.ndarray, q0: np.ndarray, K_v: np.ndarray):
    """The station driven by C++ systems only (see the module docstring); (diagram, logged)."""
    builder = DiagramBuilder()
    sim = make_station(resolve(scenario), "sim")
    station = builder.AddSystem(sim.diagram)
    n = u0.size
    torque_in = station.GetInputPort("fingers.torque_commanded")
    if baseline == "constant":
        source = builder.AddNamedSystem("constant_torques", ConstantVectorSource(u0))
        torques = source.get_output_port()
    elif baseline == "hold":
        # u = u0 + Kp q0 - [Kp I, K_v] [q; v]: stateless, so the diagram stays purely discrete.
        gain = np.hstack([-HOLD_KP * np.eye(n), -np.diag(K_v)])
        feedback = builder.AddNamedSystem("hold_gain", MatrixGain(gain))
        offset = builder.AddNamedSystem("hold_offset", ConstantVectorSource(u0 + HOLD_KP * q0))
        adder = builder.AddNamedSystem("hold_sum", Adder(2, n))
        builder.Connect(station.GetOutputPort("fingers.state_measured"), feedback.get_input_port())
        builder.Connect(feedback.get_output_port(), adder.get_input_port(0))
        builder.Connect(offset.get_output_port(), adder.get_input_port(1))
        torques = adder.get_output_port()
    else:
        raise ValueError(f"unknown baseline '{baseline}' (choose from {', '.join(BASELINES)})")
    builder.Connect(torques, torque_in)
    # The station's signals and the torques; rolling_angles is controller state, nothing to log
    # without a controller.
    logged = {name: sim.port(port) for name, port in sim.logged.items()}
    logged["joint_torques"] = torques
    for name, out in logged.items():
        LogVectorOutput(out, builder, LOG_PERIOD).set_name(f"log.{name}")
    logged = list(logged)
    diagram = builder.Build()
    diagram.set_name(f"plant_only_{baseline}")
    return diagram, logged


def run_plant_only(scenario, duration: float, baseline: str, x0: np.ndarray, u0: np.ndarray,
                   q0: np.ndarray) -> dict:
    start = time.perf_counter()
    K_v = np.tile(np.asarray(scenario.controller.K_v, dtype=float), 2)
    diagram, logged = build_plant_only(scenario, baseline, u0, q0, K_v)
    build = time.perf_counter() - start
    plant = _plant(diagram)

    def init(context):
        plant.SetPositionsAndVelocities(plant.GetMyMutableContextFromRoot(context), x0)

    run = _run(diagram, init, duration, logged, scenario.simulator)
    run.update(logged=logged, build_s=build)
    return run


# --- one controller step --------------------------------------------------------------------------

def _stats(us: np.ndarray) -> dict:
    return {"median": float(np.median(us)), "p99": float(np.percentile(us, 99)),
            "mean": float(np.mean(us)), "max": float(np.max(us))}


def time_controller_steps(controller, logs: dict, samples: int, warmup: int = 100) -> dict:
    """Per-sample wall (and thread CPU) time of joint_torques + the periodic update, in us."""
    context = controller.CreateDefaultContext()
    state_port = controller.GetInputPort("finger_state")
    frames_port = controller.GetInputPort("contact_frames")
    torques = controller.GetOutputPort("joint_torques")
    X, F, R = logs["finger_state"], logs["contact_frames"], logs["rolling_angles"]
    n_states, n_q = X.shape[1], X.shape[0] // 2
    clock, cpu_clock = time.perf_counter_ns, time.thread_time_ns
    eval_ns = np.empty(samples, dtype=np.int64)
    update_ns = np.empty(samples, dtype=np.int64)
    cpu_ns = np.empty(samples, dtype=np.int64)
    for k in range(-warmup, samples):
        j = k % n_states
        state_port.FixValue(context, X[:, j])
        frames_port.FixValue(context, F[:, j])
        context.SetDiscreteState(np.r_[R[:, j], 1.0, X[:n_q, j - 1]])  # rolling, last step's q
        c0 = cpu_clock()
        t0 = clock()
        torques.Eval(context)
        t1 = clock()
        controller.EvalUniquePeriodicDiscreteUpdate(context)
        t2 = clock()
        c1 = cpu_clock()
        if k >= 0:
            eval_ns[k], update_ns[k], cpu_ns[k] = t1 - t0, t2 - t1, c1 - c0
    # For reference, an Eval that is a cache hit (nothing recomputed).
    torques.Eval(context)
    t0 = clock()
    torques.Eval(context)
    cached_ns = clock() - t0
    return {"step_us": (eval_ns + update_ns) / 1e3,
            "step": _stats((eval_ns + update_ns) / 1e3), "joint_torques": _stats(eval_ns / 1e3),
            "discrete_update": _stats(update_ns / 1e3), "step_cpu": _stats(cpu_ns / 1e3),
            "samples": samples, "distinct_states": min(samples, n_states),
            "cached_eval_us": cached_ns / 1e3}


# --- profile --------------------------------------------------------------------------------------

def profile_closed_loop(scenario, duration: float, top: int = 25) -> str:
    """cProfile of the closed loop (built and initialized outside the profile); the report text."""
    loop = build_closed_loop(resolve(scenario), log_period=LOG_PERIOD)
    simulator = Simulator(loop.diagram)
    context = simulator.get_mutable_context()
    loop.set_initial_conditions(context)
    ApplySimulatorConfig(scenario.simulator, simulator)
    profiler = cProfile.Profile()
    profiler.enable()
    wall, _ = _advance(simulator, duration)
    profiler.disable()
    out = io.StringIO()
    out.write(f"cProfile: closed loop, {duration:g} sim s in {wall:.2f} wall s (profiled; "
              "AdvanceTo's own time is the C++ plant, SceneGraph and framework)\n")
    stats = pstats.Stats(profiler, stream=out)
    out.write("\n-- top by own time --\n")
    stats.sort_stats("tottime").print_stats(top)
    for label, pattern in (("controller", r"pinch_controller\.py|contact_frames\.py"),
                           ("contact truth", r"contact_truth\.py")):
        out.write(f"\n-- {label}: by cumulative time --\n")
        stats.sort_stats("cumulative").print_stats(pattern, top)
        out.write(f"\n-- {label}: callees --\n")
        stats.sort_stats("tottime").print_callees(pattern)
    return out.getvalue()


# --- main -----------------------------------------------------------------------------------------

def _best(runs: list[dict]) -> dict:
    return min(runs, key=lambda r: r["wall_s"])


def _verdict(ok: bool) -> str:
    return "PASS" if ok else "FAIL"


def _rtf(run, clock="wall_s"):
    return run["sim_time_s"] / run[clock]


def bench_scenario(scenario, args) -> tuple[dict, dict]:
    """Closed loop and plant-alone runs of one scenario: (its figures, the best closed run)."""
    closed_runs, plant_runs = [], {b: [] for b in args.baselines}
    for _ in range(args.repeats):  # interleaved, so slow spells of a shared machine hit all runs
        closed_runs.append(run_closed_loop(scenario, args.duration))
        first = closed_runs[0]
        for b in args.baselines:
            plant_runs[b].append(
                run_plant_only(scenario, args.duration, b, first["x0"], first["u0"], first["q0"]))
    closed = _best(closed_runs)
    plants = {b: _best(runs) for b, runs in plant_runs.items()}
    plant = plants[args.baseline]
    m = closed["metrics"]
    step = scenario.plant.time_step
    # A continuous plant has no fixed step: us per millisecond of sim time instead.
    per, per_name = (step, "us_per_plant_step") if step > 0 else (1e-3, "us_per_sim_ms")
    n_steps = args.duration / per
    figures = {
        "closed_loop_rtf": _rtf(closed), "closed_loop_rtf_cpu": _rtf(closed, "cpu_s"),
        "plant_only_rtf": _rtf(plant), "plant_only_rtf_cpu": _rtf(plant, "cpu_s"),
        "ratio": _rtf(closed) / _rtf(plant), "ratio_cpu": _rtf(closed, "cpu_s") / _rtf(plant, "cpu_s"),
        "slip_speed_m_s": m["slip_speed_m_s"], "converged": m["converged"],
        "failed_criteria": m["failed_criteria"], "final_joint_speed_max": m["final_joint_speed_max"],
        "final_object_speed": m["final_object_speed"], "force_error_rel": m["force_error_rel"],
        "parallel_angle_deg": m["parallel_angle_deg"],
        "plant_time_step_s": step, "simulator": {
            "integration_scheme": scenario.simulator.integration_scheme,
            "accuracy": scenario.simulator.accuracy,
            "max_step_size": scenario.simulator.max_step_size,
            "use_error_control": scenario.simulator.use_error_control},
        "baselines": {
            b: {"rtf": _rtf(r), "rtf_cpu": _rtf(r, "cpu_s"), "ratio": _rtf(closed) / _rtf(r),
                "wall_s": r["wall_s"], "cpu_s": r["cpu_s"], "build_s": r["build_s"],
                per_name: 1e6 * r["wall_s"] / n_steps,
                "all_wall_s": [x["wall_s"] for x in plant_runs[b]],
                "contact": _contact_summary(r["logs"]), "loggers": r["logged"]}
            for b, r in plants.items()},
        "closed_loop": {"wall_s": closed["wall_s"], "cpu_s": closed["cpu_s"],
                        "build_s": closed["build_s"], per_name: 1e6 * closed["wall_s"] / n_steps,
                        "all_wall_s": [x["wall_s"] for x in closed_runs],
                        "contact": _contact_summary(closed["logs"]), "loggers": closed["logged"]},
        "u0": closed["u0"].tolist(),
    }
    return figures, closed


def _print_scenario(name: str, r: dict, baseline: str) -> None:
    cl = r["closed_loop"]
    print(f"  {name}: closed_loop_rtf {r['closed_loop_rtf']:.3f} (cpu {r['closed_loop_rtf_cpu']:.3f}; "
          f"{cl['wall_s']:.1f} s wall, {cl['cpu_s']:.1f} s cpu; mean tip force "
          f"{np.mean(cl['contact']['mean_force_N']):.2f} N)")
    for b in r["baselines"]:
        p = r["baselines"][b]
        mark = "plant_only_rtf" if b == baseline else f"  ({b})"
        print(f"    {mark:<17} {p['rtf']:.3f} (cpu {p['rtf_cpu']:.3f}; mean tip force "
              f"{np.mean(p['contact']['mean_force_N']):.2f} N, in contact "
              f"{100 * p['contact']['fraction_in_contact']:.0f}% of the run) [{b} baseline]")
    print(f"    ratio {r['ratio']:.3f} (cpu {r['ratio_cpu']:.3f}) target >= {RATIO_TARGET:g} "
          f"{_verdict(r['ratio'] >= RATIO_TARGET)}; slip "
          + ", ".join(f"{v:.1e}" for v in r["slip_speed_m_s"])
          + f" m/s; joints {r['final_joint_speed_max']:.1e} rad/s; "
          f"{'converged' if r['converged'] else 'NOT converged: ' + ', '.join(r['failed_criteria'])}")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--json", metavar="FILE", help="write the figures to FILE as JSON")
    parser.add_argument("--duration", type=float, default=30.0, metavar="S",
                        help="sim seconds of each run (default 30, the scenarios' own)")
    parser.add_argument("--scenarios", default=",".join(SCENARIOS), metavar="A,B,..",
                        help=f"comma-separated scenarios (default {','.join(SCENARIOS)})")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        help="a scenario override applied to every scenario (repeatable)")
    parser.add_argument("--samples", type=int, default=2000, metavar="N",
                        help="controller steps to time (default 2000)")
    parser.add_argument("--blocks", type=int, default=5, metavar="B",
                        help="time the controller in B blocks of --samples steps; the verdict "
                             "is on the best block's p99 (default 5)")
    parser.add_argument("--repeats", type=int, default=1, metavar="K",
                        help="run each simulation K times, keep the fastest (default 1)")
    parser.add_argument("--baseline", choices=BASELINES, default="hold",
                        help="the plant-only run that plant_only_rtf reports (default hold)")
    parser.add_argument("--all-baselines", action="store_true",
                        help="also run the other baseline (constant: on a continuous plant the "
                             "cube flies off and the run is ~50 x slower than the hold)")
    parser.add_argument("--profile", type=float, default=0.0, metavar="S",
                        help="also cProfile the first scenario's closed loop for S sim seconds")
    args = parser.parse_args(argv)
    if min(args.duration, args.samples, args.repeats, args.blocks) <= 0:
        parser.error("--duration, --samples, --blocks and --repeats must be positive")
    names = [n for n in args.scenarios.split(",") if n]
    args.baselines = [args.baseline] + [b for b in BASELINES
                                        if args.all_baselines and b != args.baseline]

    load_before = os.getloadavg()
    per_scenario, first_closed = {}, None
    print(f"bench_sim: {', '.join(names)}, {args.duration:g} sim s per run (best of "
          f"{args.repeats}), overrides {args.set or 'none'}, {os.cpu_count()} CPUs, load "
          f"{load_before[0]:.1f}", flush=True)
    for name in names:
        scenario = load_scenario(name, args.set)
        per_scenario[name], closed = bench_scenario(scenario, args)
        per_scenario[name]["loadavg_1min_after"] = os.getloadavg()[0]
        _print_scenario(name, per_scenario[name], args.baseline)
        if args.json:  # what is done so far, in case a long run is stopped
            _write_json(args.json, {"partial": True, "overrides": args.set,
                                    "duration_s": args.duration, "scenarios": per_scenario})
        first_closed = first_closed or closed
    first_name = names[0]
    first = per_scenario[first_name]
    # This shared machine runs the same code at twice the cost in some spells (its CPU time
    # shows it too), so the step is timed in blocks: the best block is the controller's own cost,
    # all samples pooled and every block are printed beside it.
    blocks = [time_controller_steps(first_closed["controller"], first_closed["logs"], args.samples)
              for _ in range(args.blocks)]
    steps = min(blocks, key=lambda b: b["step"]["p99"])
    pooled = _stats(np.concatenate([b["step_us"] for b in blocks]))
    load_after = os.getloadavg()
    step = steps["step"]
    import pydrake

    result = {
        **{k: first[k] for k in ("closed_loop_rtf", "plant_only_rtf", "ratio",
                                 "closed_loop_rtf_cpu", "plant_only_rtf_cpu", "ratio_cpu",
                                 "baselines", "closed_loop", "u0", "plant_time_step_s")},
        "controller_step_us": {"median": step["median"], "p99": step["p99"]},
        "controller_step_all_blocks_us": {
            "pooled": pooled,
            "blocks": [{"median": b["step"]["median"], "p99": b["step"]["p99"]} for b in blocks]},
        "targets": {"ratio_min": RATIO_TARGET, "controller_step_p99_us_max": STEP_P99_TARGET_US,
                    "closed_loop_rtf_cpu_min": RTF_CPU_TARGET,
                    "slip_speed_m_s_max": SLIP_TARGET, "joint_speed_max": JOINT_SPEED_TARGET},
        "pass": {"ratio": bool(first["ratio"] >= RATIO_TARGET),
                 "controller_step_p99": bool(step["p99"] <= STEP_P99_TARGET_US),
                 **{f"{n}.{k}": ok for n, r in per_scenario.items() for k, ok in (
                     ("closed_loop_rtf_cpu", r["closed_loop_rtf_cpu"] >= RTF_CPU_TARGET),
                     ("ratio", r["ratio"] >= RATIO_TARGET),
                     ("slip_speed", max(r["slip_speed_m_s"]) <= SLIP_TARGET),
                     ("joint_speed", r["final_joint_speed_max"] <= JOINT_SPEED_TARGET),
                     ("converged", r["converged"]))}},
        "plant_only_baseline": args.baseline,
        "scenarios": per_scenario,
        "controller_step_detail_us": {k: steps[k] for k in
                                      ("step", "joint_torques", "discrete_update", "step_cpu")},
        "controller_cached_eval_us": steps["cached_eval_us"],
        "controller_samples": steps["samples"],
        "controller_blocks": args.blocks,
        "controller_distinct_states": steps["distinct_states"],
        "scenario": first_name,
        "overrides": args.set,
        "duration_s": args.duration,
        "repeats": args.repeats,
        "machine": {"cpu_count": os.cpu_count(),
                    "processor": platform.processor() or platform.machine(),
                    "python": platform.python_version(),
                    "drake": getattr(pydrake, "__version__", None) or _drake_version(),
                    "loadavg_1min_before_after": [load_before[0], load_after[0]]},
    }
    print(f"  controller_step_us ({first_name}) median {step['median']:.1f}, p99 "
          f"{step['p99']:.1f}  target p99 <= {STEP_P99_TARGET_US:g}  "
          f"{_verdict(result['pass']['controller_step_p99'])}  (the best of {args.blocks} blocks "
          f"of {steps['samples']} samples; pooled p99 {pooled['p99']:.1f})")
    print(f"  load {load_before[0]:.1f} -> {load_after[0]:.1f}")
    if args.json:
        _write_json(args.json, result)
    if args.profile > 0:
        print()
        print(profile_closed_loop(load_scenario(first_name, args.set), args.profile))
    return 0


def _write_json(path: str, data: dict) -> None:
    with open(path, "w") as f:
        json.dump(data, f, indent=2)
        f.write("\n")


def _drake_version():
    try:
        from importlib.metadata import version

        return version("drake")
    except Exception:  # noqa: BLE001
        return None


if __name__ == "__main__":
    sys.exit(main())
