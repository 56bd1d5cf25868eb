"""SlipAdaptiveForce on an injected slip, TipDriftSlipDetector against the tips' kinematics, and
their wiring (docs/beyond_the_paper.md)."""

import copy

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.primitives import LogVectorOutput, TrajectorySource
from pydrake.trajectories import PiecewisePolynomial

from pinch_drake.control.slip_adaptive import SlipAdaptiveForce, TipDriftSlipDetector
from pinch_drake.hand import make_hand
from pinch_drake.scenario import ScenarioError, SlipAdaptiveConfig, load_scenario, validate

HAND = make_hand("sim_finger")
CONFIG = SlipAdaptiveConfig(threshold=2e-3, rise_rate=20.0, fall_rate=2.0, hold=0.2,
                            max_ratio=1.9, period=0.001)


def _run(slip_times, slip_values, duration, config=CONFIG, f_d=4.0):
    builder = DiagramBuilder()
    source = builder.AddSystem(TrajectorySource(PiecewisePolynomial.ZeroOrderHold(
        slip_times, np.atleast_2d(slip_values))))
    adaptive = builder.AddSystem(SlipAdaptiveForce(config, f_d))
    builder.Connect(source.get_output_port(), adaptive.get_input_port())
    log = LogVectorOutput(adaptive.get_output_port(), builder, 0.001)
    diagram = builder.Build()
    simulator = Simulator(diagram)
    simulator.AdvanceTo(duration)
    data = log.FindLog(simulator.get_context())
    return data.sample_times(), data.data()[0]


def test_injected_slip_raises_f_d_then_it_falls_back():
    """5 mm/s of slip from 0.1 s to 0.2 s: f_d rises at 20 N/s (2 N in 0.1 s), holds 0.2 s, then
    falls at 2 N/s back to the nominal 4 N, never below it."""
    t, f = _run([0.0, 0.1, 0.2, 5.0], [0.0, 5e-3, 0.0, 0.0], 2.0)
    assert f[t < 0.1].max() == pytest.approx(4.0)
    peak = f.max()
    assert peak == pytest.approx(6.0, abs=0.05)
    assert t[np.argmax(f)] == pytest.approx(0.2, abs=0.005)
    held = (t > 0.21) & (t < 0.39)
    assert np.ptp(f[held]) < 1e-9  # holds for config.hold after the last slip sample
    assert f[np.searchsorted(t, 0.9)] == pytest.approx(6.0 - 2.0 * 0.5, abs=0.05)  # falling
    assert f[-1] == pytest.approx(4.0) and f.min() >= 4.0 - 1e-12


def test_f_d_stays_below_max_ratio_times_nominal_under_lasting_slip():
    t, f = _run([0.0, 5.0], [1e-2, 1e-2], 1.0)
    assert f.max() == pytest.approx(1.9 * 4.0) and f.max() < 2 * 4.0


def test_slip_below_threshold_changes_nothing():
    t, f = _run([0.0, 5.0], [1e-3, 1e-3], 0.5)
    np.testing.assert_array_equal(f, np.full_like(f, 4.0))


def test_detector_gives_the_speed_of_the_tips_midpoint():
    """Against finite differences of the tips' positions along a joint velocity."""
    detector = TipDriftSlipDetector(HAND)
    context = detector.CreateDefaultContext()
    rng = np.random.default_rng(3)
    q = HAND.nominal_q + rng.normal(scale=0.05, size=8)
    v = rng.normal(scale=0.1, size=8)
    detector.get_input_port().FixValue(context, np.r_[q, v])
    h = 1e-6
    p = [HAND.kinematics.tip_positions(np.r_[q + s * v, v][:, None])[:, 0] for s in (h, -h)]
    midpoint = [0.5 * (x[:3] + x[3:]) for x in p]
    expected = np.linalg.norm((midpoint[0] - midpoint[1]) / (2 * h))
    assert detector.get_output_port().Eval(context)[0] == pytest.approx(expected, rel=1e-6)


@pytest.mark.parametrize("field, value", [("max_ratio", 2.0), ("threshold", 0.0),
                                          ("hold", -1.0)])
def test_bad_slip_adaptive_fields_name_the_field(field, value):
    scenario = load_scenario("sim_cube")
    scenario.slip_adaptive = copy.deepcopy(CONFIG)
    setattr(scenario.slip_adaptive, field, value)
    with pytest.raises(ScenarioError, match=f"slip_adaptive.{field}"):
        validate(scenario)


def test_diagram_feeds_the_adaptive_force_to_the_controller():
    from pinch_drake.diagram import build_closed_loop
    from pinch_drake.rig import resolve

    scenario = load_scenario("sim_cube")
    scenario.slip_adaptive = SlipAdaptiveConfig()
    diagram = build_closed_loop(resolve(scenario)).diagram
    controller = diagram.GetSubsystemByName("controller")
    context = diagram.CreateDefaultContext()
    assert controller.GetInputPort("f_d").HasValue(controller.GetMyContextFromRoot(context))
    names = {s.get_name() for s in diagram.GetSystems()}
    assert {"slip_detector", "slip_adaptive_force", "log.controller_command"} <= names
