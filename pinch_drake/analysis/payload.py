"""The payload experiment: the heaviest object a grasp holds with gravity on.

The controller is derived for a weightless object (assumption iv) and rigid, rolling contacts
(assumptions ii-iii); eq. (control) has no gravity term. Here the scenario is first run with
gravity off until its grasp settles (as if the object rested on a support); from that grasp, its
object made denser (``object.mass``), gravity is on (the fingers' own weight is carried by the
hand, as eq. sys1 has no gravity term, unless ``finger_gravity``), and the mass is bisected for
the heaviest one held: over ``duration`` no tip slips (metrics.slip_figures), none loses contact
and the object sinks by at most ``max_drop``. Every figure comes from the runs: the plant's
state and contact results.
"""

from __future__ import annotations

import copy
import dataclasses as dc
import math
import sys

import numpy as np

from pydrake.math import RollPitchYaw

from pinch_drake.analysis.metrics import (_joint_velocities, compute_metrics, contact_lost_at,
                                          slip_figures)
from pinch_drake.scenario import Scenario, validate
from pinch_drake.simulation import SimulationError, SimulationLog, simulate
from pinch_drake.object_model import load_object_model
from pinch_drake.station.sim import GRAVITY

SINK_WINDOW = 1.0  # s at the end of a trial over which its sinking speed is measured


@dc.dataclass
class PayloadConfig:
    """How long the gravity-free grasp may settle (``settle`` [s]), how a trial is judged and the
    bisection's stop: ``duration`` [s] of each trial, the largest ``max_drop`` [m] of the
    object's centre below its settled height, the relative ``tolerance`` of the bracket
    [lightest failed / heaviest held - 1], and ``finger_gravity`` (gravity on the finger links
    too)."""

    settle: float = 5.0
    duration: float = 5.0
    max_drop: float = 0.01
    tolerance: float = 0.05
    finger_gravity: bool = False


@dc.dataclass
class PayloadResult:
    """Per f_d, the bracket of the heaviest object held and every trial run (``report``)."""

    report: dict

    @property
    def passed(self) -> bool:
        return all(r["heaviest_held_kg"] is not None for r in self.report["forces"])


def settled_grasp(scenario: Scenario, f_d: float, config: PayloadConfig = PayloadConfig()):
    """Runs the scenario at f_d with gravity off for ``config.settle`` s; returns the scenario
    starting from where that run ended (joint angles, object pose; no phases, no jitter) and the
    run's metrics. The controller's rolling angles restart at zero there: at a settled grasp
    their differences phi and psi, which eq. (control) uses, are at beta, close to zero."""
    free = copy.deepcopy(scenario)
    free.gravity, free.controller.f_d = False, f_d
    log = simulate(free, duration=config.settle, progress=False)
    plant = log.plant
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, -1])
    pose = plant.GetBodyByName("object").EvalPoseInWorld(context)
    start = copy.deepcopy(log.scenario)
    start.phases = None
    start.initial.q = log.signals["finger_state"][:log.rig.hand.num_joints, -1].tolist()
    start.initial.tip_jitter = start.initial.object_jitter_deg = 0.0
    start.object.position = pose.translation().tolist()
    start.object.rpy_deg = np.degrees(RollPitchYaw(pose.rotation()).vector()).tolist()
    return start, compute_metrics(log)


def heavy_scenario(scenario: Scenario, mass: float, f_d: float,
                   config: PayloadConfig = PayloadConfig()) -> Scenario:
    """The scenario with gravity on, its object weighing ``mass`` [kg] and the grasp force f_d."""
    out = copy.deepcopy(scenario)
    out.gravity, out.gravity_on_fingers = True, config.finger_gravity
    out.object.mass = mass
    out.controller.f_d = f_d
    validate(out, where=scenario.name)
    return out


def _object_height(log: SimulationLog) -> np.ndarray:
    """The object centre's height [m] along -gravity (hand z), from the plant's state."""
    plant = log.plant
    start = plant.GetBodyByName("object").floating_positions_start()
    return log.signals["plant_state"][start + 6]  # q = [quaternion (wxyz); p]


