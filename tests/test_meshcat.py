"""Meshcat as a user sees it: the live server, the --html recording, and what a browser renders."""

from __future__ import annotations

import base64
import os
import re
import signal
import subprocess
import sys
import urllib.request
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest
from numpy.lib.stride_tricks import sliding_window_view
from pydrake.geometry import Meshcat, MeshcatParams

from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate

CHROMIUM = Path("/usr/bin/chromium")
DURATION = "0.3"
# Headless chromium with --virtual-time-budget hangs in about 1 start in 10 here (measured: 2 of
# 20); a screenshot normally takes 2 to 4 s, so a hung start is killed and the browser restarted.
SCREENSHOT_ATTEMPTS = 4
SCREENSHOT_TIMEOUT_S = 30
pytestmark = pytest.mark.slow  # a browser per test

# What MeshcatVisualizer(prefix="scene") and ContactVisualizer(prefix="contact_forces") create:
# scene/<model instance>/<body>/<model instance>/<geometry>, and one folder per touching body pair.
SCENE_PATHS = [
    "scene/finger1/link3/finger1/tip_visual",
    "scene/finger2/link3/finger2/tip_visual",
    "scene/cube/object/cube/visual",
]
CONTACT_PATHS = [
    "contact_forces/point/finger1.link3+object/cylinder",
    "contact_forces/point/finger2.link3+object/cylinder",
]


@pytest.fixture(scope="module")
def live():
    """A localhost Meshcat that has shown (and recorded) a short sim_cube run."""
    meshcat = Meshcat(MeshcatParams(host="localhost"))
    log = simulate(load_scenario("sim_cube"), duration=float(DURATION), meshcat=meshcat,
                   progress=False)
    return meshcat, log


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    """The file that `pinch-drake simulate --html` writes."""
    out = tmp_path_factory.mktemp("html") / "out.html"
    run = subprocess.run(
        [sys.executable, "-m", "pinch_drake.cli", "simulate", "sim_cube", "--duration", DURATION,
         "--html", str(out)],
        capture_output=True, text=True, stdin=subprocess.DEVNULL, timeout=120)
    assert run.returncode == 0, run.stderr
    assert f"Meshcat recording: {out}" in run.stdout
    return out


def screenshot(url: str, tmp_path: Path) -> np.ndarray:
    """Headless chromium's view of url (software WebGL, no network but localhost), RGB in [0, 1]."""
    if not CHROMIUM.exists():
        pytest.fail(f"{CHROMIUM} is not installed (Debian's chromium: .ci/run installs it)")
    failures = []
    for attempt in range(SCREENSHOT_ATTEMPTS):
        png = tmp_path / f"shot{attempt}.png"
        command = [
            str(CHROMIUM), "--headless", "--no-sandbox", "--disable-gpu", "--disable-quic",
            "--disable-dev-shm-usage", "--no-first-run", "--disable-background-networking",
            "--disable-component-update", "--disable-sync",
            f"--user-data-dir={tmp_path / f'profile{attempt}'}",
            "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE localhost",
            "--window-size=800,600", "--virtual-time-budget=3000", f"--screenshot={png}", url]
        browser = subprocess.Popen(command, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE,
                                   text=True, start_new_session=True)
        try:
            _, stderr = browser.communicate(timeout=SCREENSHOT_TIMEOUT_S)
        except subprocess.TimeoutExpired:
            os.killpg(browser.pid, signal.SIGKILL)  # the browser and all its helper processes
            browser.communicate()
            failures.append(f"attempt {attempt}: no screenshot after {SCREENSHOT_TIMEOUT_S} s")
            continue
        if browser.returncode == 0 and png.exists():
            return matplotlib.image.imread(png)[..., :3]
        failures.append(f"attempt {attempt}: exit {browser.returncode}: {stderr[-500:]}")
    raise AssertionError(f"no screenshot of {url}: " + " | ".join(failures))


def foreground(image: np.ndarray, ui_rows: int = 50) -> np.ndarray:
    """Pixels unlike their row's median (Meshcat's background is a vertical gradient).

    Drops the top rows (the "Open Controls" bar, the stats panel) and, by keeping only pixels
    whose 5x5 neighbourhood is all foreground, thin lines such as the world axes.
    """
    view = image[ui_rows:]
    differs = np.abs(view - np.median(view, axis=1, keepdims=True)).max(axis=-1) > 0.15
    return sliding_window_view(differs, (5, 5)).all(axis=(-2, -1))


def assert_grasp_fills_view(image: np.ndarray) -> None:
    """The hand and object cover a large, unclipped part of the view: not blank, not a speck."""
    mask = foreground(image)
    assert mask.mean() > 0.05, f"only {mask.mean():.1%} of the view shows anything"
    ys, xs = np.nonzero(mask)
    height, width = mask.shape
    assert (xs.max() - xs.min()) / width > 0.4 and (ys.max() - ys.min()) / height > 0.45, (
        f"grasp spans only x {xs.min()}..{xs.max()} of {width}, "
        f"y {ys.min()}..{ys.max()} of {height}")
    assert xs.min() > 0 and xs.max() < width - 5 and ys.max() < height - 5, "grasp is cut off"


def test_live_server_answers_on_localhost(live):
    meshcat, _ = live
    url = meshcat.web_url()
    assert url.startswith("http://localhost:")
    with urllib.request.urlopen(url, timeout=10) as response:
        assert response.status == 200
        assert response.headers.get_content_type() == "text/html"
        assert "<html" in response.read().decode()


def test_live_scene_has_fingers_object_and_contact_forces(live):
    meshcat, log = live
    assert np.linalg.norm(log.signals["contact_forces"][:, -1]) > 1.0  # arrows have a reason
    for path in SCENE_PATHS + CONTACT_PATHS:
        assert meshcat.HasPath(path), path
    assert not meshcat.HasPath("scene/finger3")


def test_html_recording_is_self_contained(recording):
    html = recording.read_text()
    assert not re.search(r"<script[^>]*\bsrc=", html), "loads an external script"
    assert not re.search(r"<link\b", html), "loads an external stylesheet"
    fetched = re.findall(r'fetch\("([^"]*)"\)', html)  # the scene: one fetch per Meshcat command
    assert fetched and all(url.startswith("data:") for url in fetched)
    decoded = b"".join(base64.b64decode(url.partition("base64,")[2]) for url in fetched)
    for path in SCENE_PATHS + CONTACT_PATHS:
        assert f"/drake/{path}".encode() in decoded, path
    assert b"set_animation" in decoded


def test_html_recording_renders_the_grasp(recording, tmp_path):
    assert_grasp_fills_view(screenshot(recording.as_uri(), tmp_path))


def test_live_page_renders_the_grasp(live, tmp_path):
    meshcat, _ = live
    assert_grasp_fills_view(screenshot(meshcat.web_url(), tmp_path))
