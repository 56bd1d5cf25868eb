"""`pinch-drake sweep`: specs, the new objects and frame noise, resumable runs, pool vs Dask."""

import json
import math
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from pydrake.common.yaml import yaml_load_typed
from pydrake.systems.analysis import Simulator

from pinch_drake import contact_frames
from pinch_drake.control.frame_error import ContactFrameError
from pinch_drake.scenario import Scenario, ScenarioError
from pinch_drake.convex import Cylinder
from pinch_drake.object_model import load_object_model
from pinch_drake.sweep.polytope import mass_properties, random_hull, write_polytope
from pinch_drake.sweep.spec import SIGMA_PER_MAE, WIDE_NETWORK_MAE_DEG, expand, load_spec

ROOT = Path(__file__).resolve().parent.parent
EXIT_USER_ERROR = 2
POLYTOPE = dict(vertices=16, radius=0.032, min_radius_ratio=0.85, mass=0.0021)
# A small sweep of very short runs (0.2 s at a 1 ms plant step): 2 objects x 2 noise levels x 2
# samples, f_d drawn per sample.
SMALL = """base: sim_cube
duration: 0.2
plant_time_step: 0.001
grid:
  object: [cube, polytope]
  tactile_noise: [0.0, 2.0]
monte_carlo:
  samples: 2
  seed: 5
  tip_jitter: 0.002
  f_d: [3.0, 5.0]
"""


def cli() -> str:
    beside = Path(sys.executable).parent / "pinch-drake"
    return str(beside) if beside.exists() else shutil.which("pinch-drake")


def sweep(*args, **kwargs):
    return subprocess.run([cli(), "sweep", *args], capture_output=True, text=True, timeout=300,
                          **kwargs)


