"""The grasp's closing phase (issue 5): GraspPhaseLogic on fixed inputs, the sim station's joint
modes, the controller's reset, and a short closing -> grasping run of grasp_cube."""

import dataclasses as dc
import json
from pathlib import Path

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.control import PinchController
from pinch_drake.control.grasp_phase import GraspPhaseLogic, Phase, TruthContactFlags
from pinch_drake.control.modes import MODE_HOLD, MODE_POSITION, MODE_TORQUE
from pinch_drake.hand import make_hand
from pinch_drake.scenario import (ControllerConfig, PhasesConfig, ScenarioError, load_scenario,
                                  validate)
from pinch_drake.simulation import simulate
from pinch_drake.station.joint_mode import JointModeDriver

PERIOD = 0.001
CLOSING_Q = np.linspace(0.1, 0.8, 8)
CONFIG = PhasesConfig(closing_q=CLOSING_Q.tolist(), contact_debounce=0.005,
                      contact_loss_timeout=0.02, closing_timeout=1.0)


class Logic:
    """GraspPhaseLogic on fixed inputs, advanced by hand."""

    def __init__(self, config: PhasesConfig = CONFIG):
        self.q = np.full(8, 0.3)
        self.system = GraspPhaseLogic(config, PERIOD, start_q=self.q)
        self.simulator = Simulator(self.system)
        self.context = self.simulator.get_mutable_context()
        self.system.GetInputPort("finger_state").FixValue(self.context, np.concatenate((self.q, np.zeros(8))))
        self.contact(0, 0)

    def contact(self, c1, c2):
        self.system.GetInputPort("contact").FixValue(self.context, [c1, c2])

    def run(self, duration):
        self.simulator.AdvanceTo(self.context.get_time() + duration)

    def out(self, name):
        return self.system.GetOutputPort(name).Eval(self.context)

    @property
    def phase(self):
        return Phase(int(self.out("phase")[0]))


def test_closing_moves_the_position_command_to_the_targets_with_the_controller_off():
    logic = Logic()
    np.testing.assert_array_equal(logic.out("position_commanded"), logic.q)
    logic.run(0.1005)  # 101 updates at closing_speed 1 rad/s
    assert logic.phase == Phase.CLOSING
    assert logic.out("mode")[0] == MODE_POSITION
    np.testing.assert_allclose(logic.out("position_commanded"),
                               logic.q + np.clip(CLOSING_Q - logic.q, -0.101, 0.101))
    logic.run(0.5)
    np.testing.assert_allclose(logic.out("position_commanded"), CLOSING_Q)
    assert logic.out("grasping")[0] == 0
    assert np.isnan(logic.out("phase")[1:4]).all()


def test_one_contact_is_not_enough_to_grasp():
    logic = Logic()
    logic.contact(1, 0)
    logic.run(0.1)
    assert logic.phase == Phase.CLOSING
    assert logic.out("phase")[1] == pytest.approx(0.0)  # finger 1 detected at once
    assert np.isnan(logic.out("phase")[2])


def test_both_contacts_switch_to_torque_mode_after_the_debounce_time():
    logic = Logic()
    logic.run(0.0105)
    logic.contact(1, 0)
    logic.run(0.01)
    logic.contact(1, 1)
    logic.run(0.004)
    assert logic.phase == Phase.CLOSING  # both up for less than contact_debounce
    logic.run(0.003)
    assert logic.phase == Phase.GRASPING
    assert logic.out("mode")[0] == MODE_TORQUE
    assert logic.out("grasping")[0] == 1
    _, c1, c2, switch, losses = logic.out("phase")
    assert c1 == pytest.approx(0.011) and c2 == pytest.approx(0.021)
    assert switch == pytest.approx(0.026) and losses == 0


def test_a_chattering_contact_flag_does_not_switch():
    logic = Logic()
    logic.contact(1, 1)
    for _ in range(20):
        logic.run(0.003)  # shorter than the 5 ms debounce
        logic.contact(1, 0)
        logic.run(0.002)
        logic.contact(1, 1)
    assert logic.phase == Phase.CLOSING


