"""Running a closed-loop diagram: initial conditions, divergence checks, logs."""

from __future__ import annotations

import dataclasses as dc
import sys
import time

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import Diagram, EventStatus

from pinch_drake.control import PinchController
from pinch_drake.diagram import build_closed_loop
from pinch_drake.hand import make_finger_plant, scenario_hand, tip_frames
from pinch_drake.initial import solve_finger_ik, tip_targets_in_contact
from pinch_drake.scenario import Scenario, perturbed
from pinch_drake.station.reference import set_reference_initial_state
from pinch_drake.station.sim import analysis_plant


class SimulationError(RuntimeError):
    """The simulation diverged or left the conditions the controller is defined for."""


@dc.dataclass
class SimulationLog:
    """Logged signals (each n x T) at times ``t``, plus how long the run took."""

    scenario: Scenario
    t: np.ndarray
    signals: dict[str, np.ndarray]
    wall_time_s: float
    station_kind: str = "sim"


def set_initial_conditions(diagram: Diagram, context, scenario: Scenario) -> np.ndarray:
    """Puts the fingers in the scenario's initial grasp; returns q = [q1; q2]."""
    station = diagram.GetSubsystemByName("station")
    if not station.HasSubsystemNamed("plant"):
        return set_reference_initial_state(station, context, scenario)
    plant = station.GetSubsystemByName("plant")
    plant_context = plant.GetMyMutableContextFromRoot(context)
    hand = scenario_hand(scenario)
    if scenario.initial.q is not None:
        q = np.asarray(scenario.initial.q, dtype=float)
    else:
        station_context = station.GetMyContextFromRoot(context)
        query = station.GetOutputPort("query_object").Eval(station_context)
        object_body = plant.GetBodyByName("object")
        (object_geometry,) = plant.GetCollisionGeometriesForBody(object_body)
        targets = tip_targets_in_contact(scenario, query, object_geometry)
        fingers, instances = make_finger_plant(hand)
        q = solve_finger_ik(fingers, tip_frames(fingers, instances), targets, hand)
    n = hand.joints_per_finger
    for k, name in enumerate(hand.pinching):
        plant.SetPositions(plant_context, plant.GetModelInstanceByName(name), q[k * n:(k + 1) * n])
    return q


def _finite_state_monitor(diagram: Diagram):
    station = diagram.GetSubsystemByName("station")
    state = station.GetOutputPort("plant_state")

    def monitor(context):
        if not np.all(np.isfinite(state.Eval(station.GetMyContextFromRoot(context)))):
            return EventStatus.Failed(station, "non-finite plant state")
        return EventStatus.Succeeded()

    return monitor


def simulate(scenario: Scenario, duration: float | None = None, meshcat: Meshcat | None = None,
             progress: bool | None = None, station_kind: str = "sim",
             controller: PinchController | None = None, meter: bool = False) -> SimulationLog:
    """Builds the closed loop for the scenario (jittered by its seed), runs it, returns the logs.

    ``station_kind``, ``controller`` and ``meter`` are those of ``build_closed_loop``.
    """
    scenario = perturbed(scenario)
    duration = scenario.duration if duration is None else duration
    diagram = build_closed_loop(scenario, station_kind, meshcat=meshcat, controller=controller,
                                meter=meter)
    simulator = Simulator(diagram)
    set_initial_conditions(diagram, simulator.get_mutable_context(), scenario)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    wall = advance(simulator, duration, progress)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    return SimulationLog(scenario, *_collect(diagram, simulator.get_context(), scenario),
                         wall_time_s=wall, station_kind=station_kind)


def advance(simulator: Simulator, duration: float, progress: bool | None = None) -> float:
    """Runs a closed-loop simulator to t = duration; returns the wall time [s].

    A non-finite plant state or a failed contact solve raises SimulationError.
    """
    simulator.set_monitor(_finite_state_monitor(simulator.get_system()))
    context = simulator.get_context()
    show = sys.stderr.isatty() if progress is None else progress
    bar = _progress_bar(duration, show)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        while context.get_time() < duration:
            simulator.AdvanceTo(min(duration, context.get_time() + 0.1))
            bar.update(context.get_time() - bar.n)
    except (RuntimeError, ValueError, SystemExit) as e:
        # An exception raised in a Python cache-entry callback that Drake calls (e.g. a C++
        # precondition on a non-finite state) reaches here as SystemExit.
        reason = str(e).strip().splitlines()[0].rstrip(".")
        raise SimulationError(
            f"simulation diverged at t = {context.get_time():.3f} s: {reason}") from None
    finally:
        bar.close()
    return time.perf_counter() - start


def _collect(diagram: Diagram, context, scenario: Scenario):
    signals = {}
    for logger in diagram.GetSystems():
        if logger.get_name().startswith("log."):
            log = logger.FindLog(context)
            t = log.sample_times().copy()
            signals[logger.get_name().removeprefix("log.")] = log.data().copy()
    plant, _ = analysis_plant(scenario)
    body = plant.GetBodyByName("object")
    v0 = plant.num_positions() + body.floating_velocities_start_in_v()
    signals["object_velocity"] = signals["plant_state"][v0:v0 + 6]  # [w; v] in the hand frame
    return t, signals


def _progress_bar(duration: float, show: bool):
    from tqdm import tqdm

    return tqdm(total=duration, unit="sim s", disable=not show,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
