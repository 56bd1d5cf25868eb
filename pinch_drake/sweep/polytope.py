"""Random convex polytopes as object models (OBJ mesh + SDF), deterministic by seed.

The polytope is the convex hull of points at random distances from the centre in uniformly
random directions; its frame is put at the centre of mass of the uniform-density solid and the
inertia is that solid's (object_model.load_object_model requires both).
"""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from scipy.spatial import ConvexHull

from pinch_drake.output import write_atomically


def random_hull(seed: int, vertices: int, radius: float,
                min_radius_ratio: float) -> tuple[np.ndarray, np.ndarray]:
    """(points, triangles) of the hull: triangles index the points, counter-clockwise seen from
    outside."""
    rng = np.random.default_rng(seed)
    directions = rng.normal(size=(vertices, 3))
    directions /= np.linalg.norm(directions, axis=1, keepdims=True)
    points = directions * radius * rng.uniform(min_radius_ratio, 1.0, size=(vertices, 1))
    hull = ConvexHull(points)
    used = np.unique(hull.simplices)
    index = {old: new for new, old in enumerate(used)}
    triangles = []
    for simplex, (nx, ny, nz, _) in zip(hull.simplices, hull.equations):
        a, b, c = points[simplex]
        if np.cross(b - a, c - a) @ (nx, ny, nz) < 0:
            simplex = simplex[[0, 2, 1]]
        triangles.append([index[k] for k in simplex])
    return points[used], np.array(triangles)


def mass_properties(points: np.ndarray, triangles: np.ndarray,
                    mass: float) -> tuple[np.ndarray, np.ndarray]:
    """(centre of mass, rotational inertia about it) of the uniform solid bounded by the
    outward-oriented ``triangles``: a sum over the tetrahedra (o, a, b, c), o inside, whose
    second moment is det[a b c] / 120 (sum v v^T + s s^T), s = a + b + c (relative to o)."""
    o = points.mean(axis=0)
    volume, first, second = 0.0, np.zeros(3), np.zeros((3, 3))
    for a, b, c in points[triangles] - o:
        det = np.linalg.det(np.column_stack([a, b, c]))
        s = a + b + c
        volume += det / 6.0
        first += det / 24.0 * s
        second += det / 120.0 * (np.outer(a, a) + np.outer(b, b) + np.outer(c, c)
                                 + np.outer(s, s))
    com = first / volume
    about_com = second - volume * np.outer(com, com)
    inertia = np.trace(about_com) * np.eye(3) - about_com
    return com + o, mass / volume * inertia


def write_polytope(seed: int, folder: Path, vertices: int, radius: float,
                   min_radius_ratio: float, mass: float) -> Path:
    """Writes ``polytope_<seed>.obj`` and ``.sdf`` in ``folder`` unless they are there with
    the same content (each file atomically, so concurrent writers of the same polytope are
    harmless); returns the SDF's path."""
    folder = Path(folder)
    points, triangles = random_hull(seed, vertices, radius, min_radius_ratio)
    com, inertia = mass_properties(points, triangles, mass)
    points = points - com
    obj = "".join(
        [f"# Random convex polytope, seed {seed}: {len(points)} vertices, frame at the centre of "
         f"mass\n"]
        + [f"v {x:.9f} {y:.9f} {z:.9f}\n" for x, y, z in points]
        + [f"f {a + 1} {b + 1} {c + 1}\n" for a, b, c in triangles])
    I = inertia
    text = f"""<?xml version="1.0"?>
<!-- Random convex polytope (pinch_drake/sweep/polytope.py), seed {seed}: the hull of {vertices}
     points {min_radius_ratio * radius:g} to {radius:g} m from a centre ({len(points)} of them
     vertices), mass {mass} kg, uniform density; the frame at the centre of mass. -->
<sdf version="1.9" xmlns:drake="http://drake.mit.edu">
  <model name="polytope_{seed}">
    <link name="object">
      <inertial><mass>{mass}</mass><inertia><ixx>{I[0, 0]:.6e}</ixx><iyy>{I[1, 1]:.6e}</iyy><izz>{I[2, 2]:.6e}</izz><ixy>{I[0, 1]:.6e}</ixy><ixz>{I[0, 2]:.6e}</ixz><iyz>{I[1, 2]:.6e}</iyz></inertia></inertial>
      <visual name="visual"><geometry><mesh><uri>polytope_{seed}.obj</uri></mesh></geometry>
        <material><diffuse>0.7 0.5 0.8 0.9</diffuse></material></visual>
      <collision name="collision"><geometry><mesh><uri>polytope_{seed}.obj</uri><drake:declare_convex/></mesh></geometry></collision>
    </link>
  </model>
</sdf>
"""
    folder.mkdir(parents=True, exist_ok=True)
    for path, content in ((folder / f"polytope_{seed}.obj", obj),
                          (folder / f"polytope_{seed}.sdf", text)):
        if not (path.is_file() and path.read_text() == content):
            write_atomically(str(path), lambda tmp, content=content: Path(tmp).write_text(content))
    return folder / f"polytope_{seed}.sdf"


def polytope_folder(preferred: str) -> Path:
    """``preferred`` (the sweep's objects folder) where this machine can write it, else a folder
    of the machine's own: a Dask worker elsewhere makes the same files from the same seed."""
    folder = Path(preferred)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        if os.access(folder, os.W_OK):
            return folder
    except OSError:
        pass
    import tempfile

    return Path(tempfile.gettempdir()) / "pinch_drake_polytopes"
