"""Models and scenarios resolve from an installed wheel as they do from a checkout."""

import subprocess
import sys
import zipfile
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture(scope="module")
def unpacked_wheel(tmp_path_factory):
    out = tmp_path_factory.mktemp("wheel")
    subprocess.run([sys.executable, "-m", "pip", "wheel", str(ROOT), "--no-deps",
                    "--no-build-isolation", "-q", "-w", str(out)], check=True, timeout=300)
    (wheel,) = out.glob("pinch_drake-*.whl")
    site = out / "site"
    zipfile.ZipFile(wheel).extractall(site)
    return site


def test_wheel_carries_models_and_scenarios(unpacked_wheel):
    package = unpacked_wheel / "pinch_drake"
    for relative in ("models/sdf/sim_finger.sdf", "models/sdf/trapezoid.sdf",
                     "models/sdf/trapezoid_prism.obj", "diagrams/sim_cube.yaml",
                     "diagrams/sim_trapezoid.yaml", "diagrams/sim_sphere.yaml"):
        assert (package / relative).is_file(), relative


def test_installed_package_resolves_its_own_files(unpacked_wheel, tmp_path):
    """Run from an empty folder with only the unpacked wheel on the path: files come from it."""
    code = ("from pinch_drake.resources import model_path, diagram_path; "
            "from pinch_drake.scenario import load_scenario; "
            "print(model_path('sdf/cube.sdf')); print(diagram_path('sim_sphere')); "
            "print(load_scenario('sim_trapezoid').object.shape)")
    result = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                            text=True, timeout=120, env={"PYTHONPATH": str(unpacked_wheel)})
    assert result.returncode == 0, result.stderr
    model, scenario, shape = result.stdout.split()
    assert model.startswith(str(unpacked_wheel)) and scenario.startswith(str(unpacked_wheel))
    assert shape == "trapezoid"
