"""verify-passivity: the appendix's energy balance, the equilibrium, the linearisation, and a
broken controller that makes the check fail."""

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from pinch_drake.analysis.linearization import linearize_at_equilibrium
from pinch_drake.analysis.passivity import DVDT_TOLERANCE, verify_passivity
from pinch_drake.cli import main
from pinch_drake.contact_frames import normal, unpack
from pinch_drake.control import PinchController, step_kernel
from pinch_drake.control.frame_error import ContactFrameError
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate
from pinch_drake.station.reference import station_state_from_plant_state

REPORT_KEYS = {"station", "V0", "V_end", "max_dVdt", "energy_residual_rel",
               "constraint_drift_max", "eig_max_real", "zero_eigs", "equilibrium"}


class FlippedDamping(PinchController):
    """Eq. (control) with the sign of -K_v q' flipped: the joints are driven, not damped."""

    def __init__(self, config, hand):
        super().__init__(config, hand)
        self._params[step_kernel.K_V:] *= -1.0


def cli(*args, timeout=300):
    return subprocess.run([sys.executable, "-m", "pinch_drake.cli", *args], capture_output=True,
                          text=True, stdin=subprocess.DEVNULL, timeout=timeout)


@pytest.fixture(scope="module")
def cube():
    return verify_passivity(load_scenario("sim_cube"), "reference", 3.0, progress=False)


def test_reference_cube_passes(cube):
    r = cube.report
    assert cube.passed, cube.reasons
    assert REPORT_KEYS <= r.keys()
    assert r["energy_residual_rel"] <= 1e-4 and r["max_dVdt"] <= DVDT_TOLERANCE
    assert r["constraint_drift_max"] <= 1e-6
    assert r["eig_max_real"] <= 1e-6
    assert r["zero_eigs"] == r["equilibrium_manifold_dim"] > 0
    assert r["V_end"] < r["V0"] - 0.9 * r["dissipated_J"]
    eq = r["equilibrium"]
    assert eq["parallel_angle_deg"] <= 0.1 and eq["force_error_rel"] <= 0.01
    assert eq["beta_residual_deg"] <= 0.1


def test_dissipation_meter_agrees_with_the_logged_joint_speeds(cube):
    """int W_joint from the meter against a trapezoidal integral of K_v q'^2 over the log."""
    log = cube.log
    v = log.signals["finger_state"][log.rig.hand.num_joints:]
    K_v = np.tile(log.scenario.controller.K_v, 2)
    integral = np.trapezoid(K_v @ v**2, log.t)
    assert log.signals["energy"][2, -1] == pytest.approx(integral, rel=1e-2)
    assert np.all(cube.energy.W >= -1e-12)


@pytest.mark.slow
def test_flipped_damping_fails_with_a_reason():
    result = verify_passivity(load_scenario("sim_cube"), "reference", 0.2, progress=False,
                              make_controller=FlippedDamping)
    assert not result.passed
    assert any(reason.startswith("V increased") for reason in result.reasons), result.reasons
    assert result.report["eig_max_real"] > 1.0


def test_linearisation_sees_the_flipped_damping(cube):
    """The same equilibrium (damping does not move it) is unstable with the sign flipped."""
    log = cube.log
    x = station_state_from_plant_state(log.rig, log.signals["plant_state"][:, -1])
    rolling = log.signals["rolling_angles"][:, -1]
    good = linearize_at_equilibrium(log.rig, x, rolling)
    bad = linearize_at_equilibrium(log.rig, x, rolling, FlippedDamping)
    assert good.eig_max_real <= 1e-6 and bad.eig_max_real > 1.0
    assert good.equilibrium_residual < 1e-6 and bad.equilibrium_residual < 1e-6


@pytest.mark.slow
def test_sim_station_creates_no_energy():
    """With compliant tips V alone is not monotone; V plus the tips' elastic energy is."""
    result = verify_passivity(load_scenario("sim_cube"), "sim", 1.0, progress=False)
    contact = result.report["contact"]
    assert contact["energy_created_rel"] <= 1e-4
    assert contact["max_dVdt_with_elastic"] <= DVDT_TOLERANCE
    assert contact["elastic_energy_max_J"] > 1e-5
    assert abs(contact["unaccounted_J"]) <= 1e-4 * result.report["V0"]
    assert result.report["max_dVdt"] > DVDT_TOLERANCE  # what the elastic term accounts for
    assert all(reason.startswith("equilibrium not reached") for reason in result.reasons)