def payload_trial(scenario: Scenario, mass: float, f_d: float,
                  config: PayloadConfig = PayloadConfig()) -> dict:
    """One run of ``heavy_scenario``: held or not, the first failure (``slip``,
    ``lost_contact``, ``drop`` or ``diverged``) and the figures that decide it."""
    heavy = heavy_scenario(scenario, mass, f_d, config)
    trial = {"mass_kg": mass, "f_d_N": f_d}
    try:
        log = simulate(heavy, duration=config.duration, progress=False)
    except SimulationError as e:
        return {**trial, "held": False, "failure": "diverged", "reason": str(e)}
    z = _object_height(log)
    fall = z[0] - z
    dropped = np.flatnonzero(fall > config.max_drop)
    end = log.t >= log.t[-1] - SINK_WINDOW
    slip = slip_figures(log)
    events = {"slip": slip["slip_at_s"], "lost_contact": contact_lost_at(log),
              "drop": float(log.t[dropped[0]]) if dropped.size else None}
    happened = {name: t for name, t in events.items() if t is not None}
    failure = min(happened, key=happened.get) if happened else None
    return {**trial, "held": failure is None, "failure": failure,
            "failure_at_s": happened.get(failure),
            **slip,
            "contact_lost_at_s": events["lost_contact"],
            "drop_mm": 1e3 * float(fall.max()),
            "sink_speed_mm_s": 1e3 * float((z[end][0] - z[-1]) / (log.t[-1] - log.t[end][0])),
            "final_joint_speed_max": float(np.abs(_joint_velocities(log)[:, -1]).max()),
            "wall_time_s": log.wall_time_s}


def friction_limit(scenario: Scenario, f_d: float) -> float:
    """The mass [kg] whose weight two contacts pressed with f_d can carry by friction alone, for
    comparison: 2 mu f_d / g."""
    return 2 * scenario.contact.friction * f_d / float(np.linalg.norm(GRAVITY))


def find_payload(scenario: Scenario, f_d: float, config: PayloadConfig = PayloadConfig(),
                 on_trial=None) -> dict:
    """From ``settled_grasp``, bisects the object's mass (geometrically) between the model's own
    and 1.5 times the friction limit for the heaviest held at f_d; ``on_trial(trial)`` is called
    after each run."""
    start, settled = settled_grasp(scenario, f_d, config)
    trials = []

    def held(mass: float) -> bool:
        trials.append(payload_trial(start, mass, f_d, config))
        if on_trial is not None:
            on_trial(trials[-1])
        return trials[-1]["held"]

    lo, hi = load_object_model(scenario.object.shape).mass, 1.5 * friction_limit(scenario, f_d)
    heaviest = lightest_failed = None
    if held(lo):
        heaviest = lo
        if held(hi):
            heaviest = hi
        else:
            lightest_failed = hi
            while lightest_failed / heaviest > 1 + config.tolerance:
                mid = math.sqrt(heaviest * lightest_failed)
                if held(mid):
                    heaviest = mid
                else:
                    lightest_failed = mid
    else:
        lightest_failed = lo
    first = next((t for t in trials if t["mass_kg"] == lightest_failed), None)
    return {"f_d_N": f_d, "heaviest_held_kg": heaviest, "lightest_failed_kg": lightest_failed,
            "first_failure": None if first is None else first["failure"],
            "friction_limit_kg": friction_limit(scenario, f_d),
            "settled": {key: settled[key] for key in (
                "converged", "force_error_rel", "parallel_angle_deg", "final_joint_speed_max")},
            "trials": trials}


def bisection_trials(scenario: Scenario, f_d: float, config: PayloadConfig) -> int:
    """How many trials find_payload runs at most (for a progress bar)."""
    ratio = 1.5 * friction_limit(scenario, f_d) / load_object_model(scenario.object.shape).mass
    return 2 + max(0, math.ceil(math.log2(math.log(ratio) / math.log(1 + config.tolerance))))


def run_payload(scenario: Scenario, forces: list[float], config: PayloadConfig = PayloadConfig(),
                progress: bool | None = None) -> PayloadResult:
    """find_payload at each grasp force in ``forces`` [N], with a progress bar on a terminal."""
    from tqdm import tqdm

    show = sys.stderr.isatty() if progress is None else progress
    total = sum(bisection_trials(scenario, f, config) for f in forces)
    with tqdm(total=total, unit="trial", disable=not show) as bar:
        def step(trial):
            bar.set_postfix_str(f"f_d {trial['f_d_N']:g} N, {1e3 * trial['mass_kg']:.1f} g: "
                                f"{'held' if trial['held'] else trial['failure']}")
            bar.update()
        results = [find_payload(scenario, f, config, step) for f in forces]
    return PayloadResult({"scenario": scenario.name, **dc.asdict(config),
                          "gravity_m_s2": float(np.linalg.norm(GRAVITY)),
                          "friction_coefficient": scenario.contact.friction,
                          "forces": results})
