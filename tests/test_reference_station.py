"""The reference station: the paper's rigid rolling model (eqs. cons, sys1, sys2) in closed loop."""

import math
import time

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput

from pinch_drake.analysis.dissipation import DissipationMeter
from pinch_drake.analysis.equilibrium import equilibrium_series, tip_positions
from pinch_drake.control import PinchController
from pinch_drake.diagram import build_closed_loop, make_station
from pinch_drake.resources import model_path
from pinch_drake.rig import resolve
from pinch_drake.scenario import ScenarioError, load_scenario
from pinch_drake.hand import make_hand
from pinch_drake.convex import (Box, ConvexPolytope, Ellipsoid, ImplicitConvexShape,
                                        Sphere)
from pinch_drake.object_model import load_object_model
from pinch_drake.station.reference import quaternion_to_rotation

# The station's signals (less the sim plant's state), the controller's and the reference
# station's own.
STATION_LOGGED = ("finger_state", "contact_forces", "contact_points", "contact_frames",
                  "signed_distance")
HAND = make_hand("sim_finger")
ACCURACY = 1e-6
LOG_PERIOD = 5e-4


def run_closed_loop(name: str, duration: float):
    """Reference station + PinchController on the station's contact frames (no torque hold), with
    the station's own cheat outputs logged too."""
    scenario = load_scenario(name)
    rig = resolve(scenario)
    builder = DiagramBuilder()
    station = make_station(rig, "reference")
    builder.AddSystem(station.diagram)
    controller = builder.AddNamedSystem("controller", PinchController(scenario.controller,
                                                                      rig.hand))
    builder.Connect(station.port("fingers.state_measured"),
                    controller.GetInputPort("finger_state"))
    builder.Connect(station.port("contact_truth.contact_frames"),
                    controller.GetInputPort("contact_frames"))
    builder.Connect(controller.GetOutputPort("joint_torques"),
                    station.diagram.GetInputPort("fingers.torque_commanded"))
    meter = builder.AddNamedSystem("energy_meter", DissipationMeter(rig, station.plant, 0.0))
    for port, source in (("joint_torques", controller.GetOutputPort("joint_torques")),
                         ("finger_state", station.port("fingers.state_measured")),
                         ("plant_state", station.port("plant_state")),
                         ("contact_points", station.port("contact_truth.contact_points"))):
        builder.Connect(source, meter.GetInputPort(port))
    ports = {name: station.port(station.logged[name]) for name in STATION_LOGGED}
    ports.update({"rolling_angles": controller.GetOutputPort("rolling_angles"),
                  "joint_torques": controller.GetOutputPort("joint_torques"),
                  "multipliers": station.port("multipliers"),
                  "object_state": station.port("object_state"),
                  "energy": meter.GetOutputPort("energy")})
    loggers = {name: LogVectorOutput(port, builder, LOG_PERIOD) for name, port in ports.items()}
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.get_mutable_integrator().set_target_accuracy(ACCURACY)
    station.set_initial_state(simulator.get_mutable_context())
    start = time.perf_counter()
    simulator.AdvanceTo(duration)
    wall = time.perf_counter() - start
    context = simulator.get_context()
    log = {name: logger.FindLog(context).data().copy() for name, logger in loggers.items()}
    log["t"] = loggers["finger_state"].FindLog(context).sample_times().copy()
    return scenario, station.diagram, log, wall


@pytest.fixture(scope="module")
def cube_run():
    return run_closed_loop("sim_cube", 1.0)


def test_constraint_drift_stays_below_a_micrometre(cube_run):
    _, _, log, wall = cube_run
    print(f"cube: real-time factor {1.0 / wall:.2f}, max |d| "
          f"{np.abs(log['signed_distance']).max():.2e} m")
    assert np.abs(log["signed_distance"]).max() < 1e-6


