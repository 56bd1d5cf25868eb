"""Pushes on a finger (Fig. perturbation), soft and heavy objects (issue 5): the pulses reach the
plant when and as configured, recovery is measured and can fail, a push that breaks the grasp is
reported, the friction ratio and slip come from the plant, and bad input is a one-line error."""

import copy
import dataclasses as dc
import json

import numpy as np
import pytest

from pinch_drake import contact_frames
from pinch_drake.analysis import payload
from pinch_drake.analysis.perturbation import _recovery, pulse_end
from pinch_drake.cli import main
from pinch_drake.diagram import build_closed_loop
from pinch_drake.output import EXIT_FAILED, EXIT_USER_ERROR
from pinch_drake.scenario import (PerturbationConfig, PulseConfig, ScenarioError, load_scenario,
                                  validate)
from pinch_drake.rig import resolve
from pinch_drake.simulation import SimulationLog, make_simulator
from pinch_drake.station.sim import make_sim_station


def pushed(scenario, *pulses, recovery_timeout=5.0):
    return dc.replace(scenario, perturbation=PerturbationConfig(list(pulses), recovery_timeout))


def test_pulses_reach_the_plant_at_their_times_with_their_magnitudes():
    scenario = pushed(load_scenario("sim_cube"),
                      PulseConfig(start=0.02, magnitude=0.5, duration=0.01, direction=[0, 1, 1]),
                      PulseConfig(start=0.04, magnitude=2.0, duration=0.005, direction=[0, 0, -3],
                                  finger=1, body="link2"))
    loop = build_closed_loop(resolve(scenario))
    diagram = loop.diagram
    simulator = make_simulator(loop)
    plant = diagram.GetSubsystemByName("station").GetSubsystemByName("plant")
    pushes = {}
    for t in (0.0195, 0.0205, 0.0295, 0.0305, 0.0405, 0.0445, 0.0455):
        simulator.AdvanceTo(t)
        applied = plant.get_applied_spatial_force_input_port().Eval(
            plant.GetMyContextFromRoot(simulator.get_context()))
        # The spin friction only applies torques; a push is the one force.
        pushes[t] = [(plant.get_body(f.body_index), f.F_Bq_W.translational())
                     for f in applied if np.any(f.F_Bq_W.translational())]
    assert pushes[0.0195] == pushes[0.0305] == pushes[0.0455] == []
    for t in (0.0205, 0.0295):
        ((body, force),) = pushes[t]
        assert body.name() == "link3" and plant.GetModelInstanceName(body.model_instance()) == \
            "finger2"
        np.testing.assert_allclose(force, 0.5 * np.array([0, 1, 1]) / np.sqrt(2), rtol=1e-12)
    for t in (0.0405, 0.0445):
        ((body, force),) = pushes[t]
        assert (body.name(), plant.GetModelInstanceName(body.model_instance())) == \
            ("link2", "finger1")
        np.testing.assert_allclose(force, [0, 0, -2.0], rtol=1e-12)


def log_of_speeds(scenario, t, speed):
    """A log whose eight joints all move at ``speed`` (the rest of the signals unused)."""
    x = np.vstack([np.zeros((8, t.size)), np.tile(speed, (8, 1))])
    return SimulationLog(resolve(scenario), t, {"finger_state": x}, wall_time_s=1.0,
                         station_kind="sim", plant=None)


def test_recovery_is_the_time_after_each_pulse_until_the_joints_stay_still():
    scenario = load_scenario("sim_cube")
    pulses = [PulseConfig(start=1.0, duration=0.2), PulseConfig(start=5.0, duration=0.2)]
    t = np.arange(0.0, 9.0, 0.002)
    # Decaying from each pulse's end at 1 decade per second from 1 rad/s: below 1e-3 after 3 s.
    speed = np.where(t < 1.2, 1e-5, 10.0 ** -(t - 1.2))
    speed = np.where(t >= 5.2, 10.0 ** -(t - 5.2), speed)
    speed[(t > 3.0) & (t < 3.1)] = 0.01  # a second wobble after the first pulse, then still
    log = log_of_speeds(scenario, t, speed)
    first, second = _recovery(log, pulses, threshold=1e-3, timeout=2.5)
    assert first["recovery_time_s"] == pytest.approx(3.0, abs=0.003)
    assert first["recovered"] is False  # 3 s > timeout 2.5 s
    assert second["recovery_time_s"] == pytest.approx(3.0, abs=0.003)
    assert first["peak_joint_speed"] == pytest.approx(1.0, abs=0.01)
    # Still moving when the run ends: no recovery time at all.
    still_moving = log_of_speeds(scenario, t, np.where(t < 5.0, 1e-5, 0.1))
    assert _recovery(still_moving, pulses, 1e-3, 5.0)[1]["recovery_time_s"] is None
    # Still again 3 s after the second pulse, but it had let go of the object.
    broken = _recovery(log, pulses, 1e-3, 5.0, lost=5.1)
    assert broken[1]["broke_grasp"] and not broken[1]["recovered"] and broken[0]["recovered"]
    assert pulse_end(pulses[0]) == pytest.approx(1.2)


