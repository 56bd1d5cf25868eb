"""`pinch-drake simulate` as a user runs it: summary, JSON contract, plot file."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

from pinch_drake.cli import main

JSON_KEYS = {"scenario", "sim_time_s", "wall_time_s", "real_time_factor", "converged",
             "settle_time_s", "initial_parallel_angle_deg", "parallel_angle_deg", "grasp_force_N",
             "force_error_rel", "final_joint_speed_max", "final_object_speed",
             "beta_residual_deg"}


def cli() -> str:
    beside = Path(sys.executable).parent / "pinch-drake"
    return str(beside) if beside.exists() else shutil.which("pinch-drake")


def test_simulate_writes_the_json_contract_and_the_plot(tmp_path):
    out, plot = tmp_path / "m.json", tmp_path / "qdot.png"
    result = subprocess.run([cli(), "simulate", "sim_trapezoid", "--duration", "0.2",
                             "--json", str(out), "--plot", str(plot)],
                            capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert "sim_trapezoid:" in result.stdout and "grasp force (contact)" in result.stdout
    metrics = json.loads(out.read_text())
    assert JSON_KEYS <= metrics.keys()
    assert metrics["scenario"] == "sim_trapezoid"
    assert abs(metrics["sim_time_s"] - 0.2) < 1e-9
    assert len(metrics["grasp_force_N"]) == 2 and min(metrics["grasp_force_N"]) > 3.0
    assert set(metrics["final_object_speed"]) == {"linear", "angular"}
    assert set(metrics["beta_residual_deg"]) == {"psi", "phi"}
    assert plot.stat().st_size > 20_000  # four panels of curves, not an empty figure
    assert plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask  # a normal file, not mkstemp's 0600
    assert sorted(p.name for p in tmp_path.iterdir()) == ["m.json", "qdot.png"]


def test_default_scenario_is_the_cube(capsys):
    assert main(["simulate", "--duration", "0.05"]) == 0
    assert capsys.readouterr().out.startswith("sim_cube:")
