"""What the renderer is told about a contact: the object's local shape and the load, in the
sensor frame S (the fingertip's ``tip_center`` frame, pose.py).

A ``ContactGeometry`` is the approach ``depth`` [m] of the object into the undeformed dome
along the contact ``normal`` n (unit, from the dome's centre into the object: the n_z of
contact_frames.py), the object's local surface (a plane; a convex sphere of ``curvature``
1 / radius; or the outward unit normals of the polytope faces meeting at the contact: two
for an edge, three or more for a corner), its plane-strain modulus ``object_modulus`` E* [Pa]
(math.inf: rigid) and the ``tangential_force`` [N] it exerts on the gel (its component along n
is ignored). ``contact_geometry_from_shape`` builds one from a station object's convex shape.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np

from pinch_drake.tactile.pose import normal_from_pose


def _unit(v, name: str) -> np.ndarray:
    v = np.asarray(v, dtype=float).reshape(3)
    norm = float(np.linalg.norm(v))
    if not (math.isfinite(norm) and norm > 0):
        raise ValueError(f"contact geometry: {name} must be a non-zero finite 3-vector, got "
                         f"{v.tolist()}")
    return v / norm


@dc.dataclass(frozen=True, eq=False)
class ContactGeometry:
    """The local contact (see the module docstring); depth <= 0 means no contact."""

    depth: float
    normal: np.ndarray = dc.field(default_factory=lambda: np.array([0.0, 0.0, 1.0]))
    curvature: float = 0.0
    faces: tuple = ()
    tangential_force: np.ndarray = dc.field(default_factory=lambda: np.zeros(3))
    object_modulus: float = math.inf

    def __post_init__(self):
        if not math.isfinite(self.depth):
            raise ValueError(f"contact geometry: depth must be finite, got {self.depth}")
        n = _unit(self.normal, "normal")
        object.__setattr__(self, "normal", n)
        if not (math.isfinite(self.curvature) and self.curvature >= 0):
            raise ValueError(f"contact geometry: curvature must be >= 0 1/m (0: flat), got "
                             f"{self.curvature}")
        faces = tuple(_unit(m, "a face normal") for m in self.faces)
        for m in faces:
            if m @ n > -1e-6:
                raise ValueError(f"contact geometry: face normal {m.round(4).tolist()} must "
                                 f"face the dome (m . normal < 0)")
        if faces and self.curvature > 0:
            raise ValueError("contact geometry: give faces (a polytope) or a curvature "
                             "(a sphere), not both")
        object.__setattr__(self, "faces", faces)
        f = np.asarray(self.tangential_force, dtype=float).reshape(3)
        if not np.all(np.isfinite(f)):
            raise ValueError(f"contact geometry: tangential_force must be finite, got "
                             f"{f.tolist()}")
        object.__setattr__(self, "tangential_force", f - (f @ n) * n)
        if not self.object_modulus > 0:
            raise ValueError(f"contact geometry: object_modulus must be > 0 Pa (inf: rigid), "
                             f"got {self.object_modulus}")

    @property
    def kind(self) -> str:
        """'none', 'plane', 'sphere', 'edge' or 'corner'."""
        if self.depth <= 0:
            return "none"
        if len(self.faces) >= 3:
            return "corner"
        if len(self.faces) == 2:
            return "edge"
        return "sphere" if self.curvature > 0 else "plane"

    @property
    def axisymmetric(self) -> bool:
        """A plane or a sphere: the contact is symmetric about the normal."""
        return len(self.faces) <= 1

    @classmethod
    def from_pose(cls, z: float, roll: float, pitch: float, **kwargs) -> "ContactGeometry":
        """A flat surface at the pose (z, roll, pitch) of pose.py."""
        return cls(float(z), normal_from_pose(roll, pitch), **kwargs)

    @classmethod
    def sphere(cls, depth: float, normal, radius: float, **kwargs) -> "ContactGeometry":
        if not (math.isfinite(radius) and radius > 0):
            raise ValueError(f"contact geometry: sphere radius must be > 0 m, got {radius}")
        return cls(depth, normal, curvature=1.0 / radius, **kwargs)

    @classmethod
    def edge(cls, depth: float, normal, direction, angle: float = math.pi / 2,
             **kwargs) -> "ContactGeometry":
        """A straight edge along ``direction`` (made orthogonal to n) of interior dihedral
        ``angle`` [rad], symmetric about n (a cube's edge: pi / 2)."""
        n = _unit(normal, "normal")
        e = _unit(direction, "edge direction")
        e = _unit(e - (e @ n) * n, "edge direction (not along the normal)")
        if not 0 < angle < math.pi:
            raise ValueError(f"contact geometry: edge angle must be in (0, pi) rad, got {angle}")
        beta = (math.pi - angle) / 2  # each face's tilt from the tangent plane
        b = np.cross(n, e)
        faces = (-math.cos(beta) * n + math.sin(beta) * b, -math.cos(beta) * n - math.sin(beta) * b)
        return cls(depth, n, faces=faces, **kwargs)


def contact_geometry_from_shape(shape, R_SO: np.ndarray, p_SO: np.ndarray, depth: float,
                                normal: np.ndarray, tangential_force=np.zeros(3),
                                object_modulus: float = math.inf,
                                face_tolerance: float = 2e-4) -> ContactGeometry:
    """The ContactGeometry of a station object (pinch_drake/convex.py shapes) posed in the sensor
    frame by (R_SO, p_SO), touching the dome along ``normal`` (S) at ``depth``.

    Sphere: its radius. Box and ConvexPolytope: the faces whose planes pass within
    ``face_tolerance`` [m] of the object's point closest to the dome's centre (one: a plane, two:
    an edge, three or more: a corner). Other smooth shapes (cylinder, ellipsoid): a plane, the
    local curvature not modelled."""
    from pinch_drake.convex import Box, ConvexPolytope, Sphere

    n = _unit(normal, "normal")
    common = dict(tangential_force=tangential_force, object_modulus=object_modulus)
    if isinstance(shape, Sphere):
        return ContactGeometry.sphere(depth, n, shape.R, **common)
    if isinstance(shape, (Box, ConvexPolytope)):
        R_SO = np.asarray(R_SO, dtype=float)
        point, _, _ = shape.closest(R_SO.T @ (np.zeros(3) - np.asarray(p_SO, dtype=float)))
        if isinstance(shape, Box):
            h = shape.h
            planes = [(s * np.eye(3)[k], -h[k]) for k in range(3) for s in (1.0, -1.0)]
        else:
            planes = list(zip(shape.A, shape.b))
        faces = tuple(R_SO @ a for a, b in planes if abs(a @ point + b) < face_tolerance)
        faces = tuple(m for m in faces if m @ n < -1e-6)
        if len(faces) >= 2:
            return ContactGeometry(depth, n, faces=faces, **common)
    return ContactGeometry(depth, n, **common)