def spec_file(tmp_path, text, name="spec.yaml"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_cylinder_closest_point_matches_a_dense_surface_sampling():
    """Outside and inside, against the nearest of 60 000 surface points (side and caps)."""
    cylinder = Cylinder(0.024, 0.048)
    rng = np.random.default_rng(0)
    a, z = rng.uniform(0, 2 * np.pi, 40000), rng.uniform(-0.024, 0.024, 40000)
    side = np.column_stack([0.024 * np.cos(a), 0.024 * np.sin(a), z])
    r, b = 0.024 * np.sqrt(rng.uniform(0, 1, 20000)), rng.uniform(0, 2 * np.pi, 20000)
    caps = np.column_stack([r * np.cos(b), r * np.sin(b), np.where(b < np.pi, 0.024, -0.024)])
    surface = np.vstack([side, caps])
    for p in rng.uniform(-0.05, 0.05, (60, 3)):
        c, n, d = cylinder.closest(p)
        nearest = np.min(np.linalg.norm(surface - p, axis=1))
        inside = math.hypot(p[0], p[1]) < 0.024 and abs(p[2]) < 0.024
        assert abs(abs(d) - nearest) < 1.5e-4 and (d < 0) == inside
        assert np.linalg.norm(c - p) == pytest.approx(abs(d), abs=1e-12)
        assert np.linalg.norm(n) == pytest.approx(1.0)
        if not inside:
            assert np.allclose(n, (p - c) / d)


def test_bundled_cylinder_loads_as_a_cylinder():
    model = load_object_model("cylinder")
    assert isinstance(model.shape, Cylinder)
    assert model.mass == pytest.approx(0.0021)
    assert np.allclose(np.diag(model.inertia), [7.056e-7, 7.056e-7, 6.048e-7])


def test_mass_properties_reproduce_the_trapezoids():
    """The tetrahedron sum on the trapezoid's mesh gives the inertia its SDF file states."""
    lines = [line.split() for line in (ROOT / "models/sdf/trapezoid_prism.obj").read_text()
             .splitlines()]
    vertices = np.array([[float(x) for x in f[1:]] for f in lines if f and f[0] == "v"])
    faces = [[int(x) - 1 for x in f[1:]] for f in lines if f and f[0] == "f"]
    triangles = np.array([[face[0], face[k], face[k + 1]] for face in faces
                          for k in range(1, len(face) - 1)])
    com, inertia = mass_properties(vertices, triangles, 0.0021)
    assert np.linalg.norm(com) < 1e-7  # the OBJ's origin is the centroid
    assert np.allclose(inertia, load_object_model("trapezoid").inertia, rtol=1e-4, atol=1e-12)


def test_random_polytope_is_deterministic_by_seed(tmp_path):
    a = write_polytope(3, tmp_path / "a", **POLYTOPE)
    b = write_polytope(3, tmp_path / "b", **POLYTOPE)
    c = write_polytope(4, tmp_path / "c", **POLYTOPE)
    for suffix in (".sdf", ".obj"):
        assert a.with_suffix(suffix).read_bytes() == b.with_suffix(suffix).read_bytes()
        assert a.with_suffix(suffix).read_bytes() != c.with_suffix(suffix).read_bytes()
    model = load_object_model(str(a))  # convex, one body, frame at the centre of mass
    assert model.mass == pytest.approx(0.0021)
    points, _ = random_hull(3, **{k: POLYTOPE[k] for k in ("vertices", "radius",
                                                           "min_radius_ratio")})
    assert np.linalg.norm(points, axis=1).max() <= 0.032 + 1e-12
    assert np.linalg.norm(points, axis=1).min() >= 0.85 * 0.032 - 1e-12


def test_frame_noise_is_seeded_held_and_of_the_requested_size():
    """Tilts about t_x and t_y, redrawn every period and held in between, standard deviations
    as asked, the frames still orthonormal; the same seed draws the same tilts."""
    sigma = [2.0, 4.0, 1.0, 3.0]
    frames = np.concatenate([[0, 0, -1], [0, 1, 0], [0, 0, 1], [0, -1, 0]]).astype(float)

    def tilts(seed, period=0.01, steps=400):
        system = ContactFrameError([0.0, 0.0], sigma, period, seed)
        simulator = Simulator(system)
        context = simulator.get_mutable_context()
        system.get_input_port().FixValue(context, frames)
        out = []
        for k in range(steps):
            simulator.AdvanceTo(k * period + 0.5 * period)
            mid = system.get_output_port().Eval(context).copy()
            simulator.AdvanceTo(k * period + 0.9 * period)
            assert np.array_equal(mid, system.get_output_port().Eval(context))  # held
            t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(mid)
            row = []
            for (t_x, t_y), (x0, y0) in (((t_x1, t_y1), (frames[:3], frames[3:6])),
                                         ((t_x2, t_y2), (frames[6:9], frames[9:]))):
                F = np.column_stack([t_x, t_y, contact_frames.normal(t_x, t_y)])
                assert np.allclose(F.T @ F, np.eye(3))
                R = np.column_stack([x0, y0, contact_frames.normal(x0, y0)]).T @ F
                row += [math.degrees(math.atan2(R[2, 1], R[1, 1])),
                        math.degrees(math.atan2(R[0, 2], R[0, 0]))]
            out.append(row)
        return np.array(out)

    a = tilts(seed=7)
    assert np.array_equal(a, tilts(seed=7))
    assert not np.allclose(a, tilts(seed=8))
    assert np.allclose(a.std(axis=0), sigma, rtol=0.15)
    assert np.all(np.abs(a.mean(axis=0)) < 0.2 * np.array(sigma))
    assert len(np.unique(a[:, 0])) == len(a)  # a fresh draw every period


def test_sweep_noise_defaults_are_the_measured_tactile_errors():
    """tactile_noise 1 means the wide-range networks' held-out MAE (benchmarks/results)."""
    measured = []
    for sensor in (1, 2):
        mae = json.loads((ROOT / f"benchmarks/results/tactile_evaluate_sensor{sensor}_wide.json")
                         .read_text())["mae"]
        measured += [mae["roll_deg"], mae["pitch_deg"]]
    assert np.allclose(WIDE_NETWORK_MAE_DEG, measured, atol=1e-4)


def test_spec_expands_the_grid_times_the_samples_with_stable_ids(tmp_path):
    spec, base = load_spec(spec_file(tmp_path, SMALL))
    tasks = expand(spec, base, tmp_path / "objects")
    assert len(tasks) == 2 * 2 * 2
    assert len({t.run_id for t in tasks}) == len(tasks)
    assert [t.run_id for t in expand(*load_spec(tmp_path / "spec.yaml"), tmp_path)] == \
        [t.run_id for t in tasks]  # ids do not depend on where the objects are written
    for t in tasks:
        assert 3.0 <= t.params["f_d"] <= 5.0 and t.params["seed"] in (5, 6)
    by_sample = {}
    for t in tasks:  # the same sample draws the same f_d at every grid point
        by_sample.setdefault(t.params["sample"], set()).add(t.params["f_d"])
    assert all(len(v) == 1 for v in by_sample.values()) and len(by_sample) == 2
    noisy = [t for t in tasks if t.params["tactile_noise"] == 2.0][0]
    scenario = yaml_load_typed(schema=Scenario, data=noisy.scenario_yaml)
    assert np.allclose(scenario.controller.frame_noise_deg,
                       2 * SIGMA_PER_MAE * np.array(WIDE_NETWORK_MAE_DEG))
    assert scenario.initial.tip_jitter == 0.002 and scenario.plant.time_step == 0.001
    longer = spec_file(tmp_path, SMALL.replace("duration: 0.2", "duration: 0.3"), "b.yaml")
    assert not {t.run_id for t in expand(*load_spec(longer), tmp_path)} & \
        {t.run_id for t in tasks}


@pytest.mark.parametrize("text, field", [
    ("grid:\n  f_dd: [1.0]\n", "f_dd"),
    ("grid:\n  f_d: abc\n", "grid.f_d"),
    ("grid:\n  f_d: [-1.0]\n", "grid.f_d"),
    ("grid:\n  object: [torus]\n", "grid.object"),
    ("monte_carlo:\n  K_v: [0.2, 0.1]\n", "monte_carlo.K_v"),
    ("grid:\n  friction: [0.5]\nmonte_carlo:\n  friction: [0.2, 1.0]\n", "monte_carlo.friction"),
    ("monte_carlo:\n  samples: 0\n", "monte_carlo.samples"),
    ("base: no_such_scenario\n", "base"),
    ("duration: -1\n", "duration"),
])
def test_bad_spec_names_the_field(tmp_path, text, field):
    with pytest.raises(ScenarioError) as e:
        load_spec(spec_file(tmp_path, text))
    assert field in str(e.value) and "spec.yaml" in str(e.value)
    assert "\n" not in str(e.value)


def test_bad_spec_on_the_command_line_is_one_line_and_exit_2(tmp_path):
    path = spec_file(tmp_path, "grid:\n  f_d: [0.0]\n")
    result = sweep(str(path), "--out", str(tmp_path / "out"))
    assert result.returncode == EXIT_USER_ERROR, result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert line.startswith("pinch-drake: error: ") and "grid.f_d" in line
    assert "Traceback" not in result.stderr and result.stdout == ""
    assert not (tmp_path / "out").exists()


def _records(out: Path) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in (out / "runs").glob("*.json")}


