"""A simulated TacTip: the camera image of the marker-tipped dome pressed by a flat surface.

The dome is a hemisphere of radius R: the fingertip's r = 15 mm (the paper's tactile fingertips
have r = 0.015 m; the original TacTip's 20 mm dome would not fit the tip it replaces), whose
inside carries white marker pins on concentric rings of 6k markers
(``rings`` = 6 gives the TacTip's 127 markers, 10 gives 331). A pinhole camera sits on the axis
below the dome's centre, looking out through the apex.

A surface at depth z with normal n (see pose.py) indents the dome by h = n.p - (R - z) at each
marker p. The gel spreads that indentation over a width s: w = max(h, 0) smoothed by a quadratic
blend for |h| < s (w = (h + s)^2 / 4s there), so markers just outside the contact move a little.
Each marker then moves by

    -w n                    pressed along the surface normal (flattened onto a tilted plane)
    + k_dil z g e_out       radial dilation away from the contact axis (incompressible gel)
    + k_shear z g t_tilt    shear from the tilt, t_tilt = (n - e_z) in the dome's tangent plane

with g = rho / a inside the contact circle (radius a = sqrt(2 R z - z^2), rho the distance from
the contact axis) and a / rho outside it: the gel squeezed out of the contact spreads outwards and
decays with distance like a 2-D source of dilation. Each marker is then drawn as an anti-aliased
dot, blurred, on a membrane lit brighter towards the rim, with camera noise.

Each sensor is built differently (the paper's reason for one network per sensor): its id seeds
the marker jitter, the camera's offset and tilt, and the amount of gel (s, k_dil, k_shear).
Frames are rendered at ``scale`` x (240 x 135) pixels; scale 2 (480 x 270, a 1920 x 1080 camera
binned 4x) is the default because the processing (process.py) brings every size to 240 x 135.
"""

from __future__ import annotations

import dataclasses as dc
import math

import cv2
import numpy as np
from pydrake.math import RotationMatrix

from pinch_drake.tactile.pose import normal_from_pose

PROCESSED_SIZE = (240, 135)  # (width, height) after processing, the paper's
_SHIFT = 4  # cv2 drawing: coordinates in 1/16 pixel
NO_CONTACT = -1.0  # a depth [m] far enough from the dome that nothing touches


@dc.dataclass(frozen=True)
class RenderConfig:
    """The design every sensor shares; lengths in metres, brightness in grey levels."""

    dome_radius: float = 0.015
    rings: int = 6
    outer_ring_polar_deg: float = 70.0
    marker_radius: float = 0.0006
    camera_below_centre: float = 0.008
    focal_per_width: float = 0.24  # focal length / image width (about 130 deg across)
    scale: int = 2
    membrane: float = 40.0
    marker: float = 215.0
    rim_light: float = 30.0
    blur_px_at_240: float = 0.5
    noise: float = 3.0
    spread: float = 0.0003  # s
    dilation: float = 0.4  # k_dil
    shear: float = 2.0  # k_shear

    @property
    def size(self) -> tuple[int, int]:
        return PROCESSED_SIZE[0] * self.scale, PROCESSED_SIZE[1] * self.scale

    @property
    def num_markers(self) -> int:
        return 1 + 3 * self.rings * (self.rings + 1)


@dc.dataclass(frozen=True)
class Fabrication:
    """One sensor's departures from the design, drawn from its id."""

    marker_jitter: np.ndarray  # (N, 2) polar/azimuthal offsets [rad]
    camera_offset: np.ndarray  # [m] in the sensor frame
    camera_tilt: np.ndarray  # (rx, ry) [rad]
    gel: float  # scales spread, dilation and shear

    @classmethod
    def of_sensor(cls, sensor_id: int, num_markers: int) -> "Fabrication":
        rng = np.random.default_rng([7919, int(sensor_id)])
        return cls(marker_jitter=rng.normal(0.0, 0.004, (num_markers, 2)),
                   camera_offset=rng.normal(0.0, [0.3e-3, 0.3e-3, 0.4e-3]),
                   camera_tilt=rng.normal(0.0, math.radians(1.0), 2),
                   gel=float(rng.uniform(0.85, 1.15)))


def marker_directions(rings: int, outer_polar: float, jitter: np.ndarray) -> np.ndarray:
    """Unit vectors to the markers: one at the apex and 6k on ring k = 1..rings (polar angle
    k / rings * outer_polar, the TacTip's concentric layout), each moved by its jitter."""
    polar, azimuth = [0.0], [0.0]
    for k in range(1, rings + 1):
        polar += [k / rings * outer_polar] * (6 * k)
        azimuth += list(np.arange(6 * k) * (2 * math.pi / (6 * k)) + (k % 2) * math.pi / (6 * k))
    polar = np.array(polar) + jitter[:, 0]
    azimuth = np.array(azimuth) + jitter[:, 1]
    return np.stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                     np.cos(polar)], axis=1)