def test_frame_error_turns_each_frame_about_its_t_y():
    scenario = load_scenario("sim_cube")
    frames = np.concatenate([[0, 0, -1], [0, 1, 0], [0, 0, 1], [0, -1, 0]]).astype(float)
    error = ContactFrameError([30.0, -15.0])
    context = error.CreateDefaultContext()
    error.get_input_port().FixValue(context, frames)
    out = error.get_output_port().Eval(context)
    t_x1, t_y1, t_x2, t_y2 = unpack(out)
    true = unpack(frames)
    assert np.allclose([t_y1, t_y2], [true[1], true[3]])
    assert math.degrees(math.acos(t_x1 @ true[0])) == pytest.approx(30.0)
    assert math.degrees(math.acos(t_x2 @ true[2])) == pytest.approx(15.0)
    # Right-handed, and turned the right way about t_y: n_z' = R(t_y, e) n_z.
    assert np.allclose(normal(t_x1, t_y1), math.cos(math.radians(30)) * normal(*true[:2])
                       + math.sin(math.radians(30)) * true[0])
    assert scenario.controller.frame_error_deg == [0.0, 0.0]


@pytest.mark.slow
def test_cli_reports_fail_with_exit_1_and_writes_the_figures(tmp_path):
    out = tmp_path / "p.json"
    run = cli("verify-passivity", "sim_cube", "--duration", "0.3", "--json", str(out))
    assert run.returncode == 1, run.stderr
    assert "FAIL: equilibrium not reached" in run.stdout
    report = json.loads(out.read_text())
    assert REPORT_KEYS <= report.keys() and report["verdict"] == "FAIL"
    assert report["energy_residual_rel"] <= 1e-4  # passive all along, just not settled yet


@pytest.mark.parametrize("setting, field", [
    ("controller:\n  f_d: 0.0\n", "controller.f_d"),
    ("initial:\n  q: [0, 0, 0.9, 0.65, 0, 0, 0.9, 0.65]\n", "from the object's surface"),
])
def test_cli_bad_input_is_one_line(tmp_path, setting, field):
    scenario = tmp_path / "bad.yaml"
    scenario.write_text("name: bad\n" + setting)
    run = cli("verify-passivity", str(scenario), "--duration", "0.1", "--json",
              str(tmp_path / "out.json"))
    assert run.returncode == 2
    assert field in run.stderr and len(run.stderr.strip().splitlines()) == 1, run.stderr
    assert not (tmp_path / "out.json").exists()


@pytest.mark.slow
def test_frame_error_experiment_compares_two_equilibria(tmp_path):
    out, plot = tmp_path / "e.json", tmp_path / "e.png"
    run = cli("experiment", "frame-error", "--duration", "0.3", "--json", str(out), "--plot",
              str(plot))
    assert run.returncode == 1, run.stderr  # 0.3 s is too short to settle
    report = json.loads(out.read_text())
    assert report["errors_deg"] == [-30.0, -15.0]
    assert report["without_error"]["scenario"] == report["with_error"]["scenario"]
    assert report["equilibrium_shift"]["object_position_mm"] > 0
    assert report["with_error"]["energy_residual_rel"] <= 1e-4  # still passive with the error
    assert plot.stat().st_size > 20_000


def _object_sdf(folder, name: str, vertices, faces) -> None:
    """An object file as a user writes one: an OBJ mesh declared convex in an SDF, a scenario."""
    with open(folder / f"{name}.obj", "w") as f:
        f.writelines(f"v {x:g} {y:g} {z:g}\n" for x, y, z in vertices)
        f.writelines("f " + " ".join(str(k + 1) for k in face) + "\n" for face in faces)
    (folder / f"{name}.sdf").write_text(f"""<?xml version="1.0"?>
<sdf version="1.9" xmlns:drake="http://drake.mit.edu"><model name="{name}"><link name="object">
<inertial><mass>0.0021</mass><inertia><ixx>1e-7</ixx><iyy>1e-7</iyy><izz>1e-7</izz>
<ixy>0</ixy><ixz>0</ixz><iyz>0</iyz></inertia></inertial>
<collision name="c"><geometry><mesh><uri>{name}.obj</uri><drake:declare_convex/></mesh>
</geometry></collision></link></model></sdf>""")
    (folder / f"{name}.yaml").write_text(f"name: {name}\nobject:\n  shape: {name}.sdf\n")


