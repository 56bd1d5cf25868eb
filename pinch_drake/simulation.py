"""Running a closed-loop diagram: initial conditions, divergence checks, logs."""

from __future__ import annotations

import dataclasses as dc
import sys
import time

import numpy as np
from pydrake.geometry import Meshcat
from pydrake.systems.analysis import ApplySimulatorConfig, Simulator
from pydrake.systems.framework import Diagram, EventStatus

from pinch_drake.control import PinchController
from pinch_drake.diagram import ClosedLoop, build_closed_loop
from pinch_drake.rig import Rig, resolve
from pinch_drake.scenario import Scenario, perturbed


PROGRESS_PERIOD_S = 5.0  # wall seconds between progress lines
PROGRESS_PREFIX = "  t = "  # every progress line starts with it (tests filter them by it)
_CHUNK_S = 0.05  # sim seconds per AdvanceTo, so that a slow run still reports every few seconds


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
    """A Simulator of the closed loop, the station in the scenario's initial grasp, configured
    by ``scenario.simulator`` (integrator, accuracy, largest step)."""
    simulator = Simulator(loop.diagram)
    ApplySimulatorConfig(loop.rig.scenario.simulator, simulator)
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

    Progress (``progress`` None or True; False: silent): a tqdm bar when stderr is a terminal,
    else a line on stderr every PROGRESS_PERIOD_S of wall time (ProgressLines). A non-finite
    plant state or a failed contact solve raises SimulationError.
    """
    simulator.set_monitor(_finite_state_monitor(simulator.get_system()))
    context = simulator.get_context()
    show = progress is None or progress
    bar = _progress_bar(duration) if show and sys.stderr.isatty() else ProgressLines(duration,
                                                                                     show)
    start = time.perf_counter()
    try:
        simulator.Initialize()
        while context.get_time() < duration:
            simulator.AdvanceTo(min(duration, context.get_time() + _CHUNK_S))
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


class ProgressLines:
    """Progress for a stderr that is not a terminal (a log file, a pipe, a CI job): every
    ``period`` [s] of wall time, one line ``  t = 12.0/30.0 sim s, wall 24 s, ETA 36 s (0.50 x
    real time)`` on stderr; nothing for a run shorter than ``period``, or with ``show`` False.
    The same ``update(increment)``, ``n`` and ``close()`` as the tqdm bar it stands in for."""

    def __init__(self, total: float, show: bool = True, period: float | None = None,
                 clock=time.perf_counter):
        self.total, self.n, self._show, self._clock = total, 0.0, show, clock
        self._period = PROGRESS_PERIOD_S if period is None else period
        self._start = clock()
        self._next = self._start + self._period

    def update(self, increment: float) -> None:
        self.n += increment
        now = self._clock()
        if not self._show or now < self._next:
            return
        self._next = now + self._period
        wall = now - self._start
        rate = self.n / wall if wall > 0 else 0.0
        eta = f"{(self.total - self.n) / rate:.0f} s" if rate > 0 else "?"
        print(f"{PROGRESS_PREFIX}{self.n:.1f}/{self.total:.1f} sim s, wall {wall:.0f} s, ETA "
              f"{eta} ({rate:.2f} x real time)", file=sys.stderr, flush=True)

    def close(self) -> None:
        pass


def _progress_bar(duration: float):
    from tqdm import tqdm

    return tqdm(total=duration, unit="sim s",
                bar_format="{l_bar}{bar}| {n:.1f}/{total:.1f} sim s [{elapsed}<{remaining}]")
