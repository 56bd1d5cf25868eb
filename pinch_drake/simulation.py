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
from pinch_drake.diagram import ClosedLoop, build_closed_loop
from pinch_drake.rig import Rig, resolve
from pinch_drake.scenario import Scenario, perturbed


class SimulationError(RuntimeError):
    """The simulation diverged or left the conditions the controller is defined for."""


@dc.dataclass
class SimulationLog:
    """Logged signals (each n x T) at times ``t`` of a run of ``rig`` on a station of
    ``station_kind``, whose ``plant_state`` has the layout of ``plant`` (Station.plant), plus how
    long the run took."""

    rig: Rig
    t: np.ndarray
    signals: dict[str, np.ndarray]
    wall_time_s: float
    station_kind: str
    plant: object

    @property
    def scenario(self) -> Scenario:
        return self.rig.scenario

    @property
    def fingers(self) -> list:
        """The pinching fingers' model instances in ``plant``, finger 1 first."""
        return [self.plant.GetModelInstanceByName(name) for name in self.rig.hand.pinching]


def _finite_state_monitor(diagram: Diagram):
    station = diagram.GetSubsystemByName("station")
    state = station.GetOutputPort("plant_state")

    def monitor(context):
        if not np.all(np.isfinite(state.Eval(station.GetMyContextFromRoot(context)))):
            return EventStatus.Failed(station, "non-finite plant state")
        return EventStatus.Succeeded()

    return monitor


def make_simulator(loop: ClosedLoop) -> Simulator:
    """A Simulator of the closed loop, the station in the scenario's initial grasp."""
    simulator = Simulator(loop.diagram)
    loop.set_initial_conditions(simulator.get_mutable_context())
    return simulator


def simulate(scenario: Scenario, duration: float | None = None, meshcat: Meshcat | None = None,
             progress: bool | None = None, station_kind: str = "sim",
             controller: PinchController | None = None, meter: bool = False) -> SimulationLog:
    """Builds the closed loop for the scenario (jittered by its seed), runs it, returns the logs.

    ``station_kind``, ``controller`` and ``meter`` are those of ``build_closed_loop``.
    """
    scenario = perturbed(scenario)
    duration = scenario.duration if duration is None else duration
    loop = build_closed_loop(resolve(scenario), station_kind, meshcat=meshcat,
                             controller=controller, meter=meter)
    simulator = make_simulator(loop)
    if meshcat is not None:
        meshcat.StartRecording(set_visualizations_while_recording=True)
    wall = advance(simulator, duration, progress)
    if meshcat is not None:
        meshcat.StopRecording()
        meshcat.PublishRecording()
    return collect(loop, simulator.get_context(), wall)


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


def collect(loop: ClosedLoop, context, wall_time_s: float) -> SimulationLog:
    """The logs of every ``log.*`` sink of the loop, and the object's velocity [w; v] (hand
    frame) taken from ``plant_state``."""
    signals, t = {}, None
    for logger in loop.diagram.GetSystems():
        if logger.get_name().startswith("log."):
            log = logger.FindLog(context)
            t = log.sample_times().copy()
            signals[logger.get_name().removeprefix("log.")] = log.data().copy()
    plant = loop.station.plant
    body = plant.GetBodyByName("object")
    v0 = plant.num_positions() + body.floating_velocities_start_in_v()
    signals["object_velocity"] = signals["plant_state"][v0:v0 + 6]
    return SimulationLog(loop.rig, t, signals, wall_time_s, loop.station.kind, plant)


def _progress_bar(duration: float, show: bool):
    from tqdm import tqdm

    return tqdm(total=duration, unit="sim s", disable=not show,
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
