"""The closed-loop diagram: a station, the controller side, loggers, optional Meshcat.

``make_station`` picks a station by kind; ``add_controller_side`` is the one builder of what runs
on the controller's computer (PinchController, the grasp-phase logic, their loggers), used here
and by the hardware controller (pinch_drake.hardware.controller) alike.
"""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import Meshcat, MeshcatVisualizer, MeshcatVisualizerParams, Role
from pydrake.multibody.meshcat import ContactVisualizer, ContactVisualizerParams
from pydrake.systems.framework import Context, Diagram, DiagramBuilder, OutputPort
from pydrake.systems.primitives import LogVectorOutput, Multiplexer, ZeroOrderHold

from pinch_drake.analysis.dissipation import DissipationMeter
from pinch_drake.control import PinchController
from pinch_drake.control.frame_error import ContactFrameError
from pinch_drake.control.grasp_phase import GraspPhaseLogic, TruthContactFlags
from pinch_drake.rig import Rig
from pinch_drake.scenario import ScenarioError
from pinch_drake.station import STATION_KINDS, Station
from pinch_drake.station.disturbance import add_force_pulses


def make_station(rig: Rig, kind: str, **hardware) -> Station:
    """The station of ``kind`` (STATION_KINDS) for the rig. ``hardware``: the hardware station's
    ``lcm`` (a DrakeLcm) and ``config`` (hardware.config.HardwareConfig)."""
    if kind == "sim":
        from pinch_drake.station.sim import make_sim_station

        return make_sim_station(rig)
    if kind == "reference":
        from pinch_drake.station.reference import make_reference_station

        return make_reference_station(rig)
    if kind == "hardware":
        from pinch_drake.hardware.station import make_hardware_station

        return make_hardware_station(rig, **hardware)
    raise ValueError(f"unknown station kind '{kind}' (available: {', '.join(STATION_KINDS)})")


@dc.dataclass(frozen=True)
class ClosedLoop:
    """A built diagram, the station inside it and the rig both were built from."""

    diagram: Diagram
    station: Station
    rig: Rig

    def set_initial_conditions(self, root_context: Context) -> np.ndarray:
        """The station's initial grasp (Station.set_initial_state); returns q = [q1; q2]."""
        return self.station.set_initial_state(root_context)


@dc.dataclass(frozen=True)
class ControllerSide:
    """What ``add_controller_side`` added: the controller, the torques as the station receives
    them, the phase logic (or None) and the controller side's signals to log (name -> port)."""

    controller: PinchController
    torques: OutputPort
    phase_logic: GraspPhaseLogic | None
    logged: dict


def add_controller_side(builder: DiagramBuilder, rig: Rig, station: Station, frames: OutputPort,
                        contact: OutputPort | None = None,
                        controller: PinchController | None = None) -> ControllerSide:
    """PinchController (eqs. control, psiall) on the station's ``fingers.state_measured`` and the
    contact ``frames`` [t_x1, t_y1, t_x2, t_y2], its torques to ``fingers.torque_commanded``
    (through a ZeroOrderHold at the control period on a simulated station, so that a plant
    stepping faster sees the 1 kHz command; the hardware station samples them itself).

    With ``scenario.phases``: GraspPhaseLogic on the contact flags ``contact`` [c1, c2] (default:
    the tactile estimators' flags with ``contact_frames: tactile``, else the station's ground
    truth through TruthContactFlags) drives ``fingers.mode``, ``fingers.position_commanded`` and
    the controller's ``enabled``. With ``scenario.reorient``: an ObjectOrientationController
    (control/orientation.py) drives the controller's ``grasp_line`` and ``rolling_setpoint``;
    with ``scenario.slip_adaptive``, a SlipAdaptiveForce (control/slip_adaptive.py) its ``f_d``.
    ``controller`` replaces the scenario's PinchController (tests
    use it to break eq. control)."""
    scenario, hand = rig.scenario, rig.hand
    controller = builder.AddNamedSystem(
        "controller", controller or PinchController(scenario.controller, hand))
    state = station.port("fingers.state_measured")
    builder.Connect(state, controller.GetInputPort("finger_state"))
    builder.Connect(frames, controller.GetInputPort("contact_frames"))
    torques = controller.GetOutputPort("joint_torques")
    logged = {"rolling_angles": controller.GetOutputPort("rolling_angles"), "joint_torques": torques}
    period = scenario.controller.control_period
    if station.kind != "hardware" and period > 0 and not np.isclose(period,
                                                                     scenario.plant.time_step):
        hold = builder.AddNamedSystem("torque_hold", ZeroOrderHold(period, torques.size()))
        builder.Connect(torques, hold.get_input_port())
        torques = hold.get_output_port()
    builder.Connect(torques, station.diagram.GetInputPort("fingers.torque_commanded"))
    logic = None
    if scenario.phases is not None:
        logic = _add_grasp_phases(builder, rig, station, controller, contact)
        logged["phase"] = logic.GetOutputPort("phase")
    if scenario.reorient is not None:
        logged.update(_add_orientation_controller(builder, rig, station, controller, frames))
    if scenario.slip_adaptive is not None:
        logged.update(_add_slip_adaptive_force(builder, rig, station, controller))
    return ControllerSide(controller, torques, logic, logged)


