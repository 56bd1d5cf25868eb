"""`pinch-drake reproduce --quick` as a user runs it: every figure drawn, every section of
RESULTS.md filled with measured numbers, and answers to bad input."""

import copy
import json
import re
import subprocess
import sys

import matplotlib.image
import numpy as np
import pytest

from pinch_drake.cli import main
from pinch_drake.reproduce.report import results_markdown
from pinch_drake.reproduce.steps import FIGURES, QUICK_DURATION_S, TEST_PRESSES

SECTIONS = ["## Summary", "## Fig. sys00", "## Fig. qdot", "## Appendix", "## Fig. sysfp090err",
            "## Fig. fig5 and Table tbl:performance", "## Fig. perturbation",
            "## Table tbl:deepcnn"]
NUMBER = re.compile(r"\d+\.\d+")


@pytest.fixture(scope="module")
def quick(tmp_path_factory):
    """One `reproduce --quick` run: (its folder, its --json figures, its stdout)."""
    tmp = tmp_path_factory.mktemp("reproduce")
    out, figures = tmp / "out", tmp / "figures.json"
    run = subprocess.run([sys.executable, "-m", "pinch_drake.cli", "reproduce", "--out", str(out),
                          "--quick", "--json", str(figures)],
                         capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=900)
    assert run.returncode == 0, run.stderr[-3000:]
    return out, json.loads(figures.read_text()), run.stdout


def _sections(markdown: str) -> dict[str, str]:
    parts = re.split(r"^(## .*)$", markdown, flags=re.M)
    return {heading: body for heading, body in zip(parts[1::2], parts[2::2])}


@pytest.mark.slow
def test_every_figure_is_drawn_and_not_blank(quick):
    out, figures, _ = quick
    assert figures["figures"] == FIGURES
    for name in FIGURES.values():
        path = out / name
        assert path.stat().st_size > 30_000, name  # curves and shapes, not an empty canvas
        image = matplotlib.image.imread(path)[..., :3]
        assert image.shape[0] > 300 and image.shape[1] > 500, name
        inked = np.abs(image - 1.0).max(axis=-1) > 0.2  # pixels far from the white background
        assert 0.02 < inked.mean() < 0.9, f"{name}: {inked.mean():.1%} of the pixels drawn"
        assert image.std() > 0.05, name


@pytest.mark.slow
def test_results_md_has_each_section_with_measured_numbers(quick):
    out, figures, stdout = quick
    markdown = (out / "RESULTS.md").read_text()
    sections = _sections(markdown)
    for heading in SECTIONS:
        (body,) = [b for h, b in sections.items() if h.startswith(heading)]
        assert len(NUMBER.findall(body)) >= 3, heading
    for name in FIGURES.values():
        assert f"]({name})" in markdown, name
    assert "A quick run" in markdown and "--quick" in markdown
    # The runs were shortened, the numbers in the tables are the runs' own.
    for name in ("cube", "trapezoid", "sphere"):
        for station in ("sim", "reference"):
            g = figures["grasps"][name][station]
            assert g["sim_time_s"] == pytest.approx(QUICK_DURATION_S)
            assert f"| {name} | {station} | {g['initial_parallel_angle_deg']:.2f} -> " \
                   f"{g['parallel_angle_deg']:.3f} deg |" in markdown
    for sensor in ("sensor1", "sensor2"):
        t = figures["tactile"][sensor]
        assert t["n_test"] == TEST_PRESSES and t["weights"].startswith("shipped")
        assert f"{t['mae']['roll_deg']:.3f} deg" in sections["## Fig. fig5 and Table "
                                                             "tbl:performance: tactile pose "
                                                             "networks"]
    assert "RESULTS.md" in stdout and "[holds]" in stdout
    assert json.loads((out / "results.json").read_text()) == figures
    assert {p.name for p in out.iterdir()} == {"RESULTS.md", "results.json", *FIGURES.values()}


@pytest.mark.slow
def test_a_grasp_that_keeps_drifting_is_reported_as_not_holding(quick):
    """Verdicts follow the measurements: joints that stop slowing down fail the claims."""
    _, figures, _ = quick
    drifting = copy.deepcopy(figures)
    for station in ("sim", "reference"):
        g = drifting["grasps"]["trapezoid"][station]
        g["converged"] = True
        g["failed_criteria"] = []
        g["settle_time_s"] = 1.0
        g["final_joint_speed_max"] = 1e-4
        g["joint_speed_windows"].update(middle=1.2e-4, end=1e-4)
    summary = _sections(results_markdown(drifting))["## Summary"]
    assert re.search(r"\| Fig\. qdot \(sim\) \|.*\| \*\*does not hold\*\* \|", summary)
    assert re.search(r"\| Fig\. qdot \(reference\) \|.*\| \*\*does not hold\*\* \|", summary)
    assert "still moving: joints at 1.0e-04 rad/s" in results_markdown(drifting)
    for station in ("sim", "reference"):
        g = drifting["grasps"]["trapezoid"][station]
        g["joint_speed_windows"].update(middle=1e-4, end=1e-8)  # settling after all
    summary = _sections(results_markdown(drifting))["## Summary"]
    assert re.search(r"\| Fig\. qdot \(sim\) \|.*\| holds \|", summary)
    sim = drifting["grasps"]["trapezoid"]["sim"]
    sim["joint_speed_windows"].update(middle=1e-4, end=1e-4)
    sim["slip_speed_m_s"] = [3e-5, 1e-4]
    assert "trapezoid (sim): its tips still slide on the object at 1e-04 m/s" in \
        results_markdown(drifting)
    sim["slip_speed_m_s"] = [1e-9, 1e-9]  # drifting without sliding: no creep to blame
    assert "trapezoid (sim): its tips still slide" not in results_markdown(drifting)


def test_out_that_is_a_file_is_a_one_line_error(tmp_path, capsys):
    target = tmp_path / "taken"
    target.write_text("")
    assert main(["reproduce", "--out", str(target), "--quick"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--out" in err and "is a file" in err


def test_json_in_a_missing_folder_fails_before_any_run(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["reproduce", "--out", str(out), "--quick",
                 "--json", str(tmp_path / "no" / "r.json")]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--json" in err
    assert not out.exists()
