"""A simulated TacTip: the camera image of the marker-tipped dome pressed by an object.

The dome is a hemisphere of radius R: the fingertip's r = 15 mm (the paper's tactile fingertips
have r = 0.015 m; the original TacTip's 20 mm dome would not fit the tip it replaces), whose
inside carries white-tipped pins on concentric rings of 6k markers
(``rings`` = 6 gives the TacTip's 127 markers, 10 gives 331). A camera sits on the axis below
the dome's centre, looking out through the apex.

Two models of how the markers move, chosen by ``RenderConfig``:

- **gel** (the default): the dome is an incompressible elastic gel layer pressed by the
  object's actual local shape, with normal and tangential load (gel.py: contact pressure from a
  boundary-element solve, surface displacement from the layer's Green's tensor, pins that stay
  normal to the skin and so amplify its slope). Imaging: a pinhole camera with OpenCV's lens
  distortion (k1, k2), an LED ring at the base lighting the membrane and the pins' tips
  (Lambertian shading and a specular highlight per tip), each tip a disc drawn as the ellipse
  it projects to (round at the centre, foreshortened towards the rim), vignetting (cos^4 of the
  field angle), markers outside the lens's field stop not seen, defocus blur and camera noise.
  Entry point ``render_contact(ContactGeometry, rng)``; ``render(z, roll, pitch, rng)`` is a
  flat surface at that pose.
- **kinematic** (set ``spread``, ``dilation`` and ``shear``, as the shipped networks' data
  configurations do): the earlier model, kept so that those networks see the frames they were
  trained on. A plane indents the dome by h = n.p - (R - z) at each marker, smoothed over the
  width s; markers are pushed along -n, dilated away from the contact axis (k_dil z g) and
  sheared by the tilt (k_shear z g), g = rho / a inside the contact circle and a / rho outside.
  It moves every marker like a zoom; it ignores the object's shape and any tangential load.

Each sensor is built differently (the paper's reason for one network per sensor): its id seeds
the marker jitter, the camera's offset and tilt, the amount of gel (its thickness, or the
kinematic model's s, k_dil, k_shear) and, for the gel model, the gel's modulus, the pin
length, the lens distortion, the LEDs' brightness and the ring's rotation.
Frames are rendered at ``scale`` x (240 x 135) pixels; scale 2 (480 x 270, a 1920 x 1080 camera
binned 4x) is the default because the processing (process.py) brings every size to 240 x 135.
"""

from __future__ import annotations

import dataclasses as dc
import math

import cv2
import numpy as np
from pydrake.math import RotationMatrix

from pinch_drake.tactile.gel import DomeGel, GelLayer
from pinch_drake.tactile.geometry import ContactGeometry
from pinch_drake.tactile.pose import normal_from_pose

PROCESSED_SIZE = (240, 135)  # (width, height) after processing, the paper's
_SHIFT = 4  # cv2 drawing: coordinates in 1/16 pixel
NO_CONTACT = -1.0  # a depth [m] far enough from the dome that nothing touches