class TacTipRenderer:
    """Renders sensor ``sensor_id``'s camera frame for a contact pose (uint8, height x width)."""

    def __init__(self, sensor_id: int, config: RenderConfig = RenderConfig()):
        self.sensor_id = int(sensor_id)
        self.config = c = config
        self.fabrication = fab = Fabrication.of_sensor(sensor_id, c.num_markers)
        self._markers = c.dome_radius * marker_directions(
            c.rings, math.radians(c.outer_ring_polar_deg), fab.marker_jitter)
        rx, ry = fab.camera_tilt
        # The camera frame C is S tilted slightly; R_CS maps sensor-frame vectors into C.
        R_SC = RotationMatrix.MakeXRotation(rx) @ RotationMatrix.MakeYRotation(ry)
        self._R_CS = R_SC.inverse().matrix()
        self._p_SC = np.array([0.0, 0.0, -c.camera_below_centre]) + fab.camera_offset
        width, height = c.size
        self._focal = c.focal_per_width * width
        self._centre = np.array([width / 2.0, height / 2.0])
        self._spread = c.spread * fab.gel
        self._dilation = c.dilation * fab.gel
        self._shear = c.shear * fab.gel
        self._background = self._membrane_image()

    def _project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and depths (N,) of points in the sensor frame."""
        p_C = (points - self._p_SC) @ self._R_CS.T
        return self._focal * p_C[:, :2] / p_C[:, 2:3] + self._centre, p_C[:, 2]

    def _membrane_image(self) -> np.ndarray:
        """The dark membrane inside the dome's silhouette, brighter towards the lit rim."""
        c = self.config
        width, height = c.size
        rim = c.dome_radius * np.array([[math.sin(t), 0.0, math.cos(t)] for t in
                                        [math.radians(c.outer_ring_polar_deg + 8.0)]])
        (rim_px,), _ = self._project(rim)
        radius = rim_px[0] - self._centre[0]
        u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
        rho = np.hypot(u - self._centre[0], v - self._centre[1]) / radius
        image = np.where(rho <= 1.0, c.membrane + c.rim_light * rho ** 2, 8.0)
        return image.astype(np.float32)

    def marker_pixels(self, z: float, roll: float, pitch: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the markers appear (N, 2) [px] and their radii (N,) [px] for the contact pose."""
        R = self.config.dome_radius
        p = self._markers
        n = normal_from_pose(roll, pitch)
        h = p @ n - (R - z)
        s = self._spread
        w = np.where(h > s, h, np.where(h > -s, (h + s) ** 2 / (4 * s), 0.0))
        out = p - np.outer(p @ n, n)
        rho = np.linalg.norm(out, axis=1)
        e_out = out / np.maximum(rho, 1e-9)[:, None]
        depth = max(z, 0.0)
        a = math.sqrt(max(2 * R * depth - depth ** 2, 0.0))  # radius of the contact circle
        g = np.where(rho < a, rho / max(a, 1e-12), a / np.maximum(rho, 1e-12))
        radial = p / R
        tilt = n - np.array([0.0, 0.0, 1.0])
        t_tilt = tilt - (radial @ tilt)[:, None] * radial
        lateral = depth * g
        moved = (p - np.outer(w, n) + (self._dilation * lateral)[:, None] * e_out
                 + (self._shear * lateral)[:, None] * t_tilt)
        pixels, camera_depth = self._project(moved)
        return pixels, self._focal * self.config.marker_radius / camera_depth

    def render(self, z: float, roll: float, pitch: float,
               rng: np.random.Generator | None = None) -> np.ndarray:
        """The camera frame for the pose; ``rng`` draws the camera noise (None: noise-free)."""
        c = self.config
        pixels, radii = self.marker_pixels(z, roll, pitch)
        dots = np.zeros(self._background.shape, np.float32)
        fixed = np.round(pixels * (1 << _SHIFT)).astype(np.int32)
        fixed_r = np.round(radii * (1 << _SHIFT)).astype(np.int32)
        for (u, v), r in zip(fixed, fixed_r):
            cv2.circle(dots, (int(u), int(v)), int(r), 1.0, -1, cv2.LINE_AA, _SHIFT)
        sigma = c.blur_px_at_240 * c.scale
        dots = cv2.GaussianBlur(dots, (0, 0), sigma)
        image = self._background + (c.marker - self._background) * dots
        if rng is not None and c.noise > 0:
            image += c.noise * rng.standard_normal(image.shape, dtype=np.float32)
        return np.clip(image, 0, 255).astype(np.uint8)

    def reference(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The no-contact frame."""
        return self.render(NO_CONTACT, 0.0, 0.0, rng)