def _add_slip_adaptive_force(builder: DiagramBuilder, rig: Rig, station: Station,
                             controller: PinchController) -> dict:
    """TipDriftSlipDetector -> SlipAdaptiveForce -> the controller's f_d (scenario.slip_adaptive);
    returns its signals to log."""
    from pinch_drake.control.slip_adaptive import SlipAdaptiveForce, TipDriftSlipDetector

    detector = builder.AddNamedSystem("slip_detector", TipDriftSlipDetector(rig.hand))
    adaptive = builder.AddNamedSystem("slip_adaptive_force", SlipAdaptiveForce(
        rig.scenario.slip_adaptive, rig.scenario.controller.f_d))
    builder.Connect(station.port("fingers.state_measured"), detector.get_input_port())
    builder.Connect(detector.get_output_port(), adaptive.get_input_port())
    builder.Connect(adaptive.get_output_port(), controller.GetInputPort("f_d"))
    return {"slip_speed_estimate": detector.get_output_port(),
            "controller_command": controller.GetOutputPort("command")}


def _add_orientation_controller(builder: DiagramBuilder, rig: Rig, station: Station,
                                controller: PinchController, frames: OutputPort) -> dict:
    """ObjectOrientationController (scenario.reorient) on the finger state, feeding the
    controller's grasp_line and rolling_setpoint; returns its signals to log."""
    from pinch_drake.control.orientation import ObjectOrientationController

    outer = builder.AddNamedSystem("orientation_controller", ObjectOrientationController(
        rig.scenario.reorient, rig.hand))
    builder.Connect(station.port("fingers.state_measured"), outer.GetInputPort("finger_state"))
    builder.Connect(controller.GetOutputPort("rolling_angles"),
                    outer.GetInputPort("rolling_angles"))
    builder.Connect(frames, outer.GetInputPort("contact_frames"))
    for port in ("grasp_line", "rolling_setpoint"):
        builder.Connect(outer.GetOutputPort(port), controller.GetInputPort(port))
    return {"orientation_command": outer.GetOutputPort("command"),
            "controller_command": controller.GetOutputPort("command")}


def _add_grasp_phases(builder: DiagramBuilder, rig: Rig, station: Station,
                      controller: PinchController, contact: OutputPort | None) -> GraspPhaseLogic:
    scenario = rig.scenario
    if not station.diagram.HasInputPort("fingers.mode"):
        raise ScenarioError(f"{scenario.name}: phases: the {station.kind} station has no position "
                            f"mode (use the sim or hardware station)")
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
            builder.Connect(station.port(f"contact_truth.{name}"), flags.GetInputPort(name))
        contact = flags.get_output_port()
    builder.Connect(contact, logic.GetInputPort("contact"))
    builder.Connect(station.port("fingers.state_measured"), logic.GetInputPort("finger_state"))
    for port in ("mode", "position_commanded"):
        builder.Connect(logic.GetOutputPort(port),
                        station.diagram.GetInputPort(f"fingers.{port}"))
    builder.Connect(logic.GetOutputPort("grasping"), controller.GetInputPort("enabled"))
    return logic


def add_loggers(builder: DiagramBuilder, ports: dict, period: float) -> None:
    """A VectorLogSink ``log.<name>`` on each output port of ``ports`` (name -> port)."""
    for name, port in ports.items():
        LogVectorOutput(port, builder, period).set_name(f"log.{name}")


