"""In-hand reorientation (docs/beyond_the_paper.md): the outer loop, its wiring, its config, and
one short closed-loop run judged from the plant's state."""

import copy

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from pinch_drake.control.orientation import (ObjectOrientationController, commanded_rotation,
                                             grasp_frame, object_axis)
from pinch_drake.hand import make_hand
from pinch_drake.scenario import ReorientConfig, ScenarioError, load_scenario, validate

HAND = make_hand("sim_finger")


def _outer(config):
    outer = ObjectOrientationController(config, HAND)
    context = outer.CreateDefaultContext()
    q = HAND.nominal_q
    outer.GetInputPort("finger_state").FixValue(context, np.r_[q, np.zeros(q.size)])
    outer.GetInputPort("rolling_angles").FixValue(context, np.zeros(4))
    # cube-like frames: n_z1 = +x, n_z2 = -x
    outer.GetInputPort("contact_frames").FixValue(
        context, np.r_[0, 0, -1, 0, 1, 0, 0, 0, -1, 0, -1, 0.0])
    return outer, context


def _t1t2():
    p = HAND.kinematics.tip_positions(np.r_[HAND.nominal_q, np.zeros(8)][:, None])[:, 0]
    return (p[3:] - p[:3]) / np.linalg.norm(p[3:] - p[:3])


def test_grasp_frame_is_right_handed_with_x_on_the_grasp_line():
    frame = grasp_frame(np.array([1.0, 0.0, 0.3]), np.array([0.0, 1.0, 0.0]))
    np.testing.assert_allclose(frame.T @ frame, np.eye(3), atol=1e-12)
    assert np.linalg.det(frame) == pytest.approx(1.0)
    np.testing.assert_allclose(frame[:, 0], np.array([1, 0, 0.3]) / np.hypot(1, 0.3))


def test_commanded_rotation_turns_about_y_g_and_z_g():
    frame = np.eye(3)
    np.testing.assert_allclose(commanded_rotation(frame, np.radians([30, 0])) @ [1, 0, 0],
                               [np.cos(np.radians(30)), 0, -np.sin(np.radians(30))], atol=1e-12)
    np.testing.assert_allclose(commanded_rotation(frame, np.radians([0, 30])) @ [1, 0, 0],
                               [np.cos(np.radians(30)), np.sin(np.radians(30)), 0], atol=1e-12)


def test_object_axis_is_the_bisector_of_the_inward_normals():
    # n_z1 = (1, 0, 0.2) normalised, n_z2 = (-1, 0, 0.2) normalised (a trapezoid's faces)
    frames = []
    for n in (np.array([1.0, 0, 0.2]), np.array([-1.0, 0, 0.2])):
        n /= np.linalg.norm(n)
        t_y = np.array([0.0, 1.0, 0.0])
        frames += [np.cross(t_y, n), t_y]
    np.testing.assert_allclose(object_axis(np.concatenate(frames)), [1, 0, 0], atol=1e-12)


def test_before_start_the_outer_loop_asks_for_nothing():
    """Until reorient.start: e* is the present grasp line (no turning force) and the rolling
    set-points are zero (the paper's controller)."""
    outer, context = _outer(ReorientConfig(start=1.0))
    simulator = Simulator(outer, context)
    simulator.AdvanceTo(0.5)
    np.testing.assert_allclose(outer.GetOutputPort("grasp_line").Eval(context), _t1t2(),
                               atol=1e-12)
    np.testing.assert_array_equal(outer.GetOutputPort("rolling_setpoint").Eval(context),
                                  np.zeros(2))
    np.testing.assert_array_equal(outer.GetOutputPort("command").Eval(context)[:2], np.zeros(2))


def test_command_ramps_at_the_rate_then_holds_each_target():
    """From start the command moves at rate_deg_s towards the target of its hold window; e* is
    the grasp line turned by it (integral feedback off here, the measured axis not moving)."""
    config = ReorientConfig(targets_deg=[[10.0, 0.0], [10.0, 10.0]], start=0.1, hold=1.0,
                            rate_deg_s=20.0, period=0.001, integral_gain=0.0)
    outer, context = _outer(config)
    simulator = Simulator(outer, context)
    simulator.AdvanceTo(0.35)  # 0.25 s at 20 deg/s: 5 deg of the first 10
    a, b = np.degrees(outer.GetOutputPort("command").Eval(context)[:2])
    assert a == pytest.approx(5.0, abs=0.05) and b == pytest.approx(0.0, abs=1e-9)
    simulator.AdvanceTo(1.05)
    np.testing.assert_allclose(np.degrees(outer.GetOutputPort("command").Eval(context)),
                               [10, 0, 10, 0], atol=1e-9)
    frame = grasp_frame(_t1t2(), HAND.tangent_reference)
    np.testing.assert_allclose(outer.GetOutputPort("grasp_line").Eval(context),
                               commanded_rotation(frame, np.radians([10, 0])) @ frame[:, 0],
                               atol=1e-9)
    simulator.AdvanceTo(1.35)  # the second target, 10 deg away in b, from 1.1 s
    a, b = np.degrees(outer.GetOutputPort("command").Eval(context)[:2])
    assert a == pytest.approx(10.0) and b == pytest.approx(5.0, abs=0.05)


