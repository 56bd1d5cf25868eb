"""The contact-frame convention, in one place.

Contact frame i is (t_x, t_y, n_z), right-handed, n_z pointing from the fingertip centre into the
object, so the contact point is p_t + r n_z. t_y_i is finger i's own base y axis projected on the
contact tangent plane, as a tactile sensor on that finger would report it. Finger 2 is finger 1
turned by pi about z, so t_y1 ~ -t_y2 and t_x1 ~ t_x2.

This differs from DESIGN.md (t_y1 ~ t_y2, t_x1 ~ -t_x2) on purpose: with the paper's signs,
phi = phi2 - phi1 and psi = psi1 - psi2 are then the *relative* rotations of the two tips, and the
rolling terms of eq. (control) put opposite torques on the two tips. With DESIGN.md's frames they
are sums, the two tips get identical torques, and no equilibrium exists where a trapezoid or an
off-diameter sphere needs opposite ones (condition 3 asks (t_x1 + t_x2) . t1t2 = 0); in simulation
both objects are squeezed out of the grasp. The port layout is the 12-vector
[t_x1, t_y1, t_x2, t_y2] in the hand frame.
"""

from __future__ import annotations

import math

import numpy as np

HAND_Y = np.array([0.0, 1.0, 0.0])
FINGER_Y = (HAND_Y, -HAND_Y)  # each finger's base y axis in the hand frame (see hand.FINGER_MOUNTS)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for 3-vectors (np.cross costs ten times more on one pair)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def tangents_from_normal(n_z: np.ndarray, y_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t_x, t_y): t_y is y_ref projected on the plane normal to n_z, t_x = t_y x n_z."""
    n_z = n_z / math.sqrt(n_z @ n_z)
    t_y = y_ref - (y_ref @ n_z) * n_z
    norm = math.sqrt(t_y @ t_y)
    if norm < 1e-6:
        raise ValueError("contact normal is parallel to the hand's y axis: t_y is undefined")
    t_y = t_y / norm
    return cross(t_y, n_z), t_y


def pack(t_x1, t_y1, t_x2, t_y2) -> np.ndarray:
    return np.concatenate([t_x1, t_y1, t_x2, t_y2])


def unpack(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_x1, t_y1, t_x2, t_y2) from the 12-vector."""
    return frames[0:3], frames[3:6], frames[6:9], frames[9:12]


def normal(t_x: np.ndarray, t_y: np.ndarray) -> np.ndarray:
    """n_z = t_x x t_y."""
    return cross(t_x, t_y)
