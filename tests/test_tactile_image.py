"""The simulated TacTip, the paper's frame processing and e_SSIM contact detection."""

import math

import cv2
import numpy as np
import pytest

from pinch_drake.tactile.contact import calibrate_threshold, e_ssim, error_rate
from pinch_drake.tactile.pose import PoseRanges, normal_from_pose, pose_from_normal
from pinch_drake.tactile.process import process_frame
from pinch_drake.tactile.render import KINEMATIC, NO_CONTACT, RenderConfig, TacTipRenderer

POSE = (1.8e-3, math.radians(5.0), math.radians(-4.0))


def test_pose_normal_round_trip_and_convention():
    n = normal_from_pose(*POSE[1:])
    assert np.isclose(np.linalg.norm(n), 1.0)
    assert np.allclose(pose_from_normal(n), POSE[1:])
    assert np.allclose(normal_from_pose(0.0, 0.0), [0, 0, 1])
    assert normal_from_pose(0.0, 0.1)[0] > 0 and normal_from_pose(0.1, 0.0)[1] < 0


def test_ranges_scale_to_unit_interval_and_back():
    ranges = PoseRanges.from_widths(0.5, 2.5, 16.0, 12.0)
    assert np.allclose(ranges.to_dict()["roll_deg"], [-8, 8])
    poses = ranges.sample(np.random.default_rng(0), 100)
    assert np.all(np.abs(ranges.scale(poses)) <= 1.0)
    assert np.allclose(ranges.unscale(ranges.scale(poses)), poses)
    assert PoseRanges.from_dict(ranges.to_dict()) == ranges


def test_renderer_is_deterministic_for_a_seed():
    renderer = TacTipRenderer(1)
    a = renderer.render(*POSE, np.random.default_rng(3))
    b = TacTipRenderer(1).render(*POSE, np.random.default_rng(3))
    assert a.dtype == np.uint8 and a.shape == (270, 480)
    assert np.array_equal(a, b)
    assert not np.array_equal(a, renderer.render(*POSE, np.random.default_rng(4)))  # noise


def test_sensors_are_built_differently():
    one, two = TacTipRenderer(1), TacTipRenderer(2)
    assert one.fabrication.gel != two.fabrication.gel
    p1, _ = one.marker_pixels(NO_CONTACT, 0.0, 0.0)
    p2, _ = two.marker_pixels(NO_CONTACT, 0.0, 0.0)
    assert np.abs(p1 - p2).mean() > 0.3  # px: jitter and camera placement differ
    assert np.abs(one.render(*POSE).astype(int) - two.render(*POSE)).mean() > 5


def test_markers_follow_the_contact():
    renderer = TacTipRenderer(1)
    assert len(renderer.marker_pixels(0, 0, 0)[0]) == 127
    assert len(TacTipRenderer(1, RenderConfig(rings=10)).marker_pixels(0, 0, 0)[0]) == 331
    rest, _ = renderer.marker_pixels(NO_CONTACT, 0.0, 0.0)
    shallow, _ = renderer.marker_pixels(0.5e-3, 0.0, 0.0)
    deep, _ = renderer.marker_pixels(3.0e-3, 0.0, 0.0)
    assert 0 < np.linalg.norm(shallow - rest, axis=1).mean() < np.linalg.norm(deep - rest,
                                                                              axis=1).mean()
    left, _ = renderer.marker_pixels(2e-3, 0.0, math.radians(-6))
    right, _ = renderer.marker_pixels(2e-3, 0.0, math.radians(6))
    assert np.linalg.norm(left - right, axis=1).max() > 2.0  # tilt shears the field


@pytest.mark.parametrize("size", [(270, 480), (540, 960), (1080, 1920)])
def test_processing_gives_the_papers_image(size):
    frame = cv2.resize(TacTipRenderer(1).render(*POSE, np.random.default_rng(0)), size[::-1])
    image = process_frame(frame)
    assert image.shape == (135, 240) and image.dtype == np.uint8
    assert 0.02 < (image > 127).mean() < 0.5  # markers white, membrane black
    colour = process_frame(cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR))
    assert np.array_equal(colour, image)


@pytest.mark.parametrize("frame, message", [
    (np.zeros((270, 480), np.float32), "dtype uint8"),
    (np.zeros((100, 200), np.uint8), "at least 240 x 135"),
    (np.zeros((270, 480, 4), np.uint8), "shape"),
    ([[0]], "numpy array"),
])
def test_processing_rejects_wrong_frames(frame, message):
    with pytest.raises(ValueError, match=message):
        process_frame(frame)


def test_e_ssim_grows_with_depth_and_separates_contact():
    # The kinematic model's frames: on the gel model's a 0.5 mm press is at the camera-noise
    # floor of e_SSIM (0.061 against up to 0.062 for no contact, docs/tactile_gel.md), which the
    # adaptive contact detection of issue 13 item 3 has to handle.
    renderer = TacTipRenderer(2, RenderConfig(**KINEMATIC))
    reference = process_frame(renderer.reference(np.random.default_rng(0)))
    depths = np.linspace(0.2e-3, 3.0e-3, 15)
    sweep = [e_ssim(process_frame(renderer.render(z, 0.05, -0.05, np.random.default_rng(1))),
                    reference) for z in depths]
    assert np.all(np.diff(sweep) > 0), sweep
    rng = np.random.default_rng(5)
    free = np.array([e_ssim(process_frame(renderer.reference(rng)), reference) for _ in range(10)])
    contact = np.array([e_ssim(process_frame(renderer.render(*p, rng)), reference)
                        for p in PoseRanges().sample(rng, 20)])
    threshold = calibrate_threshold(contact, free)
    assert free.max() < threshold < contact.min()
    assert error_rate(contact, free, threshold) == 0.0
    assert error_rate(contact, free, contact.max() + 1) == pytest.approx(20 / 30)
