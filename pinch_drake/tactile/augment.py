"""Alterations of raw camera frames: what a real TacTip's camera does that the renderer does not
(issue 13): camera offset and roll, sensor noise, brightness and contrast, defocus, and the
pins' size. Used two ways: the robustness conditions of benchmarks/bench_tactile_shift.py (each
a fixed alteration) and domain randomisation when collecting training data (``Randomiser``,
a random draw of all of them per frame).

All act on uint8 frames (grey or BGR) before processing (process.py) and return uint8 frames
of the same shape; OpenCV does the resampling (bilinear, borders replicated).
"""

from __future__ import annotations

import dataclasses as dc

import cv2
import numpy as np


def _u8(x: np.ndarray) -> np.ndarray:
    return np.clip(np.rint(x), 0, 255).astype(np.uint8)


def affine(frame: np.ndarray, dx: float = 0.0, dy: float = 0.0, roll_deg: float = 0.0,
           zoom: float = 1.0) -> np.ndarray:
    """The camera moved: the image shifted by (dx, dy) px, rotated by ``roll_deg`` about its
    centre and scaled by ``zoom`` (a pin-size / camera-distance change)."""
    h, w = frame.shape[:2]
    m = cv2.getRotationMatrix2D((w / 2 - 0.5, h / 2 - 0.5), roll_deg, zoom)
    m[:, 2] += (dx, dy)
    return cv2.warpAffine(frame, m, (w, h), flags=cv2.INTER_LINEAR,
                          borderMode=cv2.BORDER_REPLICATE)


def noise(frame: np.ndarray, sigma: float, rng: np.random.Generator) -> np.ndarray:
    """Additive Gaussian camera noise of ``sigma`` grey levels."""
    return _u8(frame + rng.normal(0.0, sigma, frame.shape))


def gain(frame: np.ndarray, brightness: float = 1.0, contrast: float = 1.0) -> np.ndarray:
    """Brightness x ``brightness``; contrast x ``contrast`` about the frame's mean."""
    f = frame.astype(np.float32)
    mean = f.mean()
    return _u8(brightness * (mean + contrast * (f - mean)))


def blur(frame: np.ndarray, sigma: float) -> np.ndarray:
    """Defocus: a Gaussian of ``sigma`` px."""
    return cv2.GaussianBlur(frame, (0, 0), sigma) if sigma > 0 else frame


def marker_size(frame: np.ndarray, pixels: int) -> np.ndarray:
    """Pins' tips grown (> 0, grey dilation) or shrunk (< 0, erosion) by ``pixels``."""
    if pixels == 0:
        return frame
    kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * abs(pixels) + 1,) * 2)
    return (cv2.dilate if pixels > 0 else cv2.erode)(frame, kernel)


def conditions() -> dict:
    """The robustness suite of issue 13, item 4, on raw frames: name -> f(frame, rng)."""
    out = {"clean": lambda f, rng: f}
    for s in (4, 8):
        out[f"noise_{s}"] = lambda f, rng, s=s: noise(f, s, rng)
    for b in (0.85, 1.15):
        out[f"brightness_{b:g}"] = lambda f, rng, b=b: gain(f, b)
    for s in (1, 2):
        out[f"blur_{s}"] = lambda f, rng, s=s: blur(f, s)
    for px in (1, 2, 4):
        out[f"shift_x_{px}"] = lambda f, rng, px=px: affine(f, dx=px)
        out[f"shift_y_{px}"] = lambda f, rng, px=px: affine(f, dy=px)
    out["roll_2"] = lambda f, rng: affine(f, roll_deg=2.0)
    return out


@dc.dataclass(frozen=True)
class Randomiser:
    """Domain randomisation: each frame gets a uniform random draw of every alteration in
    [-max, max] (brightness and contrast: [1 - max, 1 + max]; noise and blur: [0, max]).
    Shifts are in raw pixels (processed pixels x the frame's scale). The defaults cover the
    robustness suite's conditions with some room. ``zoom`` is off by default: a press in the
    kinematic renderer moves the markers like a zoom, so a random zoom hides the depth
    (measured, bench_tactile_augment.py: zoom 3 % gave z 0.160 mm clean against 0.030
    without augmentation)."""

    shift_px: float = 5.0
    roll_deg: float = 3.0
    noise_sigma: float = 10.0
    brightness: float = 0.2
    contrast: float = 0.15
    blur_sigma: float = 2.5
    zoom: float = 0.0
    marker_px: int = 1

    def __call__(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        u = rng.uniform(-1.0, 1.0, 6)
        f = affine(frame, self.shift_px * u[0], self.shift_px * u[1], self.roll_deg * u[2],
                   1.0 + self.zoom * u[3])
        f = marker_size(f, int(rng.integers(-self.marker_px, self.marker_px + 1)))
        f = blur(f, self.blur_sigma * rng.random())
        f = gain(f, 1.0 + self.brightness * u[4], 1.0 + self.contrast * u[5])
        return noise(f, self.noise_sigma * rng.random(), rng)

    def to_dict(self) -> dict:
        return dc.asdict(self)

