"""Station 1: the fingers and the object in a MultibodyPlant with compliant contact (point contact
by default, hydroelastic selectable: ``plant.contact_model``)."""

from __future__ import annotations

import numpy as np
from pydrake.geometry import (AddCompliantHydroelasticProperties, AddContactMaterial,
                              AddRigidHydroelasticProperties, ProximityProperties, RoleAssign)
from pydrake.math import RigidTransform, RollPitchYaw
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import (AddMultibodyPlant, CoulombFriction,
                                     ExternallyAppliedSpatialForceMultiplexer)
from pydrake.multibody.tree import SpatialInertia
from pydrake.systems.framework import Diagram, DiagramBuilder
from pydrake.systems.primitives import MatrixGain, ZeroOrderHold

from pinch_drake.hand import Hand, add_fingers, finger_actuation_selector, finger_state_selector
from pinch_drake.initial import solve_finger_ik, tip_targets_in_contact
from pinch_drake.rig import Rig
from pinch_drake.scenario import ContactConfig, Scenario, ScenarioError, object_model_file
from pinch_drake.station import Station, cheat_ports
from pinch_drake.station.contact_truth import ContactTruth
from pinch_drake.station.joint_mode import JointModeDriver
from pinch_drake.station.spin_friction import SpinFriction

GRAVITY = np.array([0.0, 0.0, -9.81])
RIGID_POINT_STIFFNESS = 1e8  # N/m, the rigid object's side of a point contact
SPIN_FRICTION_PERIOD = 0.001  # s


def object_pose(scenario: Scenario) -> RigidTransform:
    """The object's initial pose in the hand frame, from ``object.position`` and ``rpy_deg``."""
    rpy = RollPitchYaw(np.radians(scenario.object.rpy_deg))
    return RigidTransform(rpy, scenario.object.position)


def _contact_properties(contact: ContactConfig, point_stiffness: float, modulus: float | None,
                        dissipation: float) -> ProximityProperties:
    """Point-contact and hydroelastic properties: compliant with ``modulus`` [Pa], else rigid."""
    props = ProximityProperties()
    friction = CoulombFriction(contact.friction, contact.friction)
    AddContactMaterial(dissipation=dissipation, point_stiffness=point_stiffness,
                       friction=friction, properties=props)
    props.AddProperty("material", "relaxation_time", contact.relaxation_time)
    if modulus is None:
        AddRigidHydroelasticProperties(contact.resolution_hint, props)
    else:
        AddCompliantHydroelasticProperties(contact.resolution_hint, modulus, props)
    return props


def _object_contact_properties(scenario: Scenario) -> ProximityProperties:
    """Rigid, or as compliant as ``object.point_stiffness`` / ``hydroelastic_modulus`` say."""
    o, contact = scenario.object, scenario.contact
    return _contact_properties(
        contact, RIGID_POINT_STIFFNESS if o.point_stiffness is None else o.point_stiffness,
        o.hydroelastic_modulus, contact.dissipation if o.dissipation is None else o.dissipation)


def _add_payload(plant, object_body, mass: float) -> None:
    """Makes the object a denser copy of itself weighing ``mass`` [kg] (``object.mass``): a body
    welded to it carrying the extra mass, with the same centre of mass and unit inertia."""
    M = object_body.default_spatial_inertia()
    extra = mass - M.get_mass()  # >= 0: checked by scenario_object_model
    if extra > 0:
        payload = plant.AddRigidBody("payload", object_body.model_instance(), SpatialInertia(
            extra, M.get_com(), M.get_unit_inertia()))
        plant.WeldFrames(object_body.body_frame(), payload.body_frame())


def _set_collision_properties(plant, scene_graph, body, props) -> list:
    geometries = plant.GetCollisionGeometriesForBody(body)
    for geometry in geometries:
        scene_graph.AssignRole(plant.get_source_id(), geometry, props, RoleAssign.kReplace)
    return geometries


def _check_spin_friction_is_stable(scenario: Scenario, object_body) -> None:
    """K_s is applied explicitly every SPIN_FRICTION_PERIOD h: K_s h / I must stay below 2."""
    inertia = object_body.default_rotational_inertia().CopyToFullMatrix3()
    limit = 2.0 * np.linalg.eigvalsh(inertia).min() / SPIN_FRICTION_PERIOD
    if scenario.contact.spin_friction >= limit:
        raise ScenarioError(
            f"contact.spin_friction: {scenario.contact.spin_friction:g} N m s is unstable for the "
            f"{scenario.object.shape} (applied every {SPIN_FRICTION_PERIOD:g} s; must be < "
            f"{limit:.2g})")