def test_integral_feedback_turns_the_line_against_a_measured_axis_error():
    """The measured object axis does not follow the command: e* turns further than it."""
    config = ReorientConfig(targets_deg=[[0.0, 10.0]], start=0.0, hold=1.0, rate_deg_s=1000.0,
                            integral_gain=1.0)
    outer, context = _outer(config)
    Simulator(outer, context).AdvanceTo(0.5)
    frame = grasp_frame(_t1t2(), HAND.tangent_reference)
    turned = np.degrees(np.arccos(np.clip(
        outer.GetOutputPort("grasp_line").Eval(context) @ frame[:, 0], -1, 1)))
    # 0.5 s of k_i |a_m x a_c| = sin 10 deg per second: about 5 deg beyond the command
    assert 13.0 < turned < 15.5


def test_diagram_adds_the_outer_loop_only_with_reorient():
    from pinch_drake.diagram import build_closed_loop
    from pinch_drake.rig import resolve

    plain = load_scenario("sim_cube")
    names = {s.get_name() for s in build_closed_loop(resolve(plain)).diagram.GetSystems()}
    assert "orientation_controller" not in names
    turned = copy.deepcopy(plain)
    turned.reorient = ReorientConfig()
    diagram = build_closed_loop(resolve(turned)).diagram
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"orientation_controller", "log.orientation_command",
            "log.controller_command"} <= names


@pytest.mark.parametrize("field, value, message", [
    ("targets_deg", [[50.0, 0.0]], "reorient.targets_deg"),
    ("targets_deg", [], "reorient.targets_deg"),
    ("hold", 0.0, "reorient.hold"),
    ("integral_gain", -1.0, "reorient.integral_gain"),
    ("start", float("nan"), "reorient.start"),
])
def test_bad_reorient_fields_name_the_field(field, value, message):
    scenario = load_scenario("sim_cube")
    scenario.reorient = ReorientConfig()
    setattr(scenario.reorient, field, value)
    with pytest.raises(ScenarioError, match=message):
        validate(scenario)


def test_bad_setpoint_fields_name_the_field():
    scenario = load_scenario("sim_cube")
    scenario.controller.rolling_setpoint = [2.0, 0.0]
    with pytest.raises(ScenarioError, match="controller.rolling_setpoint"):
        validate(scenario)


@pytest.mark.slow
def test_a_10_deg_target_settles_within_half_a_degree_without_slip():
    """sim_cube, truth frames: one target [10, 0] deg from 3 s, judged from the plant's state
    (about 45 s)."""
    from pinch_drake.analysis.reorient import run_reorient, with_targets

    scenario = with_targets(load_scenario("sim_cube"), [[10.0, 0.0]])
    result = run_reorient(scenario, progress=False)
    (target,) = result.report["targets"]
    assert target["orientation_error_deg"] <= 0.5
    assert target["settle_time_s"] is not None and target["settle_time_s"] <= 3.0
    assert not target["slip_detected"]
    assert abs(target["achieved_deg"][0] - 10.0) <= 0.5
    assert result.report["f_d_history"][0][1] == result.report["f_d_history"][-1][1] == 4.0


def test_the_hardware_controller_runs_the_same_outer_loop_and_adaptive_force():
    """build_hardware_controller goes through diagram.add_controller_side: with reorient and
    slip_adaptive, the outer loop reads the wire's contact frames and finger state and both feed
    the same PinchController, whose torques leave through the hardware station's guards."""
    from pydrake.lcm import DrakeLcm

    from pinch_drake.hardware.config import HardwareConfig
    from pinch_drake.hardware.controller import build_hardware_controller
    from pinch_drake.rig import resolve
    from pinch_drake.scenario import SlipAdaptiveConfig

    scenario = load_scenario("sim_cube")
    scenario.reorient = ReorientConfig()
    scenario.slip_adaptive = SlipAdaptiveConfig()
    diagram = build_hardware_controller(resolve(scenario), DrakeLcm("memq://"),
                                        HardwareConfig()).diagram
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"orientation_controller", "slip_adaptive_force", "log.orientation_command",
            "log.controller_command"} <= names
    context = diagram.CreateDefaultContext()
    controller = diagram.GetSubsystemByName("controller")
    inner = controller.GetMyContextFromRoot(context)
    for port in ("grasp_line", "rolling_setpoint", "f_d"):
        assert controller.GetInputPort(port).HasValue(inner)


def test_integral_correction_stops_at_its_limit():
    """A measured axis that never follows (a frozen estimate): e* turns at most
    max_correction_deg beyond the command."""
    config = ReorientConfig(targets_deg=[[0.0, 10.0]], start=0.0, hold=30.0, rate_deg_s=1000.0,
                            integral_gain=5.0, max_correction_deg=2.0)
    outer, context = _outer(config)
    Simulator(outer, context).AdvanceTo(2.0)
    frame = grasp_frame(_t1t2(), HAND.tangent_reference)
    turned = np.degrees(np.arccos(np.clip(
        outer.GetOutputPort("grasp_line").Eval(context) @ frame[:, 0], -1, 1)))
    assert turned == pytest.approx(12.0, abs=0.05)


def test_start_and_hold_set_the_run_length():
    """--start / --hold (with_targets' start and hold) override the config's and fix the
    scenario's duration: start + hold x targets."""
    from pinch_drake.analysis.reorient import with_targets
    from pinch_drake.scenario import load_scenario

    out = with_targets(load_scenario("sim_cube"), [[0.0, 5.0], [5.0, 0.0]], start=0.5, hold=0.25)
    assert (out.reorient.start, out.reorient.hold, out.duration) == (0.5, 0.25, 1.0)
