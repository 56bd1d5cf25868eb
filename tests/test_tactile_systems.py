"""TactileSensor and TactileEstimator as Drake systems: geometry, conventions, robustness."""

import math

import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from pinch_drake import contact_frames
from pinch_drake.hand import make_finger_plant, make_hand, tip_frames
from pinch_drake.resources import ResourceError
from pinch_drake.tactile.model import load_model
from pinch_drake.tactile.pose import PoseRanges, normal_from_pose
from pinch_drake.tactile.process import process_frame
from pinch_drake.tactile.render import KINEMATIC, NO_CONTACT, RenderConfig, TacTipRenderer

# The estimator's logic is tested on the kinematic model's frames, which its stub threshold
# (0.06) separates; the gel model's no-contact e_SSIM reaches 0.062 (docs/tactile_gel.md).
FRAMES = RenderConfig(**KINEMATIC)
from pinch_drake.tactile.systems import (Status, TactileEstimator, TactileSensor, hertz_depth)

HAND = make_hand("sim_finger")
Q = HAND.nominal_q
STATE = np.concatenate([Q, np.zeros(8)])
POSE = np.array([1.5e-3, math.radians(4.0), math.radians(-3.0)])


def R_HS(finger):
    plant, instances = make_finger_plant(HAND)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, Q)
    return tip_frames(plant, instances)[finger].CalcPoseInWorld(context).rotation().matrix()


class StubModel:
    """Stands in for a PoseModel: a fixed network output, sensor 1's reference and ranges."""

    def __init__(self, output):
        renderer = TacTipRenderer(1, FRAMES)
        self.reference = process_frame(renderer.reference(np.random.default_rng(0)))
        self.ssim_threshold, self.ranges, self.output = 0.06, PoseRanges(), np.asarray(output)

    def predict(self, image):
        return self.output.copy()


def updated(estimator, frame, times=1):
    context = estimator.CreateDefaultContext()
    estimator.GetInputPort("image").FixValue(context, AbstractValue.Make(frame))
    estimator.GetInputPort("finger_state").FixValue(context, STATE)
    for _ in range(times):
        state = estimator.EvalUniquePeriodicDiscreteUpdate(context)
        context.SetDiscreteState(state)
    return context


def frame(pose, seed=1):
    return TacTipRenderer(1, FRAMES).render(*pose, np.random.default_rng(seed))


@pytest.mark.parametrize("finger", [0, 1])
def test_sensor_renders_the_contact_pose_in_its_tip_frame(finger):
    n_S = normal_from_pose(*POSE[1:])
    n_H = R_HS(finger) @ n_S
    t_x, t_y = contact_frames.tangents_from_normal(n_H, HAND.finger_y[finger])
    frames = np.zeros(12)
    frames[6 * finger:6 * finger + 6] = np.concatenate([t_x, t_y])
    frames[6 * (1 - finger):6 * (1 - finger) + 6] = [1, 0, 0, 0, 1, 0]
    forces, distance = np.zeros(6), np.array([0.01, 0.01])
    forces[3 * finger:3 * finger + 3] = 4.0 * n_H
    distance[finger] = -2e-4
    sensor = TactileSensor(HAND, finger, period=0.05, gel_modulus=2.5e5, seed=0,
                           render=RenderConfig(), object_radius=None)
    context = sensor.CreateDefaultContext()
    for name, value in (("contact_frames", frames), ("contact_forces", forces),
                        ("signed_distance", distance), ("finger_state", STATE)):
        sensor.GetInputPort(name).FixValue(context, value)
    z, roll, pitch = sensor.contact_pose(context)
    assert np.allclose([roll, pitch], POSE[1:], atol=1e-9)
    assert z == pytest.approx(hertz_depth(4.0, 2.5e5, HAND.tip_radius)) and 1.5e-3 < z < 2.5e-3  # f_d = 4 N
    distance[finger] = 1e-3  # lifted off: no contact whatever the force says
    sensor.GetInputPort("signed_distance").FixValue(context, distance)
    assert sensor.contact_pose(context)[0] == NO_CONTACT


def test_estimator_contact_frame_follows_the_tip_kinematics():
    estimator = TactileEstimator(HAND, 0, StubModel(POSE), period=0.1, range_margin=0.1)
    context = updated(estimator, frame(POSE))
    assert estimator.GetOutputPort("status").Eval(context)[0] == Status.OK
    assert estimator.GetOutputPort("contact").Eval(context)[0] == 1.0
    assert np.allclose(estimator.GetOutputPort("pose").Eval(context), POSE)
    t = estimator.GetOutputPort("contact_frame").Eval(context)
    n_H = R_HS(0) @ normal_from_pose(*POSE[1:])
    assert np.allclose(contact_frames.normal(t[:3], t[3:]), n_H)
    assert abs(t[3:] @ HAND.finger_y[0]) > 0.9  # t_y from the finger's base y


