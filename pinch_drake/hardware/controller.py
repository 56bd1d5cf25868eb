"""The controller side deployed to the hand: the hardware station, tactile frames, PinchController,
and for a scenario with ``phases`` the grasp's GraspPhaseLogic on the tactile contact flags."""

from __future__ import annotations

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from pinch_drake.control import PinchController
from pinch_drake.diagram import add_grasp_phases
from pinch_drake.hand import scenario_hand
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_status_t
from pinch_drake.hardware.tactile_frames import TactileContactFrames
from pinch_drake.scenario import Scenario
from pinch_drake.station import make_station

# Logged at the control period: logger name -> (subsystem, output port).
CONTROLLER_LOGGED = {
    "reason": ("station", "safety.reason"),
    "status_age": ("station", "fingers.status_age"),
    "status_counts": ("station", "safety.status_counts"),
    "finger_state": ("station", "fingers.state_measured"),
    "joint_torques": ("controller", "joint_torques"),
    "rolling_angles": ("controller", "rolling_angles"),
}


def build_hardware_controller(scenario: Scenario, lcm: DrakeLcm,
                              config: HardwareConfig) -> Diagram:
    """make_station(scenario, "hardware") + TactileContactFrames + PinchController, logged as
    ``log.<name>`` for each entry of CONTROLLER_LOGGED. With ``scenario.phases``, GraspPhaseLogic
    (as in simulation) drives the station's ``fingers.mode`` and ``fingers.position_commanded``
    and the controller's ``enabled`` from the contact flags of the tactile poses on the wire; its
    ``phase`` is logged as ``log.phase``."""
    hand = scenario_hand(scenario)
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, "hardware", lcm=lcm, config=config))
    frames = builder.AddNamedSystem("tactile_frames", TactileContactFrames(hand))
    controller = builder.AddNamedSystem("controller", PinchController(scenario.controller, hand))
    state = station.GetOutputPort("fingers.state_measured")
    builder.Connect(state, frames.GetInputPort("finger_state"))
    builder.Connect(state, controller.GetInputPort("finger_state"))
    for i in (1, 2):
        builder.Connect(station.GetOutputPort(f"tactile_{i}.pose"), frames.GetInputPort(f"pose_{i}"))
    builder.Connect(frames.GetOutputPort("contact_frames"), controller.GetInputPort("contact_frames"))
    builder.Connect(controller.GetOutputPort("joint_torques"),
                    station.GetInputPort("fingers.torque_commanded"))
    systems = {"station": station, "controller": controller}
    logged = dict(CONTROLLER_LOGGED)
    if scenario.phases is not None:
        systems["phase_logic"] = add_grasp_phases(builder, scenario, station, controller,
                                                  frames.GetOutputPort("contact"))
        logged["phase"] = ("phase_logic", "phase")
    for name, (system, port) in logged.items():
        logger = LogVectorOutput(systems[system].GetOutputPort(port), builder,
                                 scenario.controller.control_period)
        logger.set_name(f"log.{name}")
    diagram = builder.Build()
    diagram.set_name("hardware_controller")
    return diagram


def start_from_status(diagram: Diagram, context, status: hand_status_t) -> None:
    """Before the first tick: the station's StatusMonitor starts from the hand's first status
    (validated by the caller), and a grasp's closing from its joint positions (the scenario's
    ``initial.q`` is where simulation puts the fingers; the hand may be elsewhere, and a position
    command that starts elsewhere jumps)."""
    monitor = diagram.GetSubsystemByName("station").GetSubsystemByName("status_monitor")
    monitor.start_from(monitor.GetMyMutableContextFromRoot(context), status.seq,
                       np.concatenate([status.position, status.velocity]), status.torque_measured)
    if diagram.HasSubsystemNamed("phase_logic"):
        logic = diagram.GetSubsystemByName("phase_logic")
        logic.set_start_position(logic.GetMyMutableContextFromRoot(context), status.position)