@dc.dataclass(frozen=True)
class RenderConfig:
    """The design every sensor shares; lengths in metres, brightness in grey levels.

    ``spread``, ``dilation`` and ``shear`` (s, k_dil, k_shear) select the kinematic model when
    set (all three); None (the default) selects the gel model, whose own parameters follow."""

    dome_radius: float = 0.015
    rings: int = 6
    outer_ring_polar_deg: float = 70.0
    marker_radius: float = 0.0006  # the pin tip disc (kinematic model: the marker dot)
    camera_below_centre: float = 0.008
    focal_per_width: float = 0.30  # focal length / image width (kinematic model: 0.24)
    scale: int = 2
    membrane: float = 40.0
    marker: float = 215.0
    rim_light: float = 30.0
    blur_px_at_240: float = 0.4
    noise: float = 3.0
    spread: float | None = None  # s [m] (kinematic model)
    dilation: float | None = None  # k_dil (kinematic model)
    shear: float | None = None  # k_shear (kinematic model)
    gel_modulus: float = 2.5e5  # E* [Pa], as TactileConfig.gel_modulus
    gel_thickness: float = 0.012  # skin to window along the dome's normal [m]
    pin_length: float = 0.002  # root on the skin to the marker at its tip [m]
    friction: float = 1.0  # skin-object friction coefficient (partial slip)
    lens_k1: float = -0.25  # OpenCV radial distortion (barrel)
    lens_k2: float = 0.05
    field_stop_deg: float = 62.0  # half-angle of the lens's field of view
    leds: int = 6
    led_ring: float = 0.9  # LED ring radius / dome radius, in the base plane
    highlight: float = 60.0  # grey levels of a tip's specular highlight at full strength
    vignetting: float = 0.25  # 0: none, 1: the full cos^4 fall-off

    def __post_init__(self):
        legacy = [self.spread, self.dilation, self.shear]
        if any(v is None for v in legacy) and any(v is not None for v in legacy):
            raise ValueError("render config: spread, dilation and shear select the kinematic "
                             f"model together: set all three or none, got {legacy}")
        if not (isinstance(self.scale, int) and self.scale >= 1):
            raise ValueError(f"render config: scale must be an integer >= 1, got {self.scale}")

    @property
    def model(self) -> str:
        """'kinematic' or 'gel'."""
        return "kinematic" if self.spread is not None else "gel"

    @property
    def size(self) -> tuple[int, int]:
        return PROCESSED_SIZE[0] * self.scale, PROCESSED_SIZE[1] * self.scale

    @property
    def num_markers(self) -> int:
        return 1 + 3 * self.rings * (self.rings + 1)


# The kinematic model as the shipped networks' data configurations set it (models/tactile/*.json).
KINEMATIC = dict(spread=0.0003, dilation=0.4, shear=2.0, focal_per_width=0.24, blur_px_at_240=0.5)


@dc.dataclass(frozen=True)
class Fabrication:
    """One sensor's departures from the design, drawn from its id (the gel model's own, last
    five, from a second stream, so the kinematic model's draws are those it always had)."""

    marker_jitter: np.ndarray  # (N, 2) polar/azimuthal offsets [rad]
    camera_offset: np.ndarray  # [m] in the sensor frame
    camera_tilt: np.ndarray  # (rx, ry) [rad]
    gel: float  # scales the gel's thickness (kinematic model: spread, dilation and shear)
    modulus: float = 1.0  # scales the gel's modulus
    pin_length: float = 1.0  # scales the pins' length
    lens_k1: float = 0.0  # added to the lens's k1
    led_gains: np.ndarray = dc.field(default_factory=lambda: np.ones(1))  # per LED
    led_phase: float = 0.0  # the LED ring's rotation [rad]

    @classmethod
    def of_sensor(cls, sensor_id: int, num_markers: int, leds: int = 6) -> "Fabrication":
        rng = np.random.default_rng([7919, int(sensor_id)])
        common = dict(marker_jitter=rng.normal(0.0, 0.004, (num_markers, 2)),
                      camera_offset=rng.normal(0.0, [0.3e-3, 0.3e-3, 0.4e-3]),
                      camera_tilt=rng.normal(0.0, math.radians(1.0), 2),
                      gel=float(rng.uniform(0.85, 1.15)))
        own = np.random.default_rng([7919, int(sensor_id), 2])
        return cls(**common, modulus=float(own.uniform(0.85, 1.15)),
                   pin_length=float(own.uniform(0.85, 1.15)),
                   lens_k1=float(own.normal(0.0, 0.03)),
                   led_gains=np.clip(own.normal(1.0, 0.1, max(leds, 1)), 0.6, 1.4),
                   led_phase=float(own.uniform(0.0, 2 * math.pi / max(leds, 1))))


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


def _noise_bank(sensor_id: int, size: int) -> np.ndarray:
    """Gaussian samples from which each frame's camera noise is a randomly placed window:
    drawing 130 000 normals per frame would cost more than the rest of the frame (measured:
    2.8 ms against about 1 ms)."""
    return np.random.default_rng([7919, int(sensor_id), 3]).standard_normal(
        4 * size, dtype=np.float32)


