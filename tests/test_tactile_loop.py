"""The controller on contact frames from the simulated TacTips (scenario contact_frames: tactile)."""

import pytest

from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate


@pytest.mark.slow
def test_cube_grasp_closes_on_tactile_frames():
    scenario = load_scenario("sim_cube_tactile")
    assert scenario.contact_frames == "tactile"
    log = simulate(scenario, duration=0.5, progress=False)
    metrics = compute_metrics(log)
    assert metrics["contact_lost_at_s"] is None
    errors = metrics["measured_frame_error_deg"]
    assert all(e["final"] < 3.0 for e in errors), errors  # estimates, not the true frames
    assert all(e["final"] > 0.0 for e in errors)
    assert metrics["parallel_angle_deg"] < 0.5 * metrics["initial_parallel_angle_deg"]