def test_grasp_force_approaches_f_d(cube_run):
    """Condition 2: within 1 s the contact forces are within a few % of f_d (like the sim)."""
    scenario, _, log, _ = cube_run
    eq = equilibrium_series(log, scenario.controller.f_d, HAND)
    print(f"cube: force error at 1 s {eq.force_error_rel[-1]:.2%}")
    assert eq.force_error_rel[-1] < 0.03
    assert eq.force_error_rel[-1] < 0.5 * eq.force_error_rel[0]
    # Along t1t2: tip 1 pushes the object along +t1t2, tip 2 along -t1t2.
    p_t = tip_positions(log["finger_state"][:, -1:], HAND)[:, 0]
    t1t2 = (p_t[3:] - p_t[:3]) / np.linalg.norm(p_t[3:] - p_t[:3])
    f1, f2 = log["contact_forces"][:3, -1], log["contact_forces"][3:, -1]
    along = np.array([f1 @ t1t2, -(f2 @ t1t2)])
    across = np.degrees(np.arccos(along / np.array([np.linalg.norm(f1), np.linalg.norm(f2)])))
    print(f"cube: forces along t1t2 at 1 s {along.round(4)} N, {across.round(3)} deg off it")
    assert np.all(np.abs(along - scenario.controller.f_d) < 0.03 * scenario.controller.f_d)
    assert np.all(across < 1.0)
    # The multipliers are the same forces: f_i along n_zi.
    f, lam = log["contact_forces"], log["multipliers"]
    n1 = np.cross(log["contact_frames"][0:3].T, log["contact_frames"][3:6].T).T
    assert np.allclose(np.sum(f[:3] * n1, axis=0), lam[0], atol=1e-9)


def test_agrees_with_the_sim_station(cube_run, cube_3s):
    """The compliant sim station is close to the rigid model: after 1 s the grasp forces agree
    within 0.2 % and the angle between t1t2 and c1c2 within 0.1 deg."""
    scenario, _, log, _ = cube_run
    upto = cube_3s.t <= log["t"][-1] + 1e-9
    sim = {name: signal[:, upto] for name, signal in cube_3s.signals.items()}
    assert cube_3s.t[upto][-1] == pytest.approx(1.0)
    ref, comp = (equilibrium_series(s, scenario.controller.f_d, HAND) for s in (log, sim))
    assert np.allclose(ref.grasp_force[:, -1], comp.grasp_force[:, -1], rtol=2e-3)
    assert abs(ref.parallel_angle_deg[-1] - comp.parallel_angle_deg[-1]) < 0.1


def _kinetic_energy(station, log):
    """1/2 x'^T M_s x' (fingers with rotor inertia, and the object) along the log."""
    dynamics = station.GetSubsystemByName("reference_dynamics")
    plant = dynamics.plant
    context = plant.CreateDefaultContext()
    x, obj = log["finger_state"], log["object_state"]
    out = np.empty(x.shape[1])
    for k in range(x.shape[1]):
        plant.SetPositionsAndVelocities(context, x[:, k])
        v = x[HAND.num_joints:, k]
        R = quaternion_to_rotation(obj[3:7, k])
        w_o, v_o = obj[7:10, k], obj[10:13, k]
        out[k] = 0.5 * (v @ plant.CalcMassMatrix(context) @ v + dynamics.object.mass * v_o @ v_o
                        + w_o @ R @ dynamics.object.inertia @ R.T @ w_o)
    return out


def test_energy_balance(cube_run):
    """The station is lossless but for spin friction: KE(t) - KE(0) = int (u.v - W_spin). The
    appendix's storage function V satisfies V(t) - V(0) + int W = 0, W = K_v q'^2 + W_spin, up to
    the controller's forward-Euler rolling angles (1 ms)."""
    scenario, station, log, _ = cube_run
    kinetic = _kinetic_energy(station, log)
    p_t = tip_positions(log["finger_state"], HAND)
    distance = np.linalg.norm(p_t[3:] - p_t[:3], axis=0)
    work_in, spin_loss, joint_loss = log["energy"]
    station_residual = np.abs(kinetic - kinetic[0] - work_in + spin_loss).max() / kinetic.max()
    c = scenario.controller
    phi1, phi2, psi1, psi2 = log["rolling_angles"]
    V = kinetic + c.f_d * distance + c.r * c.f_d * (2 - np.cos(phi2 - phi1) - np.cos(psi1 - psi2))
    dissipated = joint_loss + spin_loss
    storage_residual = np.abs(V - V[0] + dissipated).max() / dissipated[-1]
    print(f"cube: station energy residual {station_residual:.2e} (of max KE {kinetic.max():.3e} "
          f"J), storage residual {storage_residual:.2e} (of int W = {dissipated[-1]:.3e} J)")
    assert station_residual < 1e-5
    assert storage_residual < 5e-3