def add_hand_and_object(builder: DiagramBuilder, scenario: Scenario, hand: Hand):
    """Adds the plant with ``hand`` (soft tips; spare fingers welded) and the scenario's object
    (rigid unless ``object`` says otherwise, see ObjectConfig); returns handles, ``fingers`` being
    the two pinching fingers' instances."""
    plant, scene_graph = AddMultibodyPlant(scenario.plant, builder)
    plant.set_name("plant")
    fingers = add_fingers(plant, hand)
    shape = scenario.object.shape
    (obj,) = Parser(plant).AddModels(str(object_model_file(shape)))
    plant.mutable_gravity_field().set_gravity_vector(GRAVITY if scenario.gravity else np.zeros(3))
    contact = scenario.contact
    tip_props = _contact_properties(contact, contact.point_stiffness, contact.tip_modulus,
                                    contact.dissipation)
    tips = [_set_collision_properties(plant, scene_graph, plant.GetBodyByName(hand.tip_body, f),
                                      tip_props)[0] for f in fingers]
    for name in set(hand.fingers) - set(hand.pinching):  # spare tips: soft too, if ever touched
        _set_collision_properties(plant, scene_graph, plant.GetBodyByName(
            hand.tip_body, plant.GetModelInstanceByName(name)), tip_props)
    object_body = plant.GetBodyByName("object", obj)
    (object_geometry,) = _set_collision_properties(
        plant, scene_graph, object_body, _object_contact_properties(scenario))
    if scenario.object.mass is not None:
        _add_payload(plant, object_body, scenario.object.mass)
    if not scenario.gravity_on_fingers:
        for finger in fingers:
            plant.set_gravity_enabled(finger, False)
    plant.Finalize()
    plant.SetDefaultFloatingBaseBodyPose(object_body, object_pose(scenario))
    _check_spin_friction_is_stable(scenario, object_body)
    return plant, scene_graph, fingers, obj, tips, object_geometry


def analysis_plant(rig: Rig):
    """A stand-alone copy of the sim station's plant (and its finger instances), for a station
    that has none (the reference station's ``plant_state`` layout)."""
    plant, _, fingers, *_ = add_hand_and_object(DiagramBuilder(), rig.scenario, rig.hand)
    return plant, fingers


# Logged in every run: logger name -> exported port.
LOGGED = {
    "plant_state": "plant_state",
    "finger_state": "fingers.state_measured",
    "contact_forces": "contact_truth.contact_forces",
    "contact_points": "contact_truth.contact_points",
    "contact_frames": "contact_truth.contact_frames",
    "signed_distance": "contact_truth.signed_distance",
    "contact_normal_forces": "contact_truth.contact_normal_forces",
}