def grasping_logic() -> Logic:
    logic = Logic()
    logic.contact(1, 1)
    logic.run(0.01)
    assert logic.phase == Phase.GRASPING
    return logic


def test_a_short_contact_dropout_while_grasping_is_ignored():
    logic = grasping_logic()
    logic.contact(1, 0)
    logic.run(0.015)  # below contact_loss_timeout
    logic.contact(1, 1)
    logic.run(0.05)
    assert logic.phase == Phase.GRASPING and logic.out("phase")[4] == 0


def test_a_lost_contact_re_closes_and_counts_the_loss():
    logic = grasping_logic()
    logic.contact(0, 1)
    logic.run(0.025)
    assert logic.phase == Phase.CLOSING
    assert logic.out("mode")[0] == MODE_POSITION and logic.out("grasping")[0] == 0
    assert logic.out("phase")[4] == 1
    logic.contact(1, 1)
    logic.run(0.01)  # re-established: grasping again, with a later switch time
    assert logic.phase == Phase.GRASPING and logic.out("phase")[3] > 0.03


def test_closing_without_contact_times_out_holding_the_joints():
    logic = Logic()
    logic.contact(1, 0)
    logic.run(1.01)
    assert logic.phase == Phase.TIMED_OUT
    assert logic.out("mode")[0] == MODE_HOLD and logic.out("grasping")[0] == 0
    np.testing.assert_array_equal(logic.out("position_commanded"), logic.q)