def test_non_convex_and_degenerate_objects_are_one_line_errors(tmp_path, capsys):
    L = [(0, 0), (2, 0), (2, 1), (1, 1), (1, 2), (0, 2)]
    prism = [(0.02 * x - 0.02, 0.02 * y - 0.02, 0.02 * z - 0.01) for z in (0, 1) for x, y in L]
    sides = [[k, (k + 1) % 6, (k + 1) % 6 + 6, k + 6] for k in range(6)]
    _object_sdf(tmp_path, "l_prism", prism, [[5, 4, 3, 2, 1, 0], list(range(6, 12))] + sides)
    _object_sdf(tmp_path, "flat", [(0, 0, 0), (0.02, 0, 0), (0, 0.02, 0), (0.02, 0.02, 0)],
                [[0, 1, 3, 2]])
    for name, reason in (("l_prism", "not convex"), ("flat", "degenerate")):
        for command in ("verify-passivity", "simulate"):
            code = main([command, str(tmp_path / f"{name}.yaml"), "--duration", "0.1"])
            captured = capsys.readouterr()
            assert code == 2, captured.err
            lines = captured.err.strip().splitlines()
            assert len(lines) == 1 and f"object.shape: {name}.sdf" in lines[0] and reason in lines[0]


@pytest.mark.slow
def test_the_ellipsoid_is_grasped_on_both_stations():
    reference = verify_passivity(load_scenario("sim_ellipsoid"), "reference", 0.5, progress=False)
    sim = verify_passivity(load_scenario("sim_ellipsoid"), "sim", 0.5, progress=False)
    assert reference.report["energy_residual_rel"] <= 1e-4
    assert reference.report["constraint_drift_max"] <= 1e-6
    # Not the 1e-4 of the paper's shapes: the ellipsoid-sphere penetration that the elastic energy
    # is computed from is FCL's iterative estimate (1.2e-3 V0 measured at 0.5 s).
    assert sim.report["contact"]["energy_created_rel"] <= 5e-3
    for result in (reference, sim):
        eq = result.equilibrium
        assert eq.parallel_angle_deg[1] >= 5.0  # the start is not antipodal
        assert eq.parallel_angle_deg[-1] < 0.5 * eq.parallel_angle_deg[1]
        assert eq.force_error_rel[-1] < 0.2


@pytest.mark.slow
def test_frame_errors_about_t_y_are_invisible_to_a_planar_grasp():
    """Why the robustness run's outcome hangs on the start being out of plane (README,
    "Fig. sysfp090err"): with every tip, normal and t1t2 in the x-z plane, the mirror frames have
    t_y = +-H_y whatever the normals, psi' = t_x.w = 0, and eq. (control) never reads t_x; so
    the -30 / -15 deg errors leave the run unchanged. Out of plane (tip y = +-1 mm) they do not."""
    runs = {}
    for y in (0.0, 0.001):
        for errors in ([0.0, 0.0], [-30.0, -15.0]):
            scenario = load_scenario("sim_trapezoid")
            scenario.initial.tip1[1], scenario.initial.tip2[1] = y, -y
            scenario.controller.frame_error_deg = errors
            runs[y, errors[0]] = simulate(scenario, 0.5, progress=False, station_kind="reference")
    planar = [runs[0.0, e].signals["finger_state"] for e in (0.0, -30.0)]
    spatial = [runs[0.001, e].signals["finger_state"] for e in (0.0, -30.0)]
    assert np.abs(planar[1] - planar[0]).max() < 1e-9
    assert np.abs(spatial[1] - spatial[0]).max() > 1e-5