def make_sim_station(rig: Rig) -> Station:
    """The sim station: exported ports ``fingers.*`` (shared with every station) and cheat ports.

    ``fingers.state_measured`` [q1; q2; v1; v2], ``fingers.torque_commanded`` [u1; u2] (input),
    ``fingers.torque_measured``; with ``scenario.phases``, also the inputs ``fingers.mode`` and
    ``fingers.position_commanded`` (control.modes, JointModeDriver); cheats:
    ``contact_truth.contact_frames``, ``.contact_forces``, ``.contact_points``,
    ``.signed_distance``, ``.contact_normal_forces``, ``plant_state``, ``contact_results``,
    ``query_object``, and, for a scenario with ``perturbation.pulses``, the input
    ``disturbance.applied_spatial_force`` (external forces on any body, e.g.
    station.disturbance.ForcePulses). Raises ScenarioError if the object is not one convex body
    (its mesh would otherwise be replaced by its convex hull without a word).

    No Python system runs at the plant's rate: the plant's inputs come from C++ systems (gains,
    Drake's force multiplexer) and from holds the Python systems update at 1 kHz (the Python
    force sum that stood in the multiplexer's place ran on every 0.1 ms step).
    """
    scenario, hand = rig.scenario, rig.hand
    rig.object_model  # noqa: B018 (raises ScenarioError unless the object is one convex body)
    builder = DiagramBuilder()
    plant, scene_graph, fingers, _, tips, object_geometry = add_hand_and_object(
        builder, scenario, hand)

    state = builder.AddNamedSystem("finger_state_selector",
                                   MatrixGain(finger_state_selector(plant, fingers)))
    builder.Connect(plant.get_state_output_port(), state.get_input_port())
    builder.ExportOutput(state.get_output_port(), "fingers.state_measured")

    B = finger_actuation_selector(plant, fingers)
    torque_in = builder.AddNamedSystem("finger_torque_selector", MatrixGain(B))
    builder.Connect(torque_in.get_output_port(), plant.get_actuation_input_port())
    if scenario.phases is None:
        builder.ExportInput(torque_in.get_input_port(), "fingers.torque_commanded")
    else:
        driver = builder.AddNamedSystem("joint_mode_driver", JointModeDriver(
            B.shape[1], scenario.phases.position_kp, scenario.phases.position_kd))
        builder.Connect(driver.get_output_port(), torque_in.get_input_port())
        builder.Connect(state.get_output_port(), driver.GetInputPort("state"))
        for port in ("torque_commanded", "mode", "position_commanded"):
            builder.ExportInput(driver.GetInputPort(port), f"fingers.{port}")
    torque_out = builder.AddNamedSystem("finger_torque_measured", MatrixGain(B.T))
    builder.Connect(plant.get_net_actuation_output_port(), torque_out.get_input_port())
    builder.ExportOutput(torque_out.get_output_port(), "fingers.torque_measured")

    truth = builder.AddNamedSystem("contact_truth", ContactTruth(tips, object_geometry,
                                                                 hand.finger_y))
    builder.Connect(scene_graph.get_query_output_port(), truth.GetInputPort("query_object"))
    builder.Connect(plant.get_contact_results_output_port(), truth.GetInputPort("contact_results"))
    sources = []  # what pushes on the plant's bodies: spin friction, the scenario's pulses
    if scenario.contact.spin_friction > 0:
        # Applied explicitly and held for SPIN_FRICTION_PERIOD, so the Python system runs at 1 kHz
        # however small the plant step.
        spin = builder.AddNamedSystem("spin_friction", SpinFriction(
            plant, [plant.GetBodyByName(hand.tip_body, f) for f in fingers],
            plant.GetBodyByName("object"), scenario.contact.spin_friction))
        builder.Connect(plant.get_body_spatial_velocities_output_port(),
                        spin.GetInputPort("body_spatial_velocities"))
        for name in ("contact_points", "signed_distance"):
            builder.Connect(truth.GetOutputPort(name), spin.GetInputPort(name))
        hold = builder.AddNamedSystem("spin_friction_hold", ZeroOrderHold(
            SPIN_FRICTION_PERIOD, spin.GetOutputPort("spatial_forces").Allocate()))
        builder.Connect(spin.GetOutputPort("spatial_forces"), hold.get_input_port())
        sources.append(hold.get_output_port())
    if scenario.perturbation is not None and scenario.perturbation.pulses:
        sources.append("disturbance.applied_spatial_force")
    _connect_applied_forces(builder, plant, sources)
    for name in ("contact_frames", "contact_forces", "contact_points", "signed_distance",
                 "contact_normal_forces"):
        builder.ExportOutput(truth.GetOutputPort(name), f"contact_truth.{name}")
    builder.ExportOutput(plant.get_state_output_port(), "plant_state")
    builder.ExportOutput(plant.get_contact_results_output_port(), "contact_results")
    builder.ExportOutput(scene_graph.get_query_output_port(), "query_object")
    diagram = builder.Build()
    diagram.set_name("station")
    return Station("sim", diagram, cheat_ports(diagram), dict(LOGGED), plant,
                   lambda context: _set_initial_state(diagram, context, rig))


def _connect_applied_forces(builder: DiagramBuilder, plant, sources: list) -> None:
    """Feeds the plant's applied-spatial-force input from ``sources``: output ports, or names of
    station inputs to export; through Drake's multiplexer when there are several."""
    ports = []
    if len(sources) > 1:
        mux = builder.AddNamedSystem("applied_forces",
                                     ExternallyAppliedSpatialForceMultiplexer(len(sources)))
        ports = [mux.get_input_port(i) for i in range(len(sources))]
        builder.Connect(mux.get_output_port(), plant.get_applied_spatial_force_input_port())
    elif sources:
        ports = [plant.get_applied_spatial_force_input_port()]
    for source, port in zip(sources, ports):
        if isinstance(source, str):
            builder.ExportInput(port, source)
        else:
            builder.Connect(source, port)


def _set_initial_state(station: Diagram, context, rig: Rig) -> np.ndarray:
    """Puts the fingers (in the station's ``context``) at ``initial.q``, or solved by IK for the
    tip targets moved onto the object (initial.tip_targets_in_contact); returns q = [q1; q2]."""
    scenario, hand = rig.scenario, rig.hand
    plant = station.GetSubsystemByName("plant")
    if scenario.initial.q is not None:
        q = np.asarray(scenario.initial.q, dtype=float)
    else:
        query = station.GetOutputPort("query_object").Eval(context)
        (object_geometry,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("object"))
        targets = tip_targets_in_contact(scenario, query, object_geometry, hand.tip_radius)
        q = solve_finger_ik(hand.kinematics.plant, hand.kinematics.tip_frames, targets, hand)
    plant_context = station.GetMutableSubsystemContext(plant, context)
    n = hand.joints_per_finger
    for k, name in enumerate(hand.pinching):
        plant.SetPositions(plant_context, plant.GetModelInstanceByName(name), q[k * n:(k + 1) * n])
    return q