def test_no_contact_holds_the_last_good_estimate():
    estimator = TactileEstimator(HAND, 0, StubModel(POSE), period=0.1, range_margin=0.1)
    context = updated(estimator, frame(POSE))
    before = estimator.GetOutputPort("pose").Eval(context).copy()
    estimator.GetInputPort("image").FixValue(context, AbstractValue.Make(frame((NO_CONTACT, 0, 0))))
    context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
    assert estimator.GetOutputPort("status").Eval(context)[0] == Status.NO_CONTACT
    assert estimator.GetOutputPort("contact").Eval(context)[0] == 0.0
    assert estimator.GetOutputPort("estimate_held").Eval(context)[0] == 1.0
    assert np.allclose(estimator.GetOutputPort("pose").Eval(context), before)


@pytest.mark.parametrize("output, status", [
    ([1.5e-3, math.radians(30.0), 0.0], Status.OUT_OF_RANGE),
    ([8e-3, 0.0, 0.0], Status.OUT_OF_RANGE),
    ([np.nan, 0.0, 0.0], Status.NOT_FINITE),
])
def test_bad_network_output_is_flagged_and_held(output, status):
    estimator = TactileEstimator(HAND, 0, StubModel(output), period=0.1, range_margin=0.1)
    context = updated(estimator, frame(POSE))
    assert estimator.GetOutputPort("status").Eval(context)[0] == status
    assert estimator.GetOutputPort("estimate_held").Eval(context)[0] == 1.0
    assert np.allclose(estimator.GetOutputPort("pose").Eval(context), 0.0)  # the initial pose
    assert np.all(np.isfinite(estimator.GetOutputPort("contact_frame").Eval(context)))


@pytest.mark.parametrize("value", [0, 255])
def test_blank_or_saturated_frame_is_flagged(value):
    estimator = TactileEstimator(HAND, 0, StubModel(POSE), period=0.1, range_margin=0.1)
    context = updated(estimator, np.full((270, 480), value, np.uint8))
    assert estimator.GetOutputPort("status").Eval(context)[0] == Status.BAD_FRAME
    assert estimator.GetOutputPort("estimate_held").Eval(context)[0] == 1.0


@pytest.mark.parametrize("bad, message", [(np.zeros((270, 480), np.uint16), "dtype uint8"),
                                          (np.zeros((50, 80), np.uint8), "at least")])
def test_wrong_frame_is_a_clear_error(bad, message):
    estimator = TactileEstimator(HAND, 0, StubModel(POSE), period=0.1, range_margin=0.1)
    with pytest.raises(ValueError, match=message):
        updated(estimator, bad)


def test_missing_weights_name_the_command(tmp_path):
    with pytest.raises(ResourceError, match="pinch-drake tactile train --sensor 2"):
        load_model(2, str(tmp_path / "nothing.pt"))


def test_builder_gives_the_contact_frames_contract_in_a_running_diagram():
    from pydrake.systems.analysis import Simulator
    from pydrake.systems.framework import DiagramBuilder

    from pinch_drake.control import PinchController
    from pinch_drake.rig import resolve
    from pinch_drake.scenario import load_scenario
    from pinch_drake.station.sim import make_sim_station
    from pinch_drake.tactile.systems import add_tactile_contact_frames

    scenario = load_scenario("sim_cube", ["tactile.estimator_period=0.05",  # wide: in range
                                          "tactile.weights=[sensor1_wide.pt,sensor2_wide.pt]"])
    rig = resolve(scenario)
    builder = DiagramBuilder()
    station = make_sim_station(rig)
    builder.AddSystem(station.diagram)
    controller = builder.AddNamedSystem("controller", PinchController(scenario.controller,
                                                                      rig.hand))
    frames = add_tactile_contact_frames(builder, station, rig)
    builder.Connect(station.port("fingers.state_measured"),
                    controller.GetInputPort("finger_state"))
    builder.Connect(frames, controller.GetInputPort("contact_frames"))
    builder.Connect(controller.GetOutputPort("joint_torques"),
                    station.diagram.GetInputPort("fingers.torque_commanded"))
    diagram = builder.Build()
    simulator = Simulator(diagram)
    station.set_initial_state(simulator.get_mutable_context())
    simulator.AdvanceTo(0.12)
    context = simulator.get_context()
    value = frames.Eval(frames.get_system().GetMyContextFromRoot(context))
    assert value.shape == (12,)
    for finger in range(2):
        t_x, t_y = value[6 * finger:6 * finger + 3], value[6 * finger + 3:6 * finger + 6]
        assert np.isclose(t_x @ t_y, 0.0, atol=1e-9) and np.isclose(t_x @ t_x, 1.0)
        assert t_y @ HAND.finger_y[finger] > 0.9
        estimator = diagram.GetSubsystemByName(f"tactile_estimator{finger + 1}")
        estimator_context = estimator.GetMyContextFromRoot(context)
        assert estimator.GetOutputPort("status").Eval(estimator_context)[0] == Status.OK
        assert estimator.GetOutputPort("contact").Eval(estimator_context)[0] == 1.0  # it touches
        assert estimator.GetOutputPort("e_ssim").Eval(estimator_context)[0] > 0.2


def test_a_wrong_weights_list_is_rejected_naming_the_field():
    from pinch_drake.scenario import ScenarioError, load_scenario

    with pytest.raises(ScenarioError, match="tactile.weights: needs two files"):
        load_scenario("sim_cube_tactile", ["tactile.weights=[a.pt]"])


def test_bundled_weights_load_by_name():
    assert load_model(2, "sensor2.pt").sensor == 2