@pytest.mark.slow
@pytest.mark.parametrize("name", ["sim_trapezoid", "sim_sphere"])
def test_other_objects_stay_on_the_manifold(name):
    scenario, _, log, _ = run_closed_loop(name, 0.2)
    assert np.abs(log["signed_distance"]).max() < 1e-6
    assert np.all(np.linalg.norm(log["contact_forces"][:3], axis=0) > 0.5)


def test_the_closed_loop_diagram_runs_on_the_reference_station():
    """pinch_drake.diagram's closed loop (torque hold, loggers) takes the station as it is; its
    plant_state has the sim plant's layout."""
    scenario = load_scenario("sim_cube")
    loop = build_closed_loop(resolve(scenario), station_kind="reference")
    diagram = loop.diagram
    simulator = Simulator(diagram)
    context = simulator.get_mutable_context()
    loop.set_initial_conditions(context)
    station, plant = loop.station.diagram, loop.station.plant
    plant_context = plant.CreateDefaultContext()
    station_context = station.GetMyContextFromRoot(context)
    plant.SetPositionsAndVelocities(
        plant_context, station.GetOutputPort("plant_state").Eval(station_context))
    X = plant.GetBodyByName("object").EvalPoseInWorld(plant_context)
    assert np.allclose(X.translation(), scenario.object.position)
    simulator.AdvanceTo(0.05)
    log = diagram.GetSubsystemByName("log.signed_distance").FindLog(simulator.get_context())
    assert np.abs(log.data()).max() < 1e-6


def test_initial_state_off_the_manifold_is_rejected():
    scenario = load_scenario("sim_cube")
    scenario.initial.q = [0.0, 0.0, 0.9, 0.65] * 2
    station = make_station(resolve(scenario), "reference")
    with pytest.raises(ScenarioError, match="from the object's surface"):
        station.set_initial_state(station.diagram.CreateDefaultContext())


def test_ports_match_the_sim_station():
    scenario = load_scenario("sim_cube")
    rig = resolve(scenario)
    reference, sim = (make_station(rig, kind).diagram for kind in ("reference", "sim"))
    for port in ("fingers.state_measured", "fingers.torque_measured",
                 "contact_truth.contact_frames", "contact_truth.contact_forces",
                 "contact_truth.contact_points", "contact_truth.signed_distance"):
        assert reference.GetOutputPort(port).size() == sim.GetOutputPort(port).size()
    assert reference.GetInputPort("fingers.torque_commanded").size() == 8
    assert reference.GetOutputPort("multipliers").size() == 6
    assert reference.GetOutputPort("object_state").size() == 13


# Kinematics of each shape against known answers.

def _check(shape, p, c, n, d):
    c_got, n_got, d_got = shape.closest(np.asarray(p, dtype=float))
    assert np.allclose(c_got, c, atol=1e-10)
    assert np.allclose(n_got, n, atol=1e-9)
    assert d_got == pytest.approx(d, abs=1e-10)


def test_box_closest_points():
    box = Box([0.024, 0.024, 0.024])
    _check(box, [-0.04, 0.01, 0.0], [-0.024, 0.01, 0.0], [-1, 0, 0], 0.016)
    s = 1 / math.sqrt(2)
    _check(box, [0.034, 0.0, 0.034], [0.024, 0.0, 0.024], [s, 0, s], 0.01 * math.sqrt(2))
    _check(box, [0.0, 0.02, 0.001], [0.0, 0.024, 0.001], [0, 1, 0], -0.004)


