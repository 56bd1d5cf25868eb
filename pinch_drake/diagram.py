"""The closed-loop diagram: a station, the pinching controller, loggers, optional Meshcat."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, ZeroOrderHold

from pinch_drake.analysis.dissipation import DissipationMeter
from pinch_drake.control import PinchController
from pinch_drake.control.frame_error import ContactFrameError
from pinch_drake.control.grasp_phase import GraspPhaseLogic, TruthContactFlags
from pinch_drake.hand import scenario_hand
from pinch_drake.scenario import Scenario, ScenarioError
from pinch_drake.station import make_station
from pinch_drake.station.disturbance import add_force_pulses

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
                      log_period: float = 0.002, controller: PinchController | None = None,
                      meter: bool = False) -> Diagram:
    """Station + PinchController fed with contact frames (ground truth or tactile).

    Every signal in LOGGED is recorded by a VectorLogSink named ``log.<name>``; with
    ``controller.frame_error_deg`` or ``frame_noise_deg`` set, the frames pass through
    ContactFrameError (its noise seeded by ``scenario.seed``) and are logged as
    ``log.measured_frames``; with ``contact_frames: tactile`` the controller's frames come from
    the tactile estimators and are logged as ``log.measured_frames`` too; with ``meter``, a
    DissipationMeter is logged as ``log.energy``; with ``scenario.phases``, GraspPhaseLogic drives
    the station's mode and the controller's ``enabled`` and its ``phase`` is logged as ``log.phase``;
    with ``scenario.perturbation``, ForcePulses push on the fingers through the sim station's
    ``disturbance.applied_spatial_force`` and their total force is logged as ``log.disturbance``.
    ``controller`` replaces the scenario's PinchController (tests use it to break eq. control).
    """
    builder = DiagramBuilder()
    station = builder.AddSystem(make_station(scenario, station_kind))
    controller = builder.AddNamedSystem(
        "controller", controller or PinchController(scenario.controller, scenario_hand(scenario)))
    builder.Connect(station.GetOutputPort("fingers.state_measured"),
                    controller.GetInputPort("finger_state"))
    frames = station.GetOutputPort("contact_truth.contact_frames")
    logged = dict(LOGGED)
    if station.HasOutputPort("contact_truth.contact_normal_forces"):  # the sim station's
        logged["contact_normal_forces"] = ("station", "contact_truth.contact_normal_forces")
    systems = {"station": station, "controller": controller}
    if scenario.contact_frames == "tactile":
        from pinch_drake.tactile.systems import add_tactile_contact_frames

        frames = add_tactile_contact_frames(builder, station, scenario.tactile)
        systems["tactile"] = frames.get_system()
        logged["measured_frames"] = ("tactile", frames.get_name())
    c = scenario.controller
    if any(c.frame_error_deg) or any(c.frame_noise_deg):
        error = builder.AddNamedSystem("frame_error", ContactFrameError(
            c.frame_error_deg, c.frame_noise_deg, c.frame_noise_period, scenario.seed))
        builder.Connect(frames, error.get_input_port())
        frames = error.get_output_port()
        systems["frame_error"] = error
        logged["measured_frames"] = ("frame_error", "contact_frames")
    builder.Connect(frames, controller.GetInputPort("contact_frames"))
    if scenario.phases is not None:
        systems["phase_logic"] = add_grasp_phases(builder, scenario, station, controller)
        logged["phase"] = ("phase_logic", "phase")
    if scenario.perturbation is not None and scenario.perturbation.pulses:
        systems["force_pulses"] = add_force_pulses(builder, station, scenario)
        logged["disturbance"] = ("force_pulses", "force")
    torques = controller.GetOutputPort("joint_torques")
    period = scenario.controller.control_period
    if period > 0 and not np.isclose(period, scenario.plant.time_step):
        hold = builder.AddNamedSystem(
            "torque_hold", ZeroOrderHold(period, torques.size()))
        builder.Connect(torques, hold.get_input_port())
        torques = hold.get_output_port()
    builder.Connect(torques, station.GetInputPort("fingers.torque_commanded"))
    if meter:
        energy = builder.AddNamedSystem("dissipation_meter", DissipationMeter(
            scenario, period=0.0 if station_kind == "reference" else scenario.plant.time_step))
        builder.Connect(torques, energy.GetInputPort("joint_torques"))
        for port, source in (("finger_state", "fingers.state_measured"),
                             ("contact_points", "contact_truth.contact_points"),
                             ("plant_state", "plant_state")):
            builder.Connect(station.GetOutputPort(source), energy.GetInputPort(port))
        systems["dissipation_meter"] = energy
        logged["energy"] = ("dissipation_meter", "energy")

    for name, (system, port) in logged.items():
        logger = LogVectorOutput(systems[system].GetOutputPort(port), builder, log_period)
        logger.set_name(f"log.{name}")

    if meshcat is not None:
        add_meshcat(builder, station, meshcat)
    diagram = builder.Build()
    diagram.set_name("closed_loop")
    return diagram


def add_grasp_phases(builder: DiagramBuilder, scenario: Scenario, station,
                     controller, contact=None) -> GraspPhaseLogic:
    """GraspPhaseLogic between the contact flags and the station's mode inputs and the
    controller's ``enabled``. ``contact``: the flags' output port [c1, c2]; by default the tactile
    estimators' ``contact`` outputs, or the station's ground truth through TruthContactFlags (the
    hardware controller passes those of the tactile poses on the wire)."""
    if not station.HasInputPort("fingers.mode"):
        raise ScenarioError(f"{scenario.name}: phases: this station has no position mode (use "
                            f"the sim or hardware station)")
    logic = builder.AddNamedSystem("phase_logic", GraspPhaseLogic(
        scenario.phases, scenario.controller.control_period, scenario.initial.q))
    if contact is None and scenario.contact_frames == "tactile":
        flags = builder.AddNamedSystem("contact_flags", Multiplexer(2))
        for i in range(2):
            builder.Connect(builder.GetSubsystemByName(f"tactile_estimator{i + 1}")
                            .GetOutputPort("contact"), flags.get_input_port(i))
        contact = flags.get_output_port()
    elif contact is None:
        flags = builder.AddNamedSystem("contact_flags", TruthContactFlags())
        for name in ("signed_distance", "contact_forces"):
            builder.Connect(station.GetOutputPort(f"contact_truth.{name}"),
                            flags.GetInputPort(name))
        contact = flags.get_output_port()
    builder.Connect(contact, logic.GetInputPort("contact"))
    builder.Connect(station.GetOutputPort("fingers.state_measured"),
                    logic.GetInputPort("finger_state"))
    for port in ("mode", "position_commanded"):
        builder.Connect(logic.GetOutputPort(port), station.GetInputPort(f"fingers.{port}"))
    builder.Connect(logic.GetOutputPort("grasping"), controller.GetInputPort("enabled"))
    return logic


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