@pytest.mark.slow
def test_a_push_that_breaks_the_grasp_is_reported_and_fails(tmp_path, capsys):
    """10 N pulling finger 2 away from the cube (f_d = 4 N): the tip lets go; exit 1, the JSON
    and the figure say so."""
    path = tmp_path / "pull.yaml"
    path.write_text("object:\n  shape: cube\ninitial:\n  tip1: [-0.04, 0.001, 0.012]\n"
                    "  tip2: [0.04, -0.001, -0.010]\nperturbation:\n  pulses:\n"
                    "    - {start: 0.1, magnitude: 10.0, duration: 0.1, direction: [1, 0, 0]}\n")
    report, figure = tmp_path / "r.json", tmp_path / "r.png"
    code = main(["experiment", "perturbation", str(path), "--duration", "0.35",
                 "--json", str(report), "--plot", str(figure)])
    assert code == EXIT_FAILED
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "the grasp broke: a fingertip lost contact" in err[0]
    r = json.loads(report.read_text())
    assert r["verdict"] == "FAIL" and r["grasp_broken"] is True
    assert 0.1 < r["contact_lost_at_s"] < 0.25
    assert r["recovered"] == [False] and r["pulses"][0]["broke_grasp"] is True
    assert r["pulses"][0]["peak_joint_speed"] > 1.0
    assert figure.stat().st_size > 10_000


def test_contact_normal_forces_are_the_contact_results_along_their_own_normals():
    scenario = load_scenario("sim_cube")
    loop = build_closed_loop(resolve(scenario))
    diagram = loop.diagram
    simulator = make_simulator(loop)
    simulator.AdvanceTo(0.05)
    station = diagram.GetSubsystemByName("station")
    context = station.GetMyContextFromRoot(simulator.get_context())
    results = station.GetOutputPort("contact_results").Eval(context)
    plant = station.GetSubsystemByName("plant")
    inspector = station.GetOutputPort("query_object").Eval(context).inspector()
    expected = {}
    for k in range(results.num_point_pair_contacts()):
        info = results.point_pair_contact_info(k)
        pair = info.point_pair()
        bodies = [plant.GetBodyFromFrameId(inspector.GetFrameId(g))
                  for g in (pair.id_A, pair.id_B)]
        (tip,) = [b for b in bodies if b.name() != "object"]
        # Whichever body is the object, the force on it along the normal that pushes it.
        expected[plant.GetModelInstanceName(tip.model_instance())] = \
            info.contact_force() @ -pair.nhat_BA_W
    normal = station.GetOutputPort("contact_truth.contact_normal_forces").Eval(context)
    assert normal == pytest.approx([expected["finger1"], expected["finger2"]], rel=1e-12)
    # On the cube's faces the contact normals are the faces' (the closest-point n_z), up to the
    # cube's turn within a plant step (the contact results are the step's).
    frames = station.GetOutputPort("contact_truth.contact_frames").Eval(context)
    n_z = [contact_frames.normal(frames[6 * i:6 * i + 3], frames[6 * i + 3:6 * i + 6])
           for i in range(2)]
    forces = station.GetOutputPort("contact_truth.contact_forces").Eval(context).reshape(2, 3)
    assert normal == pytest.approx([forces[i] @ n_z[i] for i in range(2)], rel=1e-3)
    assert np.all(normal > 1.0) and np.all(normal <= np.linalg.norm(forces, axis=1))


@pytest.mark.slow
def test_a_heavy_cube_on_slippery_tips_slips_at_the_friction_cone():
    """300 g in tips of friction 0.2 squeezed with 4 N: the weight (2.9 N) exceeds what the two
    cones carry (1.6 N), so the tips slide, with |f_t|/f_n at mu; the model's 2.1 g cube with
    friction 1 sits well inside the cones and does not slip."""
    scenario = load_scenario("sim_cube")
    slippery = dc.replace(scenario, contact=dc.replace(scenario.contact, friction=0.2))
    config = payload.PayloadConfig(duration=0.25)
    heavy = payload.payload_trial(slippery, 0.3, 4.0, config)
    assert heavy["slip_detected"] and heavy["failure"] == "slip" and not heavy["held"]
    assert heavy["max_friction_ratio"] >= 0.95 * 0.2  # the cone's edge
    light = payload.payload_trial(scenario, 0.0021, 4.0, config)
    assert not light["slip_detected"] and light["max_friction_ratio"] < 0.6
    assert light["contact_lost_at_s"] is None


