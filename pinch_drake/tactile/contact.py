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
