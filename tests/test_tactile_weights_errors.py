"""A weights file that is not one (fuzz finding): one line naming the file and what is valid,
exit 2, for every tactile command and for a scenario that names it."""

import contextlib
import io
from pathlib import Path

import pytest
import torch

from pinch_drake.cli import main

SHIPPED = Path(__file__).resolve().parents[1] / "models" / "tactile" / "sensor1.pt"


def _junk(tmp_path, kind):
    path = tmp_path / f"{kind}.pt"
    if kind == "empty":
        path.write_bytes(b"")
    elif kind == "noise":
        path.write_bytes(bytes(range(256)) * 16)
    elif kind == "truncated":
        path.write_bytes(SHIPPED.read_bytes()[:5000])
    elif kind == "other_dict":
        torch.save({"weights": torch.zeros(3)}, path)
    return path


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, err.getvalue()


@pytest.mark.parametrize("kind", ["empty", "noise", "truncated", "other_dict"])
def test_junk_weights_are_one_line_exit_2(tmp_path, kind):
    path = _junk(tmp_path, kind)
    code, err = run("tactile", "evaluate", "--sensor", "1", "--weights", str(path),
                    "--samples", "2")
    lines = err.strip().splitlines()
    assert code == 2, err
    assert len(lines) == 1 and "Traceback" not in err
    assert str(path) in lines[0] and "tactile train" in lines[0]


def test_weights_of_the_other_sensor_are_exit_2():
    code, err = run("tactile", "evaluate", "--sensor", "2", "--weights", str(SHIPPED),
                    "--samples", "2")
    assert code == 2 and "sensor 1, not 2" in err and len(err.strip().splitlines()) == 1


def test_a_scenario_naming_junk_weights_is_exit_2(tmp_path):
    path = _junk(tmp_path, "noise")
    code, err = run("simulate", "sim_cube_tactile", "--duration", "0.01",
                    "--set", f"tactile.weights=[{path},{path}]")
    assert code == 2, err
    assert str(path) in err and len(err.strip().splitlines()) == 1
