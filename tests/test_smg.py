"""The Shadow Modular Grasper-like hand (hand "smg", models/sdf/smg_finger.sdf): its model, its
scenario on the sim and reference stations, and the deploy path's ports sized for its 6 joints."""

import dataclasses as dc

import numpy as np
import pytest
from pydrake.systems.framework import DiagramBuilder

from hardware_peer import LockstepPeer
from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.control import PinchController
from pinch_drake.hand import make_finger_plant, make_hand, scenario_hand, tip_frames
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_status_t
from pinch_drake.control.modes import MODE_TORQUE
from pinch_drake.hardware.safety import derived_torque_limits
from pinch_drake.scenario import ScenarioError, load_scenario, validate
from pinch_drake.simulation import simulate
from pinch_drake.diagram import make_station
from pinch_drake.rig import resolve
from pinch_drake.station.sim import add_hand_and_object

SMG_HAND = make_hand("smg")

# The issue's ranges: base rotation, proximal, distal [rad].
RANGES = [(-0.785, 0.785), (-1.396, 1.047), (-1.047, 1.396)]


def test_finger_joint_ranges_are_the_issues():
    plant, instances = make_finger_plant(SMG_HAND)
    lower, upper = plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()
    assert plant.num_positions() == 6
    np.testing.assert_allclose(np.c_[lower, upper], np.tile(RANGES, (2, 1)))
    np.testing.assert_allclose(np.array(SMG_HAND.position_limits), [lower, upper])


def test_effort_limits_allow_10_N_at_the_tip_and_damping_is_stable():
    """Effort limits = 10 N x each joint's longest lever (hardware's derived limits, about 1.1 N m
    proximal and 0.46 N m distal); reflected rotor inertia ~1e-3 kg m^2 keeps K_v h / I < 2."""
    plant, instances = make_finger_plant(SMG_HAND)
    derived = derived_torque_limits(plant, instances, 10.0, SMG_HAND.tip_radius)
    np.testing.assert_allclose(derived[1:3], [1.1, 0.46], atol=0.01)
    actuators = [plant.get_joint_actuator(i) for i in plant.GetJointActuatorIndices()]
    effort = np.array([a.effort_limit() for a in actuators])
    assert np.all(effort >= derived - 0.01)
    reflected = np.array([a.default_rotor_inertia() * a.default_gear_ratio()**2 for a in actuators])
    np.testing.assert_allclose(reflected, 1e-3)
    assert np.all(0.07 * 0.001 / reflected < 2)


def test_tip_frame_is_the_centre_of_a_15_mm_tip_collision():
    builder = DiagramBuilder()
    plant, scene_graph, fingers, _, tips, _ = add_hand_and_object(
        builder, load_scenario("sim_smg_cube"), SMG_HAND)
    inspector = scene_graph.model_inspector()
    for instance, tip in zip(fingers, tips):
        assert inspector.GetName(tip).endswith("tip")
        assert inspector.GetShape(tip).radius() == SMG_HAND.tip_radius == 0.015
        frame = plant.GetFrameByName("tip_center", instance)
        X_BG = inspector.GetPoseInFrame(tip)
        body = plant.GetBodyFromFrameId(inspector.GetFrameId(tip))
        assert body.index() == frame.body().index()
        np.testing.assert_allclose(X_BG.translation(),
                                   frame.GetFixedPoseInBodyFrame().translation(), atol=1e-12)


def test_spare_finger_is_welded_out_of_the_way():
    """F3 adds geometry but no state or actuator; its tip is far from the cube."""
    scenario = load_scenario("sim_smg_cube")
    plant, *_ = add_hand_and_object(DiagramBuilder(), scenario, SMG_HAND)
    assert plant.num_positions() == 6 + 7 and plant.num_actuated_dofs() == 6
    context = plant.CreateDefaultContext()
    spare = plant.GetFrameByName("tip_center", plant.GetModelInstanceByName("F3"))
    p_spare = spare.CalcPoseInWorld(context).translation()
    assert np.linalg.norm(p_spare - np.array(scenario.object.position)) > 0.08
    assert len(plant.GetCollisionGeometriesForBody(
        plant.GetBodyByName("distal", plant.GetModelInstanceByName("F3")))) == 1


