"""Contact detection calibrated on the sensor's start-up frames (issue 13, item 3), and the
estimator's contact flag that waits for a real estimate (item 6)."""

import math
import types

import numpy as np
import pytest
from pydrake.common.value import AbstractValue

from pinch_drake.analysis.metrics import tactile_held_fraction
from pinch_drake.analysis.summary import _held_lines
from pinch_drake.hand import make_hand
from pinch_drake.tactile import augment
from pinch_drake.tactile.contact import STARTUP_FRAMES, ContactDetector
from pinch_drake.tactile.pose import PoseRanges
from pinch_drake.tactile.process import process_frame
from pinch_drake.tactile.render import KINEMATIC, RenderConfig, TacTipRenderer
from pinch_drake.tactile.systems import Status, TactileEstimator

RENDERER = TacTipRenderer(2, RenderConfig(**KINEMATIC))
HAND = make_hand("sim_finger")
STATE = np.concatenate([HAND.nominal_q, np.zeros(8)])


@pytest.mark.parametrize("alter", [lambda f, rng: f,
                                   lambda f, rng: augment.noise(f, 8.0, rng),
                                   lambda f, rng: augment.gain(f, 1.15)])
def test_light_presses_are_detected_and_free_frames_are_not(alter):
    """0.2 mm presses (the issue's light contact) at random tilts, against no-contact frames,
    with the detector calibrated on start-up frames under the same camera condition; the fixed
    e_SSIM threshold flags every no-contact frame at noise sigma 8 (issue 13)."""
    rng = np.random.default_rng(3)
    detector = ContactDetector.calibrate([alter(RENDERER.reference(rng), rng)
                                          for _ in range(STARTUP_FRAMES)])
    free = [detector.touching(alter(RENDERER.reference(rng), rng)) for _ in range(30)]
    light = [detector.touching(alter(RENDERER.render(
        0.2e-3, math.radians(rng.uniform(-8, 8)), math.radians(rng.uniform(-6, 6)), rng), rng))
        for _ in range(15)]
    assert not any(free)
    assert all(light)


def test_calibration_needs_frames_and_matching_size():
    rng = np.random.default_rng(0)
    with pytest.raises(ValueError, match="at least 3"):
        ContactDetector.calibrate([RENDERER.reference(rng)] * 2)
    detector = ContactDetector.calibrate([RENDERER.reference(rng) for _ in range(4)])
    assert detector.startup["frames"] == 4 and detector.threshold > detector.startup["max"]
    assert detector.statistic(np.zeros((1080, 1920), np.uint8)) > detector.threshold  # any size


class StubModel:
    def __init__(self, outputs):
        self.reference = process_frame(RENDERER.reference(np.random.default_rng(0)))
        self.ssim_threshold, self.ranges = 0.06, PoseRanges()
        self.outputs = [np.asarray(o, float) for o in outputs]

    def predict(self, image):
        return self.outputs.pop(0) if len(self.outputs) > 1 else self.outputs[0].copy()


def test_contact_waits_for_an_estimate_the_network_made():
    """Out of range first: touching, but the initial pose is no estimate, so no contact flag
    (the grasp would switch to torque mode on it); after one good pose a later out-of-range
    frame keeps the flag (the held pose is a real estimate)."""
    good = [1.5e-3, math.radians(3.0), 0.0]
    far = [1.5e-3, math.radians(40.0), 0.0]
    rng = np.random.default_rng(1)
    detector = ContactDetector.calibrate([RENDERER.reference(rng) for _ in range(STARTUP_FRAMES)])
    estimator = TactileEstimator(HAND, 1, StubModel([far, good, far]), 0.1, 0.1, detector)
    context = estimator.CreateDefaultContext()
    estimator.GetInputPort("image").FixValue(context, AbstractValue.Make(
        RENDERER.render(1.5e-3, 0.0, 0.0, rng)))
    estimator.GetInputPort("finger_state").FixValue(context, STATE)
    flags = []
    for _ in range(3):
        context.SetDiscreteState(estimator.EvalUniquePeriodicDiscreteUpdate(context))
        flags.append((estimator.GetOutputPort("contact").Eval(context)[0],
                      estimator.GetOutputPort("status").Eval(context)[0]))
    assert flags == [(0.0, Status.OUT_OF_RANGE), (1.0, Status.OK), (1.0, Status.OUT_OF_RANGE)]


def test_held_fraction_counts_from_the_switch_and_warns():
    t = np.linspace(0.0, 1.0, 101)
    held = np.zeros((2, 101))
    held[0, :50] = 1.0  # held through closing: not counted after the switch at 0.5 s
    held[1, 60:] = 1.0
    log = types.SimpleNamespace(t=t, signals={"tactile_estimate_held": held},
                                scenario=types.SimpleNamespace(
                                    tactile=types.SimpleNamespace(estimator_period=0.1)))
    fraction = tactile_held_fraction(log, 0.5)
    assert fraction[0] == 0.0 and fraction[1] == pytest.approx(41 / 51)
    assert "WARNING" in _held_lines(fraction)[0]
    assert "WARNING" not in _held_lines([0.0, 0.01])[0]
    assert tactile_held_fraction(types.SimpleNamespace(signals={}), None) is None


def test_tactile_node_calibrates_on_its_first_frames(tmp_path):
    """The hardware path: a video of the sensor (start-up frames, then a 0.2 mm press) through
    the tactile node; the calibration it writes flags the press and not the start-up frames."""
    import cv2

    from pinch_drake.hardware.tactile_node import open_camera, publish_frames

    rng = np.random.default_rng(4)
    frames = [RENDERER.reference(rng) for _ in range(STARTUP_FRAMES + 3)]
    frames.append(RENDERER.render(0.2e-3, 0.05, -0.03, rng))
    path = tmp_path / "camera.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 30, (480, 270), False)
    for f in frames:
        writer.write(f)
    writer.release()
    out = tmp_path / "calibration.npz"
    got = []
    count = publish_frames(open_camera(str(path)), 2, lambda m: None,
                           calibrated=lambda d: (d.save(str(out)), got.append(d)),
                           calibration_frames=STARTUP_FRAMES)
    assert count == len(frames) and len(got) == 1
    detector = ContactDetector.load(str(out))
    assert detector.threshold == pytest.approx(got[0].threshold)
    flags = [detector.touching(f) for f in frames]
    assert flags == [False] * (STARTUP_FRAMES + 3) + [True]


def test_a_foreign_calibration_file_is_one_clear_error(tmp_path):
    from pinch_drake.resources import ResourceError

    path = tmp_path / "junk.npz"
    path.write_bytes(b"not a calibration")
    with pytest.raises(ResourceError, match="junk.npz: not one"):
        ContactDetector.load(str(path))