class TacTipRenderer:
    """Renders sensor ``sensor_id``'s camera frame for a contact (uint8, height x width)."""

    def __init__(self, sensor_id: int, config: RenderConfig = RenderConfig()):
        self.sensor_id = int(sensor_id)
        self.config = c = config
        self.fabrication = fab = Fabrication.of_sensor(sensor_id, c.num_markers, c.leds)
        self._directions = marker_directions(
            c.rings, math.radians(c.outer_ring_polar_deg), fab.marker_jitter)
        self._markers = c.dome_radius * self._directions
        rx, ry = fab.camera_tilt
        # The camera frame C is S tilted slightly; R_CS maps sensor-frame vectors into C.
        R_SC = RotationMatrix.MakeXRotation(rx) @ RotationMatrix.MakeYRotation(ry)
        self._R_CS = R_SC.inverse().matrix()
        self._p_SC = np.array([0.0, 0.0, -c.camera_below_centre]) + fab.camera_offset
        width, height = c.size
        self._focal = c.focal_per_width * width
        self._centre = np.array([width / 2.0, height / 2.0])
        if c.model == "kinematic":
            self._spread = c.spread * fab.gel
            self._dilation = c.dilation * fab.gel
            self._shear = c.shear * fab.gel
            self._background = self._membrane_image()
            return
        self.layer = GelLayer(c.gel_modulus * fab.modulus, c.gel_thickness * fab.gel)
        self._pin_length = c.pin_length * fab.pin_length
        self.gel = DomeGel(c.dome_radius, self._pin_length, self._directions, self.layer,
                           c.friction)
        self._tips_at_rest = (c.dome_radius - self._pin_length) * self._directions
        self._camera_matrix = np.array([[self._focal, 0.0, self._centre[0]],
                                        [0.0, self._focal, self._centre[1]], [0.0, 0.0, 1.0]])
        self._distortion = np.array([c.lens_k1 + fab.lens_k1, c.lens_k2, 0.0, 0.0, 0.0])
        self._rvec = cv2.Rodrigues(self._R_CS)[0]
        self._tvec = -self._R_CS @ self._p_SC
        angles = fab.led_phase + np.arange(c.leds) * 2 * math.pi / c.leds
        self._leds = np.stack([c.led_ring * c.dome_radius * np.cos(angles),
                               c.led_ring * c.dome_radius * np.sin(angles),
                               np.zeros(c.leds)], axis=1)
        self._led_gains = fab.led_gains[:c.leds]
        self._background, self._gain = self._gel_membrane_image()
        self._lit_background = self._background * self._gain
        self._bank = _noise_bank(sensor_id, width * height)
        self.gel.table(ContactGeometry(1e-3))  # the flat-contact responses, built once

    # ---- the kinematic model ----------------------------------------------------------------

    def _project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pixel coordinates (N, 2) and depths (N,) of points in the sensor frame (pinhole)."""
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

    def _kinematic_pixels(self, z: float, roll: float, pitch: float):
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

    def _kinematic_render(self, z, roll, pitch, rng) -> np.ndarray:
        c = self.config
        pixels, radii = self._kinematic_pixels(z, roll, pitch)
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

    # ---- the gel model ----------------------------------------------------------------------

    def _light(self, points: np.ndarray, normals: np.ndarray, specular: bool):
        """LED ring light at ``points`` (N, 3) of surfaces facing ``normals``: the Lambertian
        sum over LEDs of gain cos / d^2 (normalised to 1 at the apex under a flat ring) and, if
        ``specular``, the Blinn-Phong highlight towards the camera (exponent 40)."""
        to_led = self._leds[None, :, :] - points[:, None, :]
        d2 = np.einsum("nkj,nkj->nk", to_led, to_led)
        l_hat = to_led / np.sqrt(d2)[..., None]
        cos = np.maximum(np.einsum("nkj,nj->nk", l_hat, normals), 0.0)
        apex = self.config.dome_radius ** 2 * (1 + self.config.led_ring ** 2)
        diffuse = (cos * apex / d2) @ self._led_gains / len(self._led_gains)
        if not specular:
            return diffuse, None
        view = self._p_SC[None, :] - points
        view /= np.linalg.norm(view, axis=1)[:, None]
        half = l_hat + view[:, None, :]
        half /= np.linalg.norm(half, axis=2)[..., None]
        spec = np.maximum(np.einsum("nkj,nj->nk", half, normals), 0.0) ** 40
        return diffuse, spec @ self._led_gains / len(self._led_gains)

    def _gel_membrane_image(self) -> tuple[np.ndarray, np.ndarray]:
        """(background, gain): the membrane lit by the LED ring as each pixel's ray sees it
        through the lens, and the vignetting gain (cos^4 of the field angle, mixed in by
        ``vignetting``); black outside the field stop."""
        c = self.config
        width, height = c.size
        u, v = np.meshgrid(np.arange(width) + 0.5, np.arange(height) + 0.5)
        pixels = np.stack([u.ravel(), v.ravel()], axis=1).reshape(-1, 1, 2)
        normalised = cv2.undistortPoints(
            pixels, self._camera_matrix, self._distortion,
            criteria=(cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 20, 1e-6)).reshape(-1, 2)
        rays_C = np.concatenate([normalised, np.ones((len(normalised), 1))], axis=1)
        rays_C /= np.linalg.norm(rays_C, axis=1)[:, None]
        rays = rays_C @ self._R_CS  # into S
        # The membrane: where the ray from the camera meets the dome's inner surface.
        o = self._p_SC
        radius = c.dome_radius
        b = rays @ o
        t = -b + np.sqrt(np.maximum(b * b - (o @ o - radius * radius), 0.0))
        hit = o + t[:, None] * rays
        inward = -hit / radius
        diffuse, _ = self._light(hit, inward, specular=False)
        field_cos = rays_C[:, 2]
        inside = (field_cos > math.cos(math.radians(c.field_stop_deg))) & (hit[:, 2] > 0)
        membrane = np.where(inside, c.membrane + c.rim_light * np.clip(diffuse - 0.5, 0, 2),
                            8.0)
        gain = (1.0 - c.vignetting) + c.vignetting * field_cos ** 4
        shape = (height, width)
        self._field_stop = math.cos(math.radians(c.field_stop_deg))
        return (membrane.reshape(shape).astype(np.float32),
                gain.reshape(shape).astype(np.float32))

    def marker_state(self, geometry: ContactGeometry) -> dict:
        """Gel model: per marker the pin tip in S (N, 3), its image ellipse (centre (N, 2) [px],
        semi-axes (N, 2) [px], angle (N,) [deg]), its brightness and highlight (N,) and
        whether the camera sees it (N,)."""
        c = self.config
        pins = self.gel.pins(geometry)
        tips = self._tips_at_rest + pins.displacement
        fx, fy, fz = (-pins.direction).T  # the tip's disc faces back along the pin, inwards
        # Two radii of the disc: a1 = facing x e_z (horizontal), a2 = facing x a1 (written
        # out: np.cross on (N, 3) costs more than the rest of this function).
        norm = np.sqrt(fx * fx + fy * fy)
        flat = norm < 1e-9
        a1x = np.where(flat, 1.0, fy / np.where(flat, 1.0, norm))
        a1y = np.where(flat, 0.0, -fx / np.where(flat, 1.0, norm))
        a1 = np.stack([a1x, a1y, np.zeros_like(a1x)], axis=1)
        a2 = np.stack([-fz * a1y, fz * a1x, fx * a1y - fy * a1x], axis=1)
        r = c.marker_radius
        points = np.concatenate([tips, tips + r * a1, tips + r * a2])
        projected, _ = cv2.projectPoints(points, self._rvec, self._tvec, self._camera_matrix,
                                         self._distortion)
        projected = projected.reshape(3, -1, 2)
        centre = projected[0]
        # The ellipse with conjugate radii f1, f2 (the columns of M): its semi-axes are M's
        # singular values, its major axis M's first left singular vector (2 x 2 in closed
        # form: batched np.linalg.svd costs 0.5 ms here).
        (m00, m10), (m01, m11) = (projected[1] - centre).T, (projected[2] - centre).T
        e, f = (m00 + m11) / 2, (m00 - m11) / 2
        g, h = (m10 + m01) / 2, (m10 - m01) / 2
        q, w = np.hypot(e, h), np.hypot(f, g)
        axes = np.stack([q + w, np.abs(q - w)], axis=1)
        angle = np.degrees((np.arctan2(g, f) + np.arctan2(h, e)) / 2)
        p_C = (tips - self._p_SC) @ self._R_CS.T
        visible = p_C[:, 2] / np.sqrt(np.einsum("ij,ij->i", p_C, p_C)) > self._field_stop
        diffuse, spec = self._light(tips, -pins.direction, specular=True)
        return dict(tips=tips, centre=centre, axes=axes, angle=angle, visible=visible,
                    brightness=np.clip(0.95 + 0.25 * diffuse, 0.0, 1.15), highlight=spec)

    def _gel_render(self, geometry: ContactGeometry, rng) -> np.ndarray:
        c = self.config
        state = self.marker_state(geometry)
        width, height = c.size
        layer = np.zeros((height, width), np.float32)
        centre = state["centre"]
        one = 1 << _SHIFT
        ok = (state["visible"] & np.all(np.isfinite(centre), axis=1)
              & (centre[:, 0] > -8) & (centre[:, 0] < width + 8)
              & (centre[:, 1] > -8) & (centre[:, 1] < height + 8))
        iu = np.clip(centre[ok, 0].astype(int), 0, width - 1)
        iv = np.clip(centre[ok, 1].astype(int), 0, height - 1)
        colour = (c.marker * state["brightness"][ok] - self._background[iv, iu]).tolist()
        fixed = np.round(centre[ok] * one).astype(np.int64).tolist()
        axes = np.maximum(np.round(state["axes"][ok] * one), 1).astype(np.int64)
        small = (axes * 2 // 5).tolist()
        axes = axes.tolist()
        angle = state["angle"][ok].tolist()
        spot = (state["highlight"][ok] * c.highlight).tolist()
        ellipse, aa = cv2.ellipse, cv2.LINE_AA
        for (u, v), ax, sm, an, co, sp in zip(fixed, axes, small, angle, colour, spot):
            ellipse(layer, (u, v), ax, an, 0.0, 360.0, co, -1, aa, _SHIFT)
            if sp > 2.0:
                ellipse(layer, (u, v), sm, an, 0.0, 360.0, sp, -1, aa, _SHIFT)
        layer = cv2.GaussianBlur(layer, (0, 0), c.blur_px_at_240 * c.scale)
        image = cv2.multiply(layer, self._gain)
        image += self._lit_background
        if rng is not None and c.noise > 0:
            size = width * height
            start = int(rng.integers(0, len(self._bank) - size))
            image += (c.noise * (1.0 if rng.random() < 0.5 else -1.0)) * self._bank[
                start:start + size].reshape(height, width)
        np.clip(image, 0, 255, out=image)
        return image.astype(np.uint8)

    # ---- the interface ----------------------------------------------------------------------

    def marker_pixels(self, z: float, roll: float, pitch: float) -> tuple[np.ndarray, np.ndarray]:
        """Where the markers appear (N, 2) [px] and their radii (N,) [px] (gel model: the
        ellipses' semi-major axes) for a flat surface at the pose."""
        if self.config.model == "kinematic":
            return self._kinematic_pixels(z, roll, pitch)
        state = self.marker_state(ContactGeometry.from_pose(z, roll, pitch))
        return state["centre"], state["axes"][:, 0]

    def render_contact(self, geometry: ContactGeometry,
                       rng: np.random.Generator | None = None) -> np.ndarray:
        """The camera frame for the contact; ``rng`` draws the camera noise (None: noise-free).
        The kinematic model sees only the depth and the normal (a plane)."""
        if self.config.model == "kinematic":
            from pinch_drake.tactile.pose import pose_from_normal

            return self._kinematic_render(geometry.depth if geometry.depth > 0 else NO_CONTACT,
                                          *pose_from_normal(geometry.normal), rng)
        return self._gel_render(geometry, rng)

    def render(self, z: float, roll: float, pitch: float,
               rng: np.random.Generator | None = None) -> np.ndarray:
        """The camera frame for a flat surface at the pose (z, roll, pitch)."""
        if self.config.model == "kinematic":
            return self._kinematic_render(z, roll, pitch, rng)
        return self._gel_render(ContactGeometry.from_pose(z, roll, pitch), rng)

    def reference(self, rng: np.random.Generator | None = None) -> np.ndarray:
        """The no-contact frame."""
        return self.render(NO_CONTACT, 0.0, 0.0, rng)
