"""The raw-frame alterations of the robustness suite and of domain randomisation."""

import numpy as np
import pytest

from pinch_drake.tactile import augment
from pinch_drake.tactile.data import collect
from pinch_drake.tactile.render import KINEMATIC, RenderConfig, TacTipRenderer

FRAME = TacTipRenderer(1, RenderConfig(**KINEMATIC)).render(1.5e-3, 0.05, -0.05,
                                                            np.random.default_rng(0))


def test_every_condition_keeps_the_frame_format():
    suite = augment.conditions()
    assert len(suite) == 14 and "clean" in suite  # issue 13 item 4's list
    for name, alter in suite.items():
        out = alter(FRAME, np.random.default_rng(1))
        assert out.shape == FRAME.shape and out.dtype == np.uint8, name
        assert (out == FRAME).all() == (name == "clean"), name


def test_a_shift_moves_the_image_by_whole_pixels():
    shifted = augment.affine(FRAME, dx=4)
    np.testing.assert_array_equal(shifted[:, 4:], FRAME[:, :-4])
    down = augment.affine(FRAME, dy=2)
    np.testing.assert_array_equal(down[2:], FRAME[:-2])


def test_brightness_and_noise_do_what_they_say():
    assert augment.gain(FRAME, 0.85).mean() == pytest.approx(0.85 * FRAME.mean(), rel=0.01)
    rng = np.random.default_rng(2)
    flat = np.full((270, 480), 100, np.uint8)
    assert augment.noise(flat, 8.0, rng).astype(float).std() == pytest.approx(8.0, rel=0.05)
    assert augment.marker_size(FRAME, 1).sum() > FRAME.sum() > augment.marker_size(FRAME, -1).sum()


def test_randomised_collection_has_the_same_poses_and_other_images():
    config = RenderConfig(**KINEMATIC)
    plain = collect(1, 6, 0, render=config)
    randomised = collect(1, 6, 0, render=config, augment=augment.Randomiser())
    np.testing.assert_array_equal(plain.poses, randomised.poses)
    np.testing.assert_array_equal(plain.reference, randomised.reference)
    assert all((a != b).any() for a, b in zip(plain.images, randomised.images))
    assert randomised.config["augment"]["shift_px"] == 5.0 and "augment" not in plain.config
