"""`tactile import` and `tactile finetune` (issue 13, item 5) on a folder of 640 x 480 JPEG frames
of another sensor's fabrication, and their answers to bad folders."""

import contextlib
import io
import json

import numpy as np
import pytest

from pinch_drake.cli import main
from pinch_drake.tactile import data as tactile_data
from pinch_drake.tactile.model import load_model
from pinch_drake.tactile.real import export_folder
from pinch_drake.tactile.render import RenderConfig, TacTipRenderer


def run(*argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["tactile", *argv])
    return code, out.getvalue(), err.getvalue()


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """60 presses + 5 no-contact frames of a sensor built like sensor 1 but with sensor 3's
    fabrication (camera pose, marker jitter, gel), as 640 x 480 JPEG."""
    path = tmp_path_factory.mktemp("real")
    shipped = load_model(1)
    renderer = TacTipRenderer(3, RenderConfig(**shipped.info["data"]["render"]))
    rng = np.random.default_rng(11)
    export_folder(renderer, shipped.ranges.sample(rng, 60), 5, str(path), rng)
    return path


def test_import_makes_the_data_set_the_other_commands_read(folder, tmp_path):
    code, out, err = run("import", str(folder), "--sensor", "1", "--out", str(tmp_path / "set"))
    assert code == 0, err
    data = tactile_data.load(str(tmp_path / "set"))
    assert data.images.shape == (60, 135, 240) and data.free_images.shape == (5, 135, 240)
    assert data.images.dtype == np.uint8 and data.sensor == 1
    labels = (folder / "labels.csv").read_text().splitlines()
    z_mm = float(labels[1].split(",")[1])
    assert data.poses[0, 0] == pytest.approx(z_mm * 1e-3)
    assert "tactile import" in data.config["command"]


def test_finetune_from_shipped_weights_lowers_the_error(folder, tmp_path):
    run("import", str(folder), "--sensor", "1", "--out", str(tmp_path / "set"))
    before = tmp_path / "before.json"
    assert run("evaluate", "--sensor", "1", "--data", str(tmp_path / "set"),
               "--json", str(before))[0] == 0
    code, out, err = run("finetune", "--sensor", "1", "--data", str(tmp_path / "set"),
                         "--out", str(tmp_path / "tuned.pt"), "--max-epochs", "6")
    assert code == 0, err
    after = tmp_path / "after.json"
    assert run("evaluate", "--sensor", "1", "--weights", str(tmp_path / "tuned.pt"),
               "--data", str(tmp_path / "set"), "--json", str(after))[0] == 0
    b, a = (json.loads(p.read_text())["mae"] for p in (before, after))
    assert a["z_mm"] < b["z_mm"]  # on the data it saw (the real check: bench_tactile_finetune)
    info = json.loads((tmp_path / "tuned.json").read_text())
    assert info["finetuned_from"] == "models/tactile/sensor1.pt" and info["epochs"] <= 6


@pytest.mark.parametrize("labels, message", [
    ("file,z_mm,roll_deg\n", "lacks the column(s) pitch_deg"),
    ("file,z_mm,roll_deg,pitch_deg\nnothing.png,1,0,0\nfree.png,,,\n", "'nothing.png' is not in"),
    ("file,z_mm,roll_deg,pitch_deg\nframe.png,1,x,0\nframe.png,,,\n", "roll_deg must be a number"),
    ("file,z_mm,roll_deg,pitch_deg\nframe.png,1,0,\nframe.png,,,\n", "all of z_mm"),
    ("file,z_mm,roll_deg,pitch_deg\nframe.png,1,0,0\n", "no no-contact frame"),
    ("file,z_mm,roll_deg,pitch_deg\ntext.png,1,0,0\ntext.png,,,\n", "cannot read it"),
])
def test_bad_folders_are_one_line_exit_2(tmp_path, labels, message):
    import cv2

    cv2.imwrite(str(tmp_path / "frame.png"), np.zeros((270, 480), np.uint8))
    (tmp_path / "text.png").write_text("not an image")
    (tmp_path / "labels.csv").write_text(labels)
    code, _, err = run("import", str(tmp_path), "--sensor", "1", "--out", str(tmp_path / "o"))
    assert code == 2 and message in err and len(err.strip().splitlines()) == 1, err
