"""Frame processing of the paper's section `dnn`, one function for simulated and camera frames.

A greyscale (or BGR) camera frame is adaptively thresholded with a Gaussian window of width 27
pixels (OpenCV's ADAPTIVE_THRESH_GAUSSIAN_C), cropped to the 16:9 aspect ratio and subsampled by
area averaging to 240 x 135 uint8 greyscale. The native camera frame is 1920 x 1080 (8x); the
simulated sensor renders 480 x 270 (2x) by default. Any frame of at least 240 x 135 pixels works.
"""

from __future__ import annotations

import cv2
import numpy as np

from pinch_drake.tactile.render import PROCESSED_SIZE

BLOCK_SIZE = 27
# Threshold = Gaussian-weighted local mean + OFFSET: a pixel must stand out from its neighbourhood
# by a few grey levels, so the flat membrane's camera noise stays black (the paper's "mean 0"
# names the Gaussian's centre, not this offset).
OFFSET = 10.0


def check_frame(frame) -> None:
    """Raises ValueError naming what is wrong unless ``frame`` is a usable uint8 camera frame."""
    if not isinstance(frame, np.ndarray):
        raise ValueError(f"tactile frame: expected a numpy array, got {type(frame).__name__}")
    if frame.dtype != np.uint8:
        raise ValueError(f"tactile frame: expected dtype uint8, got {frame.dtype}")
    if not (frame.ndim == 2 or (frame.ndim == 3 and frame.shape[2] == 3)):
        raise ValueError(f"tactile frame: expected shape (height, width) or (height, width, 3), "
                         f"got {frame.shape}")
    width, height = PROCESSED_SIZE
    if frame.shape[0] < height or frame.shape[1] < width:
        raise ValueError(f"tactile frame: expected at least {width} x {height} pixels, got "
                         f"{frame.shape[1]} x {frame.shape[0]}")


def process_frame(frame: np.ndarray) -> np.ndarray:
    """A camera frame -> the 240 x 135 uint8 image the networks and e_SSIM see."""
    check_frame(frame)
    if frame.ndim == 3:
        frame = cv2.cvtColor(frame, cv2.COLOR_BGR2GRAY)
    binary = cv2.adaptiveThreshold(frame, 255, cv2.ADAPTIVE_THRESH_GAUSSIAN_C, cv2.THRESH_BINARY,
                                   BLOCK_SIZE, -OFFSET)
    width, height = PROCESSED_SIZE
    k = min(binary.shape[1] // width, binary.shape[0] // height)
    top = (binary.shape[0] - k * height) // 2
    left = (binary.shape[1] - k * width) // 2
    crop = binary[top:top + k * height, left:left + k * width]
    if k == 1:
        return np.ascontiguousarray(crop)
    return cv2.resize(crop, PROCESSED_SIZE, interpolation=cv2.INTER_AREA)