def test_hand_choice_and_gains_are_validated():
    scenario = load_scenario("sim_smg_cube")
    assert scenario_hand(scenario).pinching == ("F1", "F2")
    bad = dc.replace(scenario, controller=dc.replace(scenario.controller, K_v=[0.07] * 4))
    with pytest.raises(ScenarioError, match="controller.K_v: needs 3 per-joint gains for hand smg"):
        validate(bad)
    with pytest.raises(ScenarioError, match="hand_fingers"):
        validate(dc.replace(scenario, hand_fingers=["F1", "F1"]))
    with pytest.raises(ScenarioError, match="hand: unknown hand 'shadow'"):
        validate(dc.replace(scenario, hand="shadow"))
    with pytest.raises(ValueError, match="controller.K_v needs 3 per-joint gains for hand smg"):
        PinchController(bad.controller, SMG_HAND)


def test_another_pair_turns_its_base_joints_towards_each_other():
    """F2 and F3 pinch along their bases' line: each base joint turns its finger by 30 deg."""
    hand = make_hand("smg", ("F2", "F3"))
    np.testing.assert_allclose(np.abs(hand.nominal_q[[0, 3]]), np.pi / 6, atol=1e-9)
    plant, instances = make_finger_plant(hand)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, hand.nominal_q)
    p1, p2 = (f.CalcPoseInWorld(context).translation() for f in tip_frames(plant, instances))
    bases = [hand.mount(f).translation() for f in hand.pinching]
    line = (bases[1] - bases[0]) / np.linalg.norm(bases[1] - bases[0])
    d = p2 - p1
    assert abs(np.linalg.norm(d[:2] - (d[:2] @ line[:2]) * line[:2])) < 1e-9  # in one plane


@pytest.mark.slow
def test_smg_cube_closes_the_grasp_in_sim():
    """0.6 s of sim_smg_cube: both tips press with about f_d = 10 N and t1t2 turns towards c1c2."""
    log = simulate(load_scenario("sim_smg_cube"), duration=0.6, progress=False)
    m = compute_metrics(log)
    assert log.signals["finger_state"].shape[0] == 12
    assert m["contact_lost_at_s"] is None
    np.testing.assert_allclose(m["grasp_force_N"], 10.0, rtol=0.05)
    assert m["initial_parallel_angle_deg"] >= 5.0
    assert m["parallel_angle_deg"] < 0.5 * m["initial_parallel_angle_deg"]


def test_smg_cube_runs_on_the_reference_station():
    """The KKT system is sized by the 6 joints; the tips stay on the cube; forces near f_d."""
    scenario = load_scenario("sim_smg_cube")
    station = make_station(resolve(scenario), "reference").diagram
    assert station.GetOutputPort("fingers.state_measured").size() == 12
    assert station.GetInputPort("fingers.torque_commanded").size() == 6
    log = simulate(scenario, duration=0.1, progress=False, station_kind="reference")
    assert np.abs(log.signals["signed_distance"]).max() < 1e-6
    f = log.signals["contact_forces"][:, -1]
    np.testing.assert_allclose([np.linalg.norm(f[:3]), np.linalg.norm(f[3:])], 10.0, rtol=0.1)


def test_deploy_path_carries_6_joints_lock_step():
    """fake-hand (sim_smg_cube) and the controller side over memq:// in lock step: statuses and
    commands carry F1/J1..F2/J3, and the grasp goes on in torque mode within the limits."""
    config = HardwareConfig(command_guard_time=0.02)
    peer = LockstepPeer("sim_smg_cube", config)
    station = peer.controller.GetSubsystemByName("station")
    assert station.GetOutputPort("fingers.state_measured").size() == 12
    assert station.GetInputPort("fingers.torque_commanded").size() == 6
    statuses = []
    relay = peer.to_controller
    peer.to_controller = lambda ch, d: statuses.append((ch, d)) or relay(ch, d)
    peer.run(0.08)
    status = hand_status_t.decode(next(d for ch, d in statuses if ch == config.status_channel))
    assert status.num_joints == 6
    assert list(status.joint_name) == [f"F{i}/J{k}" for i in (1, 2) for k in (1, 2, 3)]
    torque_mode = [m for m in peer.commands if m.mode == MODE_TORQUE]
    assert torque_mode and all(m.num_joints == 6 and len(m.torque) == 6 for m in peer.commands)
    limits = np.array([1.3, 1.1, 0.46] * 2)
    assert all(np.all(np.abs(m.torque) <= limits + 0.01) for m in peer.commands)
    assert np.abs(torque_mode[-1].torque).max() > 0.1  # pressing, not idle
    assert peer.hand_log("driver_counts")[0, -1] > 0  # the hand accepted commands
