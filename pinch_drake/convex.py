"""Closest points on convex objects, for the rigid contact model of the reference station.

Hand-written rather than SceneGraph's point queries: those do not take convex meshes, and a
box query costs 23.6 us here against 44.9 us through a QueryObject with its pose update.

Every shape answers one query in its own frame G: for a point p, ``closest(p)`` returns
(c, n, d): the closest point c of the surface, the outward unit normal n there and the signed
distance d of p (negative inside). Outside the shape n = (p - c) / d, which is continuous in p
even across edges and corners, so a tip sphere rolling over an edge sees a smoothly turning
normal. The shapes: ``Box``, ``Sphere``, ``Cylinder``, ``ConvexPolytope`` (from vertices, e.g. an
OBJ mesh) and ``ImplicitConvexShape`` (any smooth convex f(x) <= 0 with its gradient;
``Ellipsoid`` is one), so a new shape needs only a function and its gradient.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull, QhullError

PLANE_TOLERANCE = 1e-9  # m: how far a point may be off a face plane and still be on the face
MESH_TOLERANCE = 1e-6  # m: how far a mesh vertex may be off its face's hull plane (OBJ rounding)


class ConvexShape:
    """A convex solid; subclasses implement ``closest``."""

    def closest(self, p: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """(closest surface point, outward unit normal there, signed distance of p)."""
        raise NotImplementedError


class Box(ConvexShape):
    """The box |x_k| <= h_k, centred on the frame origin."""

    def __init__(self, half_extents):
        self.h = np.asarray(half_extents, dtype=float)
        if self.h.shape != (3,) or not np.all(self.h > 0):
            raise ValueError(f"Box: half extents must be 3 positive numbers, got {half_extents}")

    def closest(self, p):
        c = np.clip(p, -self.h, self.h)
        diff = p - c
        d = math.sqrt(diff @ diff)
        if d > 0:
            return c, diff / d, d
        depth = self.h - np.abs(p)  # inside: the nearest face
        k = int(np.argmin(depth))
        n = np.zeros(3)
        n[k] = 1.0 if p[k] >= 0 else -1.0
        c = p.copy()
        c[k] = n[k] * self.h[k]
        return c, n, -depth[k]


class Sphere(ConvexShape):
    """The ball |x| <= R."""

    def __init__(self, radius: float):
        if not radius > 0:
            raise ValueError(f"Sphere: radius must be > 0, got {radius}")
        self.R = float(radius)

    def closest(self, p):
        norm = math.sqrt(p @ p)
        if norm == 0:
            raise ValueError("Sphere: the closest point of the centre is undefined")
        n = p / norm
        return self.R * n, n, norm - self.R


class Cylinder(ConvexShape):
    """The solid cylinder x^2 + y^2 <= R^2, |z| <= L/2 (Drake's Cylinder: axis along z)."""

    def __init__(self, radius: float, length: float):
        if not (radius > 0 and length > 0):
            raise ValueError(f"Cylinder: radius and length must be > 0, got {radius}, {length}")
        self.R, self.h = float(radius), 0.5 * float(length)

    def closest(self, p):
        rho = math.hypot(p[0], p[1])
        radial = p[:2] / rho if rho > 0 else np.array([1.0, 0.0])  # on the axis: any direction
        if rho <= self.R and abs(p[2]) <= self.h:  # inside: the nearer of the side and a cap
            if self.R - rho < self.h - abs(p[2]):
                return (np.array([*(self.R * radial), p[2]]), np.array([*radial, 0.0]),
                        rho - self.R)
            z = math.copysign(self.h, p[2])
            return np.array([p[0], p[1], z]), np.array([0.0, 0.0, math.copysign(1.0, z)]), \
                abs(p[2]) - self.h
        c = np.array([*(min(rho, self.R) * radial), min(max(p[2], -self.h), self.h)])
        diff = p - c
        d = math.sqrt(diff @ diff)
        return c, diff / d, d


class ConvexPolytope(ConvexShape):
    """The convex hull of a vertex set, as halfspaces A x + b <= 0 (outward unit normals A).

    Outside the polytope the closest point is the nearest of: the projections on the face planes
    that land inside the polytope, and the closest points of the hull's edges (vertices included).
    ``faces`` (vertex index lists, e.g. from an OBJ file) are checked to lie on the hull: a mesh
    whose faces do not is not convex and is rejected.
    """

    def __init__(self, vertices, faces=None):
        V = np.asarray(vertices, dtype=float)
        if V.ndim != 2 or V.shape[1] != 3 or len(V) < 4:
            raise ValueError(f"ConvexPolytope: needs at least 4 vertices in 3-D, got {V.shape}")
        try:
            hull = ConvexHull(V)
        except QhullError as e:
            raise ValueError("ConvexPolytope: degenerate vertex set (flat or coincident points): "
                             f"{str(e).strip().splitlines()[0]}") from None
        scale = np.ptp(V, axis=0).max()
        if hull.volume < 1e-9 * scale**3:
            raise ValueError(f"ConvexPolytope: degenerate (volume {hull.volume:.3g} m^3)")
        self.A, self.b = self._unique_planes(hull.equations)
        if faces is not None:
            self._check_faces_on_hull(V, faces)
        edges = {tuple(sorted((s[k], s[(k + 1) % 3]))) for s in hull.simplices for k in range(3)}
        edges = np.array(sorted(edges))
        self._P0 = V[edges[:, 0]]
        self._D = V[edges[:, 1]] - self._P0
        self._DD = np.einsum("ij,ij->i", self._D, self._D)

    @classmethod
    def from_obj(cls, path, scale=(1.0, 1.0, 1.0)) -> "ConvexPolytope":
        """Reads the ``v`` and ``f`` lines of a Wavefront OBJ file, scaled per axis."""
        vertices, faces = [], []
        for line in Path(path).read_text().splitlines():
            fields = line.split()
            if fields and fields[0] == "v":
                vertices.append([float(x) for x in fields[1:4]])
            elif fields and fields[0] == "f":
                faces.append([int(f.split("/")[0]) - 1 for f in fields[1:]])
        return cls(np.asarray(vertices) * np.asarray(scale, dtype=float), faces)

    @staticmethod
    def _unique_planes(equations):
        """Qhull triangulates the facets; merge the coplanar triangles into one plane each."""
        planes = []
        for eq in equations:
            if not any(np.allclose(eq, other, atol=PLANE_TOLERANCE) for other in planes):
                planes.append(eq)
        planes = np.array(planes)
        return planes[:, :3], planes[:, 3]

    def _check_faces_on_hull(self, V, faces):
        for k, face in enumerate(faces):
            residual = np.abs(V[face] @ self.A.T + self.b)  # (face vertices) x (planes)
            if not np.any(np.all(residual < MESH_TOLERANCE, axis=0)):
                raise ValueError(f"ConvexPolytope: face {k} {list(face)} is not on the convex "
                                 "hull of the vertices: the mesh is not convex")

    def closest(self, p):
        s = self.A @ p + self.b
        k = int(np.argmax(s))
        if s[k] <= 0:  # inside: the distance to the boundary is that to the nearest plane
            return p - s[k] * self.A[k], self.A[k].copy(), float(s[k])
        t = np.clip(np.einsum("ij,ij->i", p - self._P0, self._D) / self._DD, 0.0, 1.0)
        candidates = [self._P0 + t[:, None] * self._D]
        outside = s > 0
        on_plane = p - s[outside, None] * self.A[outside]
        inside = np.all(on_plane @ self.A.T + self.b <= PLANE_TOLERANCE, axis=1)
        candidates.append(on_plane[inside])
        points = np.vstack(candidates)
        diff = p - points
        dist2 = np.einsum("ij,ij->i", diff, diff)
        j = int(np.argmin(dist2))
        d = math.sqrt(dist2[j])
        return points[j], diff[j] / d, d


class ImplicitConvexShape(ConvexShape):
    """The solid f(x) <= 0 of a smooth convex function f with gradient ``gradient`` (and
    optionally ``hessian``; finite differences of the gradient otherwise).

    The closest point solves x - p + mu grad f(x) = 0, f(x) = 0 by Newton's method, from a point
    reached along the gradient (outside, where the answer is unique) or from several points
    (inside, keeping the nearest). The surface's curvature is checked there: a negative curvature
    means f is not convex and raises ValueError.
    """

    MAX_ITERATIONS = 50

    def __init__(self, function, gradient, hessian=None, length_scale: float = 0.01):
        self.f = function
        self.grad = gradient
        self.hess = hessian if hessian is not None else self._finite_difference_hessian
        self.scale = length_scale

    def _finite_difference_hessian(self, x):
        h = 1e-6 * self.scale
        return np.column_stack([(self.grad(x + h * e) - self.grad(x - h * e)) / (2 * h)
                                for e in np.eye(3)])

    def closest(self, p):
        p = np.asarray(p, dtype=float)
        outside = self.f(p) > 0
        starts = [self._march_along_gradient(p)]
        if not outside:
            # Inside, the projection has several stationary points: start from the surface along
            # the gradient and along the six axis directions, and keep the nearest.
            starts += [self._ray_to_surface(p, e) for e in np.vstack([np.eye(3), -np.eye(3)])]
        solutions = [self._project(p, x0) for x0 in starts if x0 is not None]
        solutions = [x for x in solutions if x is not None]
        if not solutions:
            raise ValueError(f"ImplicitConvexShape: no closest point found for {p.tolist()}")
        x = min(solutions, key=lambda x: (x - p) @ (x - p))
        g = self.grad(x)
        n = g / math.sqrt(g @ g)
        P = np.eye(3) - np.outer(n, n)
        if np.linalg.eigvalsh(P @ self.hess(x) @ P).min() < -1e-9 * math.sqrt(g @ g) / self.scale:
            raise ValueError(f"ImplicitConvexShape: the surface is not convex at {x.tolist()}")
        diff = p - x
        d = math.sqrt(diff @ diff)
        return x, n, (d if outside else -d)

    def _march_along_gradient(self, p):
        """A point near the surface, by Newton steps on f along the gradient from p (None where
        the gradient vanishes)."""
        x = p.copy()
        for _ in range(self.MAX_ITERATIONS):
            g = self.grad(x)
            if not g @ g > 0:
                return None
            step = self.f(x) / (g @ g)
            x = x - step * g
            if abs(step) * math.sqrt(g @ g) < 1e-3 * self.scale:
                break
        return x

    def _ray_to_surface(self, p, direction):
        """The surface point on the ray p + s direction (s > 0) from an inside point p."""
        low, high = 0.0, self.scale
        for _ in range(self.MAX_ITERATIONS):
            if self.f(p + high * direction) > 0:
                break
            low, high = high, 2.0 * high
        else:
            raise ValueError("ImplicitConvexShape: the solid is unbounded")
        for _ in range(60):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if self.f(p + middle * direction) <= 0 else (low, middle)
        return p + high * direction

    def _project(self, p, x):
        """x solving x - p + mu grad f(x) = 0, f(x) = 0 by Newton's method from x, with mu > 0
        outside and mu < 0 inside; None if it does not converge to such a point."""
        g = self.grad(x)
        mu = (p - x) @ g / (g @ g)
        for _ in range(self.MAX_ITERATIONS):
            g = self.grad(x)
            K = np.zeros((4, 4))
            K[:3, :3] = np.eye(3) + mu * self.hess(x)
            K[:3, 3] = K[3, :3] = g
            try:
                delta = np.linalg.solve(K, -np.concatenate([x - p + mu * g, [self.f(x)]]))
            except np.linalg.LinAlgError:
                return None
            x, mu = x + delta[:3], mu + delta[3]
            if not np.all(np.isfinite(delta)):
                return None
            if math.sqrt(delta[:3] @ delta[:3]) < 1e-12 * self.scale:
                return x if mu * self.f(p) > 0 else None
        return None


class Ellipsoid(ImplicitConvexShape):
    """The ellipsoid sum_k (x_k / a_k)^2 <= 1."""

    def __init__(self, semi_axes):
        a = np.asarray(semi_axes, dtype=float)
        if a.shape != (3,) or not np.all(a > 0):
            raise ValueError(f"Ellipsoid: semi-axes must be 3 positive numbers, got {semi_axes}")
        w = 1.0 / a**2
        super().__init__(lambda x: w @ x**2 - 1.0, lambda x: 2.0 * w * x,
                         lambda x: np.diag(2.0 * w), length_scale=float(a.min()))
