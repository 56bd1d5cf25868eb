"""The closed-loop diagram: a station, the pinching controller, loggers, optional Meshcat."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, ZeroOrderHold

from pinch_drake.control import PinchController
from pinch_drake.scenario import Scenario
from pinch_drake.station import make_station

# Logged signals: logger name -> (subsystem, output port).
LOGGED = {
    "plant_state": ("station", "plant_state"),
    "finger_state": ("station", "fingers.state_measured"),
    "contact_forces": ("station", "contact_truth.contact_forces"),
    "contact_points": ("station", "contact_truth.contact_points"),
    "contact_frames": ("station", "contact_truth.contact_frames"),
    "signed_distance": ("station", "contact_truth.signed_distance"),
    "rolling_angles": ("controller", "rolling_angles"),
    "joint_torques": ("controller", "joint_torques"),
}


def build_closed_loop(scenario: Scenario, station_kind: str = "sim", meshcat: Meshcat | None = None,
                      log_period: float = 0.002) -> Diagram:
    """Station + PinchController fed with the station's ground-truth contact frames.

    Every signal in LOGGED is recorded by a VectorLogSink named ``log.<name>``.
    """
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, station_kind))
    controller = builder.AddNamedSystem("controller", PinchController(scenario.controller))
    builder.Connect(station.GetOutputPort("fingers.state_measured"),
                    controller.GetInputPort("finger_state"))
    builder.Connect(station.GetOutputPort("contact_truth.contact_frames"),
                    controller.GetInputPort("contact_frames"))
    torques = controller.GetOutputPort("joint_torques")
    if not np.isclose(scenario.controller.control_period, scenario.plant.time_step):
        hold = builder.AddNamedSystem(
            "torque_hold", ZeroOrderHold(scenario.controller.control_period, torques.size()))
        builder.Connect(torques, hold.get_input_port())
        torques = hold.get_output_port()
    builder.Connect(torques, station.GetInputPort("fingers.torque_commanded"))

    systems = {"station": station, "controller": controller}
    for name, (system, port) in LOGGED.items():
        logger = LogVectorOutput(systems[system].GetOutputPort(port), builder, log_period)
        logger.set_name(f"log.{name}")

    if meshcat is not None:
        add_meshcat(builder, station, meshcat)
    diagram = builder.Build()
    diagram.set_name("closed_loop")
    return diagram


def add_meshcat(builder: DiagramBuilder, station, meshcat: Meshcat) -> None:
    """Illustration geometry and contact-force arrows, with a camera that frames the grasp."""
    MeshcatVisualizer.AddToBuilder(
        builder, station.GetOutputPort("query_object"), meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, prefix="scene"))
    ContactVisualizer.AddToBuilder(
        builder, station.GetOutputPort("contact_results"), station.GetOutputPort("query_object"),
        meshcat, ContactVisualizerParams(newtons_per_meter=100.0, prefix="contact_forces"))
    frame_camera(meshcat)


def frame_camera(meshcat: Meshcat) -> None:
    """Looks at the grasp from the front-right, close enough that the hand fills the view.

    The target is midway between the object (origin) and the finger bases (z = -0.085 m); at
    0.18 m from it the 0.2 m-wide hand spans about half of an 800 x 600 view
    (tests/test_meshcat.py checks this in a browser).
    """
    meshcat.SetCameraPose(camera_in_world=[0.075, -0.14, 0.05], target_in_world=[0.0, 0.0, -0.035])