def build_closed_loop(rig: Rig, station_kind: str = "sim", meshcat: Meshcat | None = None,
                      log_period: float = 0.002, controller: PinchController | None = None,
                      meter: bool = False) -> ClosedLoop:
    """A simulated station (``sim`` or ``reference``) and the controller side, fed with contact
    frames from the station's ground truth or, with ``contact_frames: tactile``, from simulated
    tactile images through the estimators.

    Every signal is recorded by a VectorLogSink ``log.<name>``: the station's (Station.logged)
    and the controller side's (ControllerSide.logged); with ``controller.frame_error_deg`` or
    ``frame_noise_deg`` set, the frames pass through ContactFrameError (its noise seeded by
    ``scenario.seed``) and are logged as ``log.measured_frames``, as the tactile estimators' are;
    with ``meter``, a DissipationMeter is logged as ``log.energy``; with ``scenario.perturbation``,
    ForcePulses push on the fingers through the sim station's
    ``disturbance.applied_spatial_force`` and their total force is logged as ``log.disturbance``.
    """
    if station_kind not in ("sim", "reference"):
        raise ValueError(f"build_closed_loop simulates the sim or the reference station, not "
                         f"'{station_kind}'")
    scenario = rig.scenario
    builder = DiagramBuilder()
    station = make_station(rig, station_kind)
    builder.AddSystem(station.diagram)
    logged = {name: station.port(port) for name, port in station.logged.items()}
    frames = station.port("contact_truth.contact_frames")
    if scenario.contact_frames == "tactile":
        from pinch_drake.tactile.systems import add_tactile_contact_frames

        frames = add_tactile_contact_frames(builder, station, rig)
        logged["measured_frames"] = frames
        logged["tactile_estimate_held"] = builder.GetSubsystemByName(
            "tactile_estimate_held").get_output_port()
    c = scenario.controller
    if any(c.frame_error_deg) or any(c.frame_noise_deg):
        error = builder.AddNamedSystem("frame_error", ContactFrameError(
            c.frame_error_deg, c.frame_noise_deg, c.frame_noise_period, scenario.seed))
        builder.Connect(frames, error.get_input_port())
        frames = logged["measured_frames"] = error.get_output_port()
    side = add_controller_side(builder, rig, station, frames, controller=controller)
    logged.update(side.logged)
    if scenario.perturbation is not None and scenario.perturbation.pulses:
        logged["disturbance"] = add_force_pulses(builder, station, rig).GetOutputPort("force")
    if meter:
        energy = builder.AddNamedSystem("dissipation_meter", DissipationMeter(
            rig, station.plant,
            period=0.0 if station_kind == "reference" else scenario.plant.time_step))
        builder.Connect(side.torques, energy.GetInputPort("joint_torques"))
        for port, source in (("finger_state", "fingers.state_measured"),
                             ("contact_points", "contact_truth.contact_points"),
                             ("plant_state", "plant_state")):
            builder.Connect(station.port(source), energy.GetInputPort(port))
        logged["energy"] = energy.GetOutputPort("energy")
    add_loggers(builder, logged, log_period)
    if meshcat is not None:
        add_meshcat(builder, station, meshcat)
    diagram = builder.Build()
    diagram.set_name("closed_loop")
    return ClosedLoop(diagram, station, rig)


def add_meshcat(builder: DiagramBuilder, station: Station, meshcat: Meshcat) -> None:
    """Illustration geometry and contact-force arrows, with a camera that frames the grasp."""
    if not station.has_cheat("query_object"):
        raise ScenarioError(f"Meshcat: the {station.kind} station has no scene geometry to show "
                            f"(use the sim station)")
    MeshcatVisualizer.AddToBuilder(
        builder, station.port("query_object"), meshcat,
        MeshcatVisualizerParams(role=Role.kIllustration, prefix="scene"))
    ContactVisualizer.AddToBuilder(
        builder, station.port("contact_results"), station.port("query_object"),
        meshcat, ContactVisualizerParams(newtons_per_meter=100.0, prefix="contact_forces"))
    frame_camera(meshcat)


def frame_camera(meshcat: Meshcat) -> None:
    """Looks at the grasp from the front-right, close enough that the hand fills the view.

    The target is midway between the object (origin) and the finger bases (z = -0.085 m); at
    0.18 m from it the 0.2 m-wide hand spans about half of an 800 x 600 view
    (tests/test_meshcat.py checks this in a browser).
    """
    meshcat.SetCameraPose(camera_in_world=[0.075, -0.14, 0.05], target_in_world=[0.0, 0.0, -0.035])
