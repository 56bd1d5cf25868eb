"""Contact detection from image deformation: e_SSIM(I) = 1 - SSIM(I, I_ref) (section `dnn`).

SSIM is scikit-image's, over the processed 240 x 135 images, against the sensor's own no-contact
reference. It grows with the depth of contact, so a threshold on it is the closing phase's
contact test.
"""

from __future__ import annotations

import numpy as np
from skimage.metrics import structural_similarity


def e_ssim(image: np.ndarray, reference: np.ndarray) -> float:
    """1 - SSIM of two processed images (uint8, same shape)."""
    if image.shape != reference.shape:
        raise ValueError(f"e_SSIM: image {image.shape} and reference {reference.shape} differ")
    return 1.0 - float(structural_similarity(image, reference, data_range=255))


def calibrate_threshold(e_contact: np.ndarray, e_free: np.ndarray) -> float:
    """Midway between the classes when they separate, else the fewest misclassified frames."""
    if e_free.max() < e_contact.min():
        return float((e_free.max() + e_contact.min()) / 2)
    values = np.sort(np.concatenate([e_contact, e_free]))
    candidates = (values[1:] + values[:-1]) / 2
    errors = [np.sum(e_contact <= t) + np.sum(e_free > t) for t in candidates]
    return float(candidates[int(np.argmin(errors))])


def error_rate(e_contact: np.ndarray, e_free: np.ndarray, threshold: float) -> float:
    """Fraction of frames on the wrong side of the threshold."""
    wrong = np.sum(e_contact <= threshold) + np.sum(e_free > threshold)
    return float(wrong / (len(e_contact) + len(e_free)))


# --- contact detection calibrated on the sensor's own start-up frames (issue 13, item 3) -------

DETECTOR_SIZE = (60, 34)  # (width, height) the camera frame is area-averaged to
STARTUP_FRAMES = 10  # 0.33 s of a 30 Hz camera with the hand open, before closing
THRESHOLD_SIGMAS = 8.0
THRESHOLD_MARGIN = 1.05  # and at least this x the largest start-up statistic


def _detector_image(frame: np.ndarray) -> np.ndarray:
    """A camera frame (any size >= 60 x 34, grey or BGR) cropped to 16:9 and area-averaged to
    DETECTOR_SIZE, float32: each cell averages (width / 60)^2 pixels, so camera noise drops by
    that factor while a marker's move still changes the cells it crosses."""
    import cv2

    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    width, height = DETECTOR_SIZE
    k = min(frame.shape[1] / width, frame.shape[0] / height)
    h, w = int(round(k * height)), int(round(k * width))
    top, left = (frame.shape[0] - h) // 2, (frame.shape[1] - w) // 2
    crop = frame[top:top + h, left:left + w]
    return cv2.resize(crop, DETECTOR_SIZE, interpolation=cv2.INTER_AREA).astype(np.float32)


class ContactDetector:
    """Contact from the camera frame's change against the sensor's own no-contact frames.

    The paper thresholds e_SSIM against a fixed reference; a fixed threshold is tied to one
    noise level and lighting (issue 13: noise sigma 8/255 flagged every no-contact frame). Here
    ``calibrate`` takes frames the sensor sees at start-up, with nothing touching (the hand open,
    a few hundred ms before closing), and sets

    - the reference: their mean, area-averaged to 60 x 34 cells (``_detector_image``);
    - the statistic: d(I) = RMS over cells of (cells(I) - reference), in grey levels;
    - the threshold: max(mean + 8 std, 1.05 max) of the start-up frames' own d, each taken
      against the mean of the others (leave-one-out, so a frame is not compared with itself).

    Measured (benchmarks/bench_tactile_shift.py, docs/tactile_robustness.md): no-contact d is
    about 0.5 grey levels clean and 1.0 at noise sigma 8; a 0.2 mm press gives at least 1.1 and
    1.4. The raw frame is used, not the processed one: the processing's adaptive threshold turns
    camera noise into flickering binary pixels that bury a light press.
    """

    def __init__(self, reference: np.ndarray, threshold: float, startup: dict | None = None):
        self.reference, self.threshold = reference.astype(np.float32), float(threshold)
        self.startup = startup or {}

    @classmethod
    def calibrate(cls, frames) -> "ContactDetector":
        """From >= 3 no-contact camera frames (uint8, grey or BGR, one size)."""
        cells = np.stack([_detector_image(f) for f in frames])
        n = len(cells)
        if n < 3:
            raise ValueError(f"contact calibration: needs at least 3 start-up frames, got {n}")
        total = cells.sum(axis=0)
        d = np.array([np.sqrt(np.mean((c - (total - c) / (n - 1)) ** 2)) for c in cells])
        threshold = max(d.mean() + THRESHOLD_SIGMAS * d.std(), THRESHOLD_MARGIN * d.max())
        return cls(total / n, threshold, {"frames": n, "mean": float(d.mean()),
                                          "std": float(d.std()), "max": float(d.max())})

    def statistic(self, frame: np.ndarray) -> float:
        """d(I) [grey levels]."""
        cells = _detector_image(frame)
        if cells.shape != self.reference.shape:
            raise ValueError(f"contact detector: frame cells {cells.shape} and reference "
                             f"{self.reference.shape} differ")
        return float(np.sqrt(np.mean((cells - self.reference) ** 2)))

    def touching(self, frame: np.ndarray) -> bool:
        return self.statistic(frame) > self.threshold

    def to_dict(self) -> dict:
        return {"threshold": self.threshold, "startup": self.startup,
                "reference_size": list(DETECTOR_SIZE)}

    def save(self, path: str) -> None:
        """An .npz of the reference cells, the threshold and the start-up figures (JSON)."""
        import json

        np.savez(path, reference=self.reference, threshold=self.threshold,
                 startup=json.dumps(self.startup))

    @classmethod
    def load(cls, path: str) -> "ContactDetector":
        import json

        from pinch_drake.resources import ResourceError

        try:
            with np.load(path) as f:
                detector = cls(f["reference"], float(f["threshold"]), json.loads(str(f["startup"])))
        except Exception as e:  # noqa: BLE001 (np.load raises anything for a foreign file)
            raise ResourceError(f"contact calibration {path}: not one ({type(e).__name__}); "
                                f"valid: an .npz written by `pinch-drake tactile-node "
                                f"--calibration FILE`") from None
        if detector.reference.shape != DETECTOR_SIZE[::-1]:
            raise ResourceError(f"contact calibration {path}: reference cells "
                                f"{detector.reference.shape}, expected {DETECTOR_SIZE[::-1]}")
        return detector