def test_payload_bisection_brackets_the_heaviest_mass_held(monkeypatch):
    def trial(scenario, mass, f_d, config):
        return {"mass_kg": mass, "f_d_N": f_d, "held": mass < 0.1,
                "failure": None if mass < 0.1 else "drop"}

    settled = {"converged": True, "force_error_rel": 0.0, "parallel_angle_deg": 0.0,
               "final_joint_speed_max": 0.0}
    monkeypatch.setattr(payload, "payload_trial", trial)
    monkeypatch.setattr(payload, "settled_grasp", lambda s, f_d, config: (s, settled))
    scenario = load_scenario("sim_cube")
    config = payload.PayloadConfig(tolerance=0.02)
    result = payload.find_payload(scenario, 4.0, config)
    assert result["heaviest_held_kg"] < 0.1 <= result["lightest_failed_kg"]
    assert result["lightest_failed_kg"] / result["heaviest_held_kg"] <= 1.02
    assert result["first_failure"] == "drop"
    assert len(result["trials"]) <= payload.bisection_trials(scenario, 4.0, config)
    assert result["friction_limit_kg"] == pytest.approx(2 * 4.0 / 9.81)


def test_soft_and_heavy_object_options_reach_the_plant():
    scenario = load_scenario("grasp_brain")
    scenario.object.mass = 0.05
    scenario.gravity, scenario.gravity_on_fingers = True, False
    station = make_sim_station(resolve(scenario)).diagram
    plant = station.GetSubsystemByName("plant")
    context = plant.CreateDefaultContext()
    obj = plant.GetBodyByName("object")
    assert plant.CalcTotalMass(context, [obj.model_instance()]) == pytest.approx(0.05)
    inspector = station.GetSubsystemByName("scene_graph").model_inspector()
    (geometry,) = plant.GetCollisionGeometriesForBody(obj)
    props = inspector.GetProximityProperties(geometry)
    assert props.GetProperty("material", "point_contact_stiffness") == 1000.0
    assert props.GetProperty("material", "hunt_crossley_dissipation") == 20.0
    assert props.GetProperty("hydroelastic", "hydroelastic_modulus") == 5.0e4
    for finger in ("finger1", "finger2"):
        assert not plant.is_gravity_enabled(plant.GetModelInstanceByName(finger))
    assert plant.is_gravity_enabled(obj.model_instance())
    scenario.object.mass = 0.001  # lighter than the 2.1 g model
    with pytest.raises(ScenarioError, match="object.mass"):
        make_sim_station(resolve(scenario))


def user_error(capsys, *argv):
    assert main(list(argv)) == EXIT_USER_ERROR
    captured = capsys.readouterr()
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("pinch-drake: error: ") and not captured.out
    return lines[0]


@pytest.mark.parametrize("pulses, field", [(["--pulses", "1:2:0"], "pulses[0].duration"),
                                           (["--pulses", "1:2:-0.1"], "pulses[0].duration"),
                                           (["--pulses=-1:2:0.1"], "pulses[0].start"),
                                           (["--pulses", "1:-2:0.1"], "pulses[0].magnitude"),
                                           (["--pulses", "1:2"], "START:NEWTONS:SECONDS")])
def test_bad_pulses_are_one_line_errors(capsys, pulses, field):
    assert field in user_error(capsys, "experiment", "perturbation", *pulses)


def test_bad_perturbation_options_are_one_line_errors(capsys, tmp_path):
    assert "--recovery-timeout: needs a duration > 0 s" in user_error(
        capsys, "experiment", "perturbation", "--recovery-timeout", "-1")
    assert "pulses[1].start" in user_error(
        capsys, "experiment", "perturbation", "--pulses", "1:2:0.5", "1.2:1:0.1")
    assert "perturbation.pulses" in user_error(  # no grasp before it to compare with
        capsys, "experiment", "perturbation", "--pulses", "0:2:0.5")
    assert "perturbation.pulses[0].body" in user_error(
        capsys, "experiment", "perturbation", "sim_cube", "--pulses", "0.1:1:0.1", "--body",
        "thumb", "--duration", "0.2")
    path = tmp_path / "typo.yaml"
    path.write_text("perturbation:\n  pulses:\n    - {start: 1.0, magnitud: 2.0}\n")
    assert "magnitud" in user_error(capsys, "experiment", "perturbation", str(path))
    assert "--fd" in user_error(capsys, "experiment", "payload", "--fd", "4", "0")


def test_pulse_and_object_fields_are_validated():
    scenario = load_scenario("sim_cube")
    for perturbation, field in (
            (PerturbationConfig([PulseConfig(direction=[0, 0, 0])]), "direction"),
            (PerturbationConfig([PulseConfig(finger=3)]), "finger"),
            (PerturbationConfig([], recovery_timeout=0.0), "recovery_timeout")):
        with pytest.raises(ScenarioError, match=field):
            validate(dc.replace(scenario, perturbation=perturbation))
    for change, field in ((dict(mass=0.0), "object.mass"),
                          (dict(point_stiffness=-1.0), "object.point_stiffness"),
                          (dict(dissipation=-1.0), "object.dissipation")):
        bad = copy.deepcopy(scenario)
        bad.object = dc.replace(bad.object, **change)
        with pytest.raises(ScenarioError, match=field):
            validate(bad)
