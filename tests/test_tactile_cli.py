"""`pinch-drake tactile ...` end to end on a tiny set, and its answers to bad input."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from pinch_drake.cli import main

EVALUATE_KEYS = {"sensor", "n_test", "mae", "latency_ms"}


def run(capsys, *argv):
    code = main(["tactile", *argv])
    out, err = capsys.readouterr()
    return code, out, err


@pytest.mark.slow
def test_collect_train_evaluate_end_to_end(tmp_path, capsys):
    data, weights = tmp_path / "data", tmp_path / "tiny.pt"
    code, out, _ = run(capsys, "collect", "--sensor", "2", "--samples", "48", "--seed", "5",
                       "--out", str(data), "--roll-range-deg", "20")
    assert code == 0 and "48 labelled presses" in out
    config = json.loads((data / "tactile.json").read_text())
    assert config["sensor"] == 2 and config["seed"] == 5
    assert config["ranges"]["roll_deg"] == [-10.0, 10.0] and config["ranges"]["z_mm"] == [0.5, 3.0]
    code, out, _ = run(capsys, "train", "--sensor", "2", "--data", str(data), "--out",
                       str(weights), "--max-epochs", "2", "--plot", str(tmp_path / "loss.png"))
    assert code == 0 and "trained 2 epochs" in out
    info = json.loads(weights.with_suffix(".json").read_text())
    assert info["seed"] == 0 and info["data"]["seed"] == 5 and info["threads"] == 1
    assert len(info["history"]["val_loss"]) == 2 and info["train_time_s"] > 0
    code, out, _ = run(capsys, "evaluate", "--sensor", "2", "--weights", str(weights),
                       "--samples", "16", "--json", str(tmp_path / "e.json"),
                       "--plot", str(tmp_path / "fig5.png"))
    assert code == 0 and "roll phi" in out
    figures = json.loads((tmp_path / "e.json").read_text())
    assert EVALUATE_KEYS <= figures.keys() and figures["n_test"] == 16 and figures["sensor"] == 2
    assert set(figures["mae"]) == {"z_mm", "roll_deg", "pitch_deg"}
    assert set(figures["latency_ms"]) == {"median", "p99"}
    assert figures["ranges"]["roll_deg"] == [-10.0, 10.0]  # the model's own ranges
    assert figures["mae"]["roll_deg"] > 0 and figures["latency_ms"]["median"] > 0
    for plot in ("loss.png", "fig5.png"):
        assert (tmp_path / plot).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    code, _, err = run(capsys, "evaluate", "--sensor", "2", "--weights", str(weights),
                       "--seed", "5")
    assert code == 2 and "held-out" in err


@pytest.mark.parametrize("argv, message", [
    (["collect", "--sensor", "3", "--out", "x"], "--sensor: 1 or 2"),
    (["collect", "--sensor", "1", "--samples", "0", "--out", "x"], "--samples"),
    (["collect", "--sensor", "1", "--pitch-range-deg", "-4", "--out", "x"], "--pitch-range-deg"),
    (["train", "--sensor", "1", "--data", "no/such/dir", "--out", "m.pt"], "--data: no/such/dir"),
    (["train", "--sensor", "1", "--data", ".", "--out", "m.pt", "--config", "huge"], "--config"),
    (["evaluate", "--sensor", "1", "--weights", "missing.pt"], "pinch-drake tactile train"),
    (["tune", "--trials", "0"], "--trials"),
])
def test_bad_input_is_one_line_and_exit_2(argv, message, capsys):
    code, _, err = run(capsys, *argv)
    assert code == 2
    assert message in err and err.count("\n") == 1 and "Traceback" not in err


def test_console_script_reports_bad_input():
    cli = Path(sys.executable).parent / "pinch-drake"
    result = subprocess.run([str(cli), "tactile", "evaluate", "--sensor", "7"],
                            capture_output=True, text=True, timeout=120)
    assert result.returncode == 2
    assert result.stderr.strip() == "pinch-drake: error: --sensor: 1 or 2, got '7'"