def _without_wall_times(record: dict) -> dict:
    return {k: v for k, v in record.items() if k != "timing"}


@pytest.mark.slow
def test_dask_cluster_gives_the_same_metrics_as_the_process_pool(tmp_path):
    """The same sweep on a loopback LocalCluster and on a 2-process pool: identical records
    (wall times aside), and a summary with its table, CSVs and figures."""
    from distributed import LocalCluster

    path = spec_file(tmp_path, SMALL)
    pool = sweep(str(path), "--workers", "2", "--out", str(tmp_path / "pool"), "--json",
                 str(tmp_path / "pool.json"))
    assert pool.returncode == 0, pool.stderr
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address=None) as cluster:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        dask = sweep(str(path), "--scheduler", cluster.scheduler_address, "--out",
                     str(tmp_path / "dask"))
    assert dask.returncode == 0, dask.stderr
    a, b = _records(tmp_path / "pool"), _records(tmp_path / "dask")
    assert len(a) == 8 and a.keys() == b.keys()
    for run_id in a:
        assert _without_wall_times(a[run_id]) == _without_wall_times(b[run_id])
    statuses = {r["status"] for r in a.values()}
    assert statuses <= {"converged", "not_converged", "contact_lost", "diverged", "error"}
    assert all(r["metrics"] is not None for r in a.values() if r["status"] == "not_converged")
    summary = json.loads((tmp_path / "pool.json").read_text())
    assert summary["runs"] == 8 and sum(summary["status"].values()) == 8
    assert set(summary["factors"]) >= {"object", "f_d", "tactile_noise"}
    assert summary["invocation"]["ran"] == 8 and summary["invocation"]["skipped"] == 0
    assert "sweep spec: 8 runs" in pool.stdout and "tactile noise [x MAE]" in pool.stdout
    for name in ("summary.md", "runs.csv", "factors.csv"):
        assert (tmp_path / "pool" / name).stat().st_size > 200, name
    assert len((tmp_path / "pool" / "runs.csv").read_text().splitlines()) == 9
    for name in ("factors.png", "failure_region.png"):
        assert (tmp_path / "pool" / name).stat().st_size > 20_000, name
    assert sorted(p.name for p in (tmp_path / "pool" / "objects").iterdir()) == \
        ["polytope_5.obj", "polytope_5.sdf", "polytope_6.obj", "polytope_6.sdf"]


