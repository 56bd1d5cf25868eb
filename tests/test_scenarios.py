"""Every bundled scenario, as a user runs it: 0.05 s of `pinch-drake simulate` either runs or stops
with one line (exit 1 or 2), never a traceback (the smoke tests of Drake's examples/hardware_sim)."""

import pytest

from pinch_drake.cli import main
from pinch_drake.resources import diagram_path

BUNDLED = sorted(p.stem for p in diagram_path("sim_cube").parent.glob("*.yaml"))


def test_the_bundled_scenarios_are_all_here():
    assert {"sim_cube", "sim_trapezoid", "sim_sphere", "sim_smg_cube", "grasp_cube",
            "hardware_smg"} <= set(BUNDLED)


@pytest.mark.parametrize("name", BUNDLED)
def test_each_scenario_runs_or_fails_in_one_line(capsys, name):
    code = main(["simulate", name, "--duration", "0.05"])
    captured = capsys.readouterr()
    assert "Traceback" not in captured.err
    if code == 0:
        assert captured.out.startswith(f"{name}: ")
    else:
        lines = captured.err.strip().splitlines()
        assert code in (1, 2) and len(lines) == 1 and lines[0].startswith("pinch-drake: "), \
            captured.err


def test_the_smg_hand_runs_on_tactile_frames(capsys):
    """sim_smg_cube with contact_frames: tactile builds the SMG's 6-joint tactile pipeline (it
    used to die at build time on the default hand's 16-entry state port)."""
    code = main(["simulate", "sim_smg_cube", "--set", "contact_frames=tactile",
                 "--duration", "0.05"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert captured.out.startswith("sim_smg_cube: ")
