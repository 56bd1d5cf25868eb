"""Bad input to `pinch-drake simulate`: a user error is exit 2 and one stderr line naming the field or
file; a simulation that blows up is exit 1, one line, and no --json file. No tracebacks."""

import contextlib
import io
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from pinch_drake.cli import main
from pinch_drake.resources import ResourceError, model_path

EXIT_USER_ERROR = 2
EXIT_FAILED = 1


def cli() -> str:
    beside = Path(sys.executable).parent / "pinch-drake"
    return str(beside) if beside.exists() else shutil.which("pinch-drake")


def console(*args, cwd=None, duration="0.01"):
    """`pinch-drake simulate` as a process: the console script a user runs."""
    return subprocess.run([cli(), "simulate", *args, "--duration", duration], cwd=cwd,
                          capture_output=True, text=True, timeout=120)


def simulate(*args, duration="0.01"):
    """`pinch-drake simulate` called in this process (cli.main), its exit code and output in the
    shape of a finished process."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["simulate", *args, "--duration", duration])
    return subprocess.CompletedProcess(args, code, out.getvalue(), err.getvalue())


def scenario_file(tmp_path, text, name="bad.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def assert_one_line_error(result, code, *names):
    lines = result.stderr.strip().splitlines()
    assert result.returncode == code, result.stderr
    assert "Traceback" not in result.stderr
    assert len(lines) == 1, result.stderr
    assert lines[0].startswith("pinch-drake: ")
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


def assert_user_error(result, *names):
    line = assert_one_line_error(result, EXIT_USER_ERROR, *names)
    assert line.startswith("pinch-drake: error: ")
    assert result.stdout == ""


def test_unknown_yaml_key_is_named(tmp_path):
    """A misspelt key (controller.f_dd) is rejected, naming the key and the file."""
    path = scenario_file(tmp_path, "controller:\n  f_dd: 3.0\n")
    assert_user_error(simulate(str(path)), "f_dd", path.name)


@pytest.mark.parametrize("f_d", ["0.0", "-1.0"])
def test_non_positive_grasp_force_is_rejected(tmp_path, f_d):
    """controller.f_d <= 0 is a user error naming controller.f_d."""
    path = scenario_file(tmp_path, f"controller:\n  f_d: {f_d}\n")
    assert_user_error(simulate(str(path)), "controller.f_d", path.name)


def test_negative_damping_is_rejected(tmp_path):
    """A negative K_v gain is a user error naming controller.K_v."""
    path = scenario_file(tmp_path, "controller:\n  K_v: [0.07, -0.01, 0.07, 0.07]\n")
    assert_user_error(simulate(str(path)), "controller.K_v")


def test_unreachable_initial_tip_target_is_rejected(tmp_path):
    """Tip targets on an object placed 0.3 m above the hand cannot be reached: names initial.tip1.

    (A far-off target such as tip1 [-0.5, 0, 0] next to a reachable object is not an error: the
    target is first moved onto the object surface, see InitialConfig.)
    """
    path = scenario_file(tmp_path, "object:\n  position: [0.0, 0.0, 0.3]\n"
                                   "initial:\n  tip1: [-0.04, 0.0, 0.3]\n  tip2: [0.04, 0.0, 0.3]\n")
    assert_user_error(simulate(str(path)), "initial.tip1", "unreachable")


def test_missing_scenario_file_is_named(tmp_path):
    """A scenario path that does not exist is a user error naming it."""
    assert_user_error(console(str(tmp_path / "nope.yaml")), "nope.yaml", "not found")


def test_unknown_scenario_name_lists_the_bundled_ones():
    """A bundled name that does not exist is a user error naming it and listing sim_cube."""
    assert_user_error(simulate("sim_no_such_scenario"), "sim_no_such_scenario", "sim_cube")


def test_unknown_object_shape_is_rejected(tmp_path):
    """object.shape outside cube/trapezoid/sphere is a user error naming the field and the shape."""
    path = scenario_file(tmp_path, "object:\n  shape: pyramid\n")
    assert_user_error(simulate(str(path)), "object.shape", "pyramid")


def test_missing_model_file_raises_resource_error_naming_it():
    """model_path of a model that is not bundled raises ResourceError naming the file."""
    with pytest.raises(ResourceError, match="nope.sdf"):
        model_path("sdf/nope.sdf")


def test_diverging_simulation_exits_1_and_writes_no_json(tmp_path):
    """An object placed at 1e200 m makes the controller's torques non-finite at the first step:
    exit 1, one line saying 'diverged', no --json file."""
    path = scenario_file(tmp_path, "object:\n  position: [1.0e+200, 0, 0]\n"
                                   "initial:\n  q: [0, 0, 0.9, 0.65, 0, 0, 0.9, 0.65]\n")
    out = tmp_path / "metrics.json"
    result = console(str(path), "--json", str(out), duration="0.1")
    assert_one_line_error(result, EXIT_FAILED, "diverged", "no results written")
    assert not out.exists()
    assert list(tmp_path.glob(".metrics*")) == []


@pytest.mark.slow
def test_lost_contact_exits_1_and_writes_no_json(tmp_path):
    """A frictionless cube under gravity slides out of the grasp: exit 1, one line saying
    'lost contact', no --json file."""
    path = scenario_file(tmp_path, "gravity: true\ncontact:\n  friction: 0.0\n")
    out = tmp_path / "metrics.json"
    result = simulate(str(path), "--json", str(out), duration="0.3")
    assert_one_line_error(result, EXIT_FAILED, "lost contact", "no results written")
    assert not out.exists()


@pytest.mark.parametrize("yaml", ["initial:\n  tip1: [.nan, 0.0, 0.0]\n",
                                  "object:\n  position: [.nan, 0.0, 0.0]\n"])
def test_non_finite_number_is_a_user_error(tmp_path, yaml):
    """A NaN in a scenario vector is a user error, not a traceback."""
    field = yaml.split(":")[0]
    assert_user_error(simulate(str(scenario_file(tmp_path, yaml))), field)


def test_initial_joint_angles_from_yaml_are_loaded(tmp_path):
    """initial.q given in YAML (8 angles) loads as written, instead of a TypeError traceback."""
    from pinch_drake.scenario import load_scenario

    q = [0.0, 0.1, 0.2, 0.3, 0.0, 0.1, 0.2, 0.3]
    path = scenario_file(tmp_path, f"initial:\n  q: {q}\n")
    assert load_scenario(path).initial.q == q


def test_tip_target_far_from_the_object_is_rejected(tmp_path):
    """A tip target 0.46 m from the object cannot be 'moved onto' it: user error naming tip1."""
    path = scenario_file(tmp_path, "initial:\n  tip1: [-0.5, 0.0, 0.0]\n")
    assert_user_error(simulate(str(path)), "initial.tip1", "mm from a tip position")


def test_unstable_spin_friction_is_rejected(tmp_path):
    """K_s above the explicit-step limit of the object is a user error naming the field."""
    path = scenario_file(tmp_path, "contact:\n  spin_friction: 10.0\n")
    assert_user_error(simulate(str(path)), "contact.spin_friction")


def test_non_finite_state_is_reported_as_divergence():
    """A NaN in the plant state stops the run with SimulationError naming the non-finite state."""
    from pinch_drake.diagram import build_closed_loop
    from pinch_drake.scenario import load_scenario
    from pinch_drake.rig import resolve
    from pinch_drake.simulation import SimulationError, advance, make_simulator

    scenario = load_scenario("sim_cube")
    loop = build_closed_loop(resolve(scenario))
    diagram = loop.diagram
    simulator = make_simulator(loop)
    plant = diagram.GetSubsystemByName("station").GetSubsystemByName("plant")
    plant_context = plant.GetMyMutableContextFromRoot(simulator.get_mutable_context())
    # MultibodyPlant's setters refuse NaN: write the discrete state directly.
    plant_context.get_mutable_discrete_state_vector().SetAtIndex(plant.num_positions(), float("nan"))
    with pytest.raises(SimulationError, match="diverged at t = 0.000 s.*non-finite"):
        advance(simulator, 0.05, progress=False)
