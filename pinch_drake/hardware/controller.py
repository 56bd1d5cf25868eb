"""The controller side deployed to the hand: the hardware station, the contact frames of the
tactile poses on the wire, and the same controller side as in simulation
(diagram.add_controller_side: PinchController and, for a scenario with ``phases``, the grasp's
GraspPhaseLogic on the tactile contact flags)."""

from __future__ import annotations

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder

from pinch_drake.diagram import ClosedLoop, add_controller_side, add_loggers, make_station
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_status_t
from pinch_drake.hardware.tactile_frames import TactileContactFrames
from pinch_drake.rig import Rig


def build_hardware_controller(rig: Rig, lcm: DrakeLcm, config: HardwareConfig,
                              clock=None) -> ClosedLoop:
    """make_station(rig, "hardware") (judging freshness on ``clock``, see make_hardware_station)
    + TactileContactFrames + the controller side, logged at the control period as
    ``log.<name>``: the station's signals (Station.logged: safety reason, status age and counts,
    finger state) and the controller side's (torques, rolling angles, and with phases
    ``phase``)."""
    builder = DiagramBuilder()
    station = make_station(rig, "hardware", lcm=lcm, config=config, clock=clock)
    builder.AddSystem(station.diagram)
    frames = builder.AddNamedSystem("tactile_frames", TactileContactFrames(rig.hand))
    builder.Connect(station.port("fingers.state_measured"), frames.GetInputPort("finger_state"))
    for i in (1, 2):
        builder.Connect(station.port(f"tactile_{i}.pose"), frames.GetInputPort(f"pose_{i}"))
    side = add_controller_side(builder, rig, station, frames.GetOutputPort("contact_frames"),
                               contact=frames.GetOutputPort("contact"))
    logged = {name: station.port(port) for name, port in station.logged.items()}
    logged.update(side.logged)
    add_loggers(builder, logged, rig.scenario.controller.control_period)
    diagram = builder.Build()
    diagram.set_name("hardware_controller")
    return ClosedLoop(diagram, station, rig)


def start_from_status(loop: ClosedLoop, context, status: hand_status_t) -> None:
    """Before the first tick: the station's StatusMonitor measures the hand's first status
    (validated by the caller) until it reads one itself, and a grasp's closing starts from its
    joint positions (the scenario's ``initial.q`` is where simulation puts the fingers; the hand
    may be elsewhere, and a position command that starts elsewhere jumps)."""
    monitor = loop.station.diagram.GetSubsystemByName("status_monitor")
    monitor.start_from(monitor.GetMyMutableContextFromRoot(context),
                       np.concatenate([status.position, status.velocity]), status.torque_measured)
    if loop.diagram.HasSubsystemNamed("phase_logic"):
        logic = loop.diagram.GetSubsystemByName("phase_logic")
        logic.set_start_position(logic.GetMyMutableContextFromRoot(context), status.position)
