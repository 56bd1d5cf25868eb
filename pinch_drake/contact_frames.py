"""The contact-frame convention, in one place.

Contact frame i is (t_x, t_y, n_z), right-handed, n_z pointing from the fingertip centre into the
object, so the contact point is p_t + r n_z. The port layout is the 12-vector
[t_x1, t_y1, t_x2, t_y2] in the hand frame.

Two conventions, for two uses:

- **Measured frames** (the ``contact_frames`` ports of the stations and the tactile estimator):
  t_y_i is finger i's own base y axis projected on the contact tangent plane
  (``tangents_from_normal(n_z, hand.finger_y[i])``), as a tactile sensor on that finger reports
  it. Only the normal n_z is a measurement: a sensor pressed on a flat surface cannot see the
  rotation of the tangents about n_z.
- **Controller frames** (``mirror_frames``): the tangents the controller uses in eqs. (control)
  and (psiall) are re-derived from the measured normals. With u the hand's reference axis made
  orthogonal to t1t2, t_y1 is u projected on plane 1 and t_y2 is -u projected on plane 2. At
  any state meeting condition 1 (t1t2 parallel to c1c2, i.e. n_z2 - n_z1 parallel to t1t2), frame
  2 is then the mirror image of frame 1 through the plane normal to t1t2, with t_y flipped, so the
  two fingers' versions of condition 3 agree: t_y1.t1t2 = t_y2.t1t2 (= sin beta_psi) and
  t_x1.t1t2 = -t_x2.t1t2 (= sin beta_phi), and the paper's equilibrium exists wherever condition 1
  holds. Neither the paper's own t_y1 ~ t_y2 (an earlier DESIGN.md; inconsistent unless
  t_y.t1t2 = 0, it squeezes a trapezoid out of the grasp) nor the per-finger frames above (consistent only when
  |n_z1.y| = |n_z2.y|; an off-plane trapezoid or sphere grasp then drifts at ~1e-4 rad/s forever
  on the rigid reference model) has that property. Passivity (the appendix) holds for any frames.
"""

from __future__ import annotations

import numba
import numpy as np



_TANGENT_ERRORS = ("contact normal {} is zero or not finite: no contact frame",
                   "contact normal {} is parallel to the tangent reference axis: t_y is undefined")


@numba.njit(cache=True)
def cross3(a, b) -> tuple:
    """a x b as a tuple, for compiled code: 3-vectors on the stack, not the heap."""
    return (a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0])


@numba.njit(cache=True)
def cross(a, b):
    """a x b for 3-vectors, compiled (np.cross costs ten times more on one pair)."""
    c = cross3(a, b)
    return np.array([c[0], c[1], c[2]])


@numba.njit(cache=True)
def _tangents(n_z, y_ref, out, offset) -> int:
    """Write [t_x, t_y] of ``tangents_from_normal`` into ``out[offset:offset + 6]``; the status
    0, 1 (n_z zero or not finite) or 2 (n_z parallel to y_ref). Compiled, like ``mirror_status``:
    on 3-vectors numpy's per-call overhead would be the whole cost of a controller step."""
    nn = np.sqrt(n_z[0] * n_z[0] + n_z[1] * n_z[1] + n_z[2] * n_z[2])
    if not (nn > 0.0 and nn < np.inf):
        return 1
    n = (n_z[0] / nn, n_z[1] / nn, n_z[2] / nn)
    k = y_ref[0] * n[0] + y_ref[1] * n[1] + y_ref[2] * n[2]
    t = (y_ref[0] - k * n[0], y_ref[1] - k * n[1], y_ref[2] - k * n[2])
    norm = np.sqrt(t[0] * t[0] + t[1] * t[1] + t[2] * t[2])
    if norm < 1e-6:
        return 2
    t_y = (t[0] / norm, t[1] / norm, t[2] / norm)
    t_x = cross3(t_y, n)
    for i in range(3):
        out[offset + i] = t_x[i]
        out[offset + 3 + i] = t_y[i]
    return 0


def _raise(status: int, n_z: np.ndarray) -> None:
    raise ValueError(_TANGENT_ERRORS[status - 1].format(list(n_z)))


def tangents_from_normal(n_z: np.ndarray, y_ref: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(t_x, t_y): t_y is y_ref projected on the plane normal to n_z, t_x = t_y x n_z."""
    t = np.empty(6)
    n_z = np.asarray(n_z, dtype=float)
    status = _tangents(n_z, np.asarray(y_ref, dtype=float), t, 0)
    if status:
        _raise(status, n_z)
    return t[0:3], t[3:6]


@numba.njit(cache=True)
def mirror_status(frames, t1t2, reference, out) -> int:
    """``mirror_frames`` compiled, for the controller's step: writes the 12 frames into ``out``
    and returns 0, or 2 (finger - 1) + the status of ``_tangents`` on that finger's normal."""
    k = reference[0] * t1t2[0] + reference[1] * t1t2[1] + reference[2] * t1t2[2]
    u = (reference[0] - k * t1t2[0], reference[1] - k * t1t2[1], reference[2] - k * t1t2[2])
    status = _tangents(cross3(frames[0:3], frames[3:6]), u, out, 0)
    if status:
        return status
    status = _tangents(cross3(frames[6:9], frames[9:12]), (-u[0], -u[1], -u[2]), out, 6)
    return 2 + status if status else 0


def raise_mirror_status(status: int, frames: np.ndarray) -> None:
    """The ValueError of a non-zero ``mirror_status``, naming the finger and its normal."""
    finger = 1 + (status - 1) // 2
    n_z = normal(frames[6 * finger - 6:6 * finger - 3], frames[6 * finger - 3:6 * finger])
    raise ValueError(f"finger {finger}: "
                     + _TANGENT_ERRORS[(status - 1) % 2].format(n_z.tolist()))


def mirror_frames(frames: np.ndarray, t1t2: np.ndarray, reference: np.ndarray) -> np.ndarray:
    """The controller frames [t_x1, t_y1, t_x2, t_y2]: the normals of ``frames`` (any tangents),
    tangents from +-u, u = ``reference`` orthogonalised against the unit vector ``t1t2``."""
    frames, out = np.asarray(frames, dtype=float), np.empty(12)
    status = mirror_status(frames, np.asarray(t1t2, dtype=float),
                           np.asarray(reference, dtype=float), out)
    if status:
        raise_mirror_status(status, frames)
    return out


def pack(t_x1, t_y1, t_x2, t_y2) -> np.ndarray:
    return np.concatenate([t_x1, t_y1, t_x2, t_y2])


def unpack(frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(t_x1, t_y1, t_x2, t_y2) from the 12-vector."""
    return frames[0:3], frames[3:6], frames[6:9], frames[9:12]


def normal(t_x: np.ndarray, t_y: np.ndarray) -> np.ndarray:
    """n_z = t_x x t_y."""
    return cross(t_x, t_y)