@pytest.mark.slow
def test_killed_sweep_resumes_without_losing_or_repeating_runs(tmp_path):
    """SIGKILL to the sweep and its workers after some runs are saved; the rerun keeps every
    saved record as it was, runs exactly the others, and the sweep ends complete."""
    path = spec_file(tmp_path, SMALL.replace("samples: 2", "samples: 3"))
    out = tmp_path / "out"
    first = subprocess.Popen([cli(), "sweep", str(path), "--workers", "1", "--out", str(out)],
                             stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                             start_new_session=True)
    deadline = time.monotonic() + 240
    try:
        while len(list((out / "runs").glob("[!.]*.json"))) < 2:
            assert first.poll() is None, "the sweep ended before it could be killed"
            assert time.monotonic() < deadline
            time.sleep(0.05)
    finally:
        os.killpg(first.pid, signal.SIGKILL)
        first.wait()
    saved = {p.name: p.read_bytes() for p in (out / "runs").glob("*.json")
             if not p.name.startswith(".")}  # a record being written when killed is hidden
    assert 2 <= len(saved) < 12
    second = sweep(str(path), "--workers", "2", "--out", str(out), "--json",
                   str(tmp_path / "s.json"))
    assert second.returncode == 0, second.stderr
    done = json.loads((tmp_path / "s.json").read_text())
    ran = set(done["invocation"]["ran_run_ids"])
    assert len(ran) == len(done["invocation"]["ran_run_ids"])  # none twice
    assert not ran & {Path(name).stem for name in saved}  # no saved run repeated
    assert done["invocation"]["skipped"] == len(saved)
    assert done["runs"] == 12 and len(ran) + len(saved) == 12  # none lost
    for name, content in saved.items():
        assert (out / "runs" / name).read_bytes() == content
    assert not [p for p in (out / "runs").iterdir() if p.suffix != ".json"]  # no partial files