def test_sphere_closest_points():
    _check(Sphere(0.024), [0.0, 0.03, 0.04], [0.0, 0.0144, 0.0192], [0, 0.6, 0.8], 0.026)


def test_polytope_matches_the_box_and_the_trapezoid_faces():
    corners = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.024
    cube, box = ConvexPolytope(corners), Box([0.024] * 3)
    rng = np.random.default_rng(0)
    for p in rng.uniform(-0.06, 0.06, (50, 3)):
        for a, b in zip(cube.closest(p), box.closest(p)):
            assert np.allclose(a, b, atol=1e-12)
    prism = ConvexPolytope.from_obj(model_path("sdf/trapezoid_prism.obj"))
    # The -x face, through OBJ vertices 1 and 4, is 30 deg from the vertical.
    v1, v4 = np.array([-0.0373268, 0.0, -0.0206179]), np.array([-0.0096140, 0.0, 0.0273821])
    edge = (v4 - v1) / np.linalg.norm(v4 - v1)
    n = np.array([-edge[2], 0.0, edge[0]])
    assert math.degrees(math.acos(edge[2])) == pytest.approx(30.0, abs=1e-4)
    on_face = v1 + 0.02 * edge
    _check(prism, on_face + 0.015 * n, on_face, n, 0.015)


def test_ellipsoid_closest_point_is_normal_and_on_the_surface():
    a = np.array([0.03, 0.02, 0.01])
    ellipsoid = Ellipsoid(a)
    c = np.array([0.03 * math.cos(0.4), 0.02 * math.sin(0.4), 0.0])
    n = c / a**2
    n /= np.linalg.norm(n)
    _check(ellipsoid, c + 0.015 * n, c, n, 0.015)
    _check(Ellipsoid([0.024] * 3), [0.0, 0.03, 0.04], [0.0, 0.0144, 0.0192], [0, 0.6, 0.8], 0.026)
    # Inside, against a dense sampling of the surface.
    u, w = np.meshgrid(np.linspace(0, 2 * np.pi, 1000), np.linspace(0, np.pi, 500))
    surface = np.stack([a[0] * np.cos(u) * np.sin(w), a[1] * np.sin(u) * np.sin(w),
                        a[2] * np.cos(w)], axis=-1).reshape(-1, 3)
    for p in ([0.01, 0.005, 0.001], [0.02, -0.01, -0.002], [0.0, 0.0, 0.0]):
        _, _, d = ellipsoid.closest(np.array(p))
        nearest = np.linalg.norm(surface - p, axis=1).min()
        assert -d == pytest.approx(nearest, abs=2e-5) and -d <= nearest + 1e-12


def test_degenerate_and_non_convex_shapes_are_rejected():
    flat = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]], dtype=float)
    with pytest.raises(ValueError, match="degenerate"):
        ConvexPolytope(flat)
    # An L-shaped prism: the inner corner's faces are inside the hull.
    L = [[0, 0], [2, 0], [2, 1], [1, 1], [1, 2], [0, 2]]
    vertices = [[x, y, z] for z in (0, 1) for x, y in L]
    faces = [[0, 1, 2, 3, 4, 5], [6, 7, 8, 9, 10, 11]] + [[k, (k + 1) % 6, (k + 1) % 6 + 6, k + 6]
                                                         for k in range(6)]
    with pytest.raises(ValueError, match="not convex"):
        ConvexPolytope(vertices, faces)
    saddle = ImplicitConvexShape(lambda x: x[2] - x[0]**2 + x[1]**2,
                                 lambda x: np.array([-2 * x[0], 2 * x[1], 1.0]))
    with pytest.raises(ValueError, match="not convex"):
        saddle.closest(np.array([0.0, 0.0, 0.01]))


def test_object_models_from_the_sdf_files():
    for shape, kind in (("cube", Box), ("sphere", Sphere), ("trapezoid", ConvexPolytope)):
        model = load_object_model(shape)
        assert model.mass == pytest.approx(0.0021)
        assert isinstance(model.shape, kind)
    assert np.allclose(load_object_model("cube").shape.h, 0.024)
