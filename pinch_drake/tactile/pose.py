"""The contact pose a TacTip reports, and the ranges it is trained over (section `dnn`, Fig. fig2).

A flat surface touches the dome. Its pose in the sensor frame S (the fingertip's ``tip_center``
frame: z along the finger's axis out through the dome's apex) is (z, roll, pitch):

- z [m], the depth: how far the surface has pressed into the dome along its own normal, so the
  plane is {x : n . x = R - z} for a dome of radius R (z = the tip's penetration, -signed distance);
- roll phi and pitch theta [rad]: n = R_x(phi) R_y(theta) e_z, the contact normal n pointing from
  the dome's centre into the surface (the n_z of pinch_drake.contact_frames) expressed in S.

SI units and radians throughout; millimetres and degrees only in the names that say so.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

POSE_NAMES = ("z", "roll", "pitch")


def normal_from_pose(roll: float, pitch: float) -> np.ndarray:
    """n in the sensor frame: R_x(roll) R_y(pitch) e_z."""
    cp = math.cos(pitch)
    return np.array([math.sin(pitch), -math.sin(roll) * cp, math.cos(roll) * cp])


def pose_from_normal(n: np.ndarray) -> tuple[float, float]:
    """(roll, pitch) of a contact normal expressed in the sensor frame (inverse of the above)."""
    n = np.asarray(n, dtype=float) / np.linalg.norm(n)
    return math.atan2(-n[1], n[2]), math.asin(max(-1.0, min(1.0, n[0])))


@dc.dataclass(frozen=True)
class PoseRanges:
    """Label ranges [lo, hi] per pose component: z [m], roll and pitch [rad]."""

    z: tuple[float, float] = (0.5e-3, 3.0e-3)
    roll: tuple[float, float] = (math.radians(-8.0), math.radians(8.0))
    pitch: tuple[float, float] = (math.radians(-6.0), math.radians(6.0))

    @classmethod
    def from_widths(cls, z_min_mm: float = 0.5, z_range_mm: float = 2.5,
                    roll_range_deg: float = 16.0, pitch_range_deg: float = 12.0) -> "PoseRanges":
        """The paper's way of stating them: total widths, angles centred on zero."""
        for name, value in (("z range", z_range_mm), ("roll range", roll_range_deg),
                            ("pitch range", pitch_range_deg)):
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"{name}: must be > 0, got {value}")
        if not (math.isfinite(z_min_mm) and z_min_mm > 0):
            raise ValueError(f"z min: must be > 0 mm (the surface must touch), got {z_min_mm}")
        half_roll, half_pitch = math.radians(roll_range_deg) / 2, math.radians(pitch_range_deg) / 2
        return cls(z=(z_min_mm * 1e-3, (z_min_mm + z_range_mm) * 1e-3),
                   roll=(-half_roll, half_roll), pitch=(-half_pitch, half_pitch))

    @property
    def lo(self) -> np.ndarray:
        return np.array([self.z[0], self.roll[0], self.pitch[0]])

    @property
    def hi(self) -> np.ndarray:
        return np.array([self.z[1], self.roll[1], self.pitch[1]])

    def sample(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """n poses uniformly in the ranges, rows [z, roll, pitch]."""
        return self.lo + (self.hi - self.lo) * rng.random((n, 3))

    def scale(self, poses: np.ndarray) -> np.ndarray:
        """Poses mapped to [-1, 1] per component (the network's targets)."""
        return 2.0 * (poses - self.lo) / (self.hi - self.lo) - 1.0

    def unscale(self, scaled: np.ndarray) -> np.ndarray:
        return self.lo + (np.asarray(scaled) + 1.0) * (self.hi - self.lo) / 2.0

    def contains(self, pose: np.ndarray, margin: float = 0.0) -> bool:
        """Inside the ranges widened by ``margin`` times each width on both sides."""
        pad = margin * (self.hi - self.lo)
        return bool(np.all(pose >= self.lo - pad) and np.all(pose <= self.hi + pad))

    def to_dict(self) -> dict:
        """The edges' units: mm and degrees."""
        return {"z_mm": [round(v * 1e3, 9) for v in self.z],
                "roll_deg": [round(math.degrees(v), 9) for v in self.roll],
                "pitch_deg": [round(math.degrees(v), 9) for v in self.pitch]}

    @classmethod
    def from_dict(cls, d: dict) -> "PoseRanges":
        return cls(z=tuple(v * 1e-3 for v in d["z_mm"]),
                   roll=tuple(math.radians(v) for v in d["roll_deg"]),
                   pitch=tuple(math.radians(v) for v in d["pitch_deg"]))