def test_truth_flags_from_distance_or_force():
    flags = TruthContactFlags()
    context = flags.CreateDefaultContext()
    flags.GetInputPort("signed_distance").FixValue(context, [0.001, 0.0])
    flags.GetInputPort("contact_forces").FixValue(context, [0, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(flags.get_output_port().Eval(context), [0, 1])
    flags.GetInputPort("contact_forces").FixValue(context, [0.1, 0, 0, 0, 0, 0])
    np.testing.assert_array_equal(flags.get_output_port().Eval(context), [1, 1])


def test_joint_mode_driver_pd_in_position_mode_and_passes_torques_in_torque_mode():
    driver = JointModeDriver(2, kp=2.0, kd=0.05)
    context = driver.CreateDefaultContext()
    driver.GetInputPort("torque_commanded").FixValue(context, [0.3, -0.4])
    driver.GetInputPort("position_commanded").FixValue(context, [1.0, 0.0])
    driver.GetInputPort("state").FixValue(context, [0.5, 0.0, 0.0, 2.0])
    out = driver.get_output_port()
    np.testing.assert_allclose(out.Eval(context), [0.3, -0.4])  # mode unconnected: torque
    driver.GetInputPort("mode").FixValue(context, [MODE_POSITION])
    np.testing.assert_allclose(out.Eval(context), [2.0 * 0.5, -0.05 * 2.0])
    driver.GetInputPort("mode").FixValue(context, [MODE_TORQUE])
    np.testing.assert_allclose(out.Eval(context), [0.3, -0.4])


def test_disabled_controller_outputs_zero_and_resets_its_rolling_angles():
    """While disabled: zero torques, the angles reset, and this step's q recorded, so that once
    enabled the angles integrate from the last disabled step."""
    controller = PinchController(ControllerConfig(), make_hand("sim_finger"))
    context = controller.CreateDefaultContext()
    controller.GetInputPort("finger_state").FixValue(context, np.r_[CLOSING_Q, np.ones(8)])
    controller.GetInputPort("contact_frames").FixValue(context, np.r_[1, 0, 0, 0, 1, 0, -1, 0, 0,
                                                                      0, 1, 0])
    context.SetDiscreteState(np.r_[0.1, -0.2, 0.3, 0.05, np.zeros(9)])
    controller.GetInputPort("enabled").FixValue(context, [1.0])
    assert np.abs(controller.GetOutputPort("joint_torques").Eval(context)).max() > 0
    controller.GetInputPort("enabled").FixValue(context, [0.0])
    np.testing.assert_array_equal(controller.GetOutputPort("joint_torques").Eval(context), 0)
    update = controller.EvalUniquePeriodicDiscreteUpdate(context)
    np.testing.assert_array_equal(update.get_vector().value(), np.r_[np.zeros(4), 1.0, CLOSING_Q])


def test_phase_fields_are_validated():
    scenario = load_scenario("grasp_cube")
    for change, field in ((dict(contact_loss_timeout=-0.1), "phases.contact_loss_timeout"),
                          (dict(closing_timeout=0.0), "phases.closing_timeout"),
                          (dict(closing_q=[0.1] * 3), "phases.closing_q")):
        bad = dc.replace(scenario, phases=dc.replace(scenario.phases, **change))
        with pytest.raises(ScenarioError, match=field):
            validate(bad)
    with pytest.raises(ScenarioError, match="initial.q"):
        validate(dc.replace(scenario, initial=dc.replace(scenario.initial, q=None)))


@pytest.fixture(scope="module")
def grasp_run():
    return simulate(load_scenario("grasp_cube"), duration=1.2, progress=False)


@pytest.mark.slow
def test_grasp_cube_closes_detects_both_contacts_and_grasps(grasp_run):
    log = grasp_run
    phase = log.signals["phase"]
    closing, grasping = phase[0] == Phase.CLOSING, phase[0] == Phase.GRASPING
    assert closing[0] and grasping[-1] and phase[4, -1] == 0  # no contact lost
    first = np.argmax(grasping)
    assert np.all(closing[:first])
    # The tips are apart at the start and both touch before the switch.
    assert np.all(log.signals["signed_distance"][:, 0] > 0.01)
    _, c1, c2, switch, _ = phase[:, -1]
    assert 0 < c1 <= switch and 0 < c2 <= switch < 0.5
    # Rolling angles are held at zero while closing and restart from (nearly) zero.
    rolling = log.signals["rolling_angles"]
    np.testing.assert_array_equal(rolling[:, closing], 0)
    assert np.abs(rolling[:, first]).max() < 0.1
    # The grasp force approaches f_d under eq. (control).
    metrics = compute_metrics(log)
    assert metrics["force_error_rel"] < 0.05
    assert metrics["phase_switch_time_s"] == pytest.approx(switch)
    assert metrics["contact_detected_s"] == pytest.approx([c1, c2])
    assert metrics["contact_lost_at_s"] is None and metrics["final_phase"] == "grasping"


@pytest.mark.slow
def test_tactile_contact_flags_switch_within_a_sensor_period_of_the_true_contact(grasp_run):
    scenario = load_scenario("grasp_cube_tactile")
    log = simulate(scenario, duration=0.7, progress=False)
    metrics = compute_metrics(log)
    assert metrics["final_phase"] == "grasping" and metrics["contact_losses"] == 0
    truth = compute_metrics(grasp_run)["contact_detected_s"]
    lag = scenario.tactile.estimator_period + scenario.tactile.camera_period
    for tactile_s, truth_s in zip(metrics["contact_detected_s"], truth):
        assert truth_s < tactile_s < truth_s + lag


def test_simulate_reports_a_closing_that_never_touches_and_fails(tmp_path, capsys):
    from pinch_drake.cli import main

    scenario = tmp_path / "no_touch.yaml"
    scenario.write_text(
        (Path(__file__).parents[1] / "diagrams" / "grasp_cube.yaml").read_text()
        + "  closing_timeout: 0.05\n"
        + "  closing_speed: 0.01\n")  # too slow to reach the cube within the time-out
    report = tmp_path / "m.json"
    assert main(["simulate", str(scenario), "--duration", "0.1", "--json", str(report)]) == 1
    assert "closing timed out" in capsys.readouterr().err
    metrics = json.loads(report.read_text())
    assert metrics["final_phase"] == "timed_out" and metrics["phase_switch_time_s"] is None
