"""Fig. sys00 drawn from logged runs: the grasp in 3-D at the first and the last sample."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib.colors import LightSource  # noqa: E402
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection  # noqa: E402
from scipy.spatial import ConvexHull  # noqa: E402

from pinch_drake.analysis.equilibrium import equilibrium_series  # noqa: E402
from pinch_drake.analysis.plots import finger_chains  # noqa: E402
from pinch_drake.simulation import SimulationLog  # noqa: E402
from pinch_drake.object_model import ObjectModel, load_object_model  # noqa: E402

SURFACE_SAMPLES = 1500  # directions whose far points are projected onto the object's surface
CREASE_DEG = 10.0  # adjacent hull facets turning more than this are drawn as an edge
FIRST = 1  # the first logged sample precedes the first contact solve: contact points start at 1


def object_surface(model: ObjectModel) -> tuple[np.ndarray, list, np.ndarray]:
    """The object's surface in its body frame: (vertices, faces as vertex-index polygons, crease
    edges).

    Points far away in evenly spread directions, moved to their closest surface points, span the
    convex surface (a polytope's corners, a smooth body's points); their hull is the mesh, its
    coplanar triangles merged into one face each.
    """
    k = np.arange(SURFACE_SAMPLES) + 0.5
    polar, azimuth = np.arccos(1 - 2 * k / SURFACE_SAMPLES), np.pi * (1 + 5**0.5) * k
    far = np.column_stack([np.sin(polar) * np.cos(azimuth), np.sin(polar) * np.sin(azimuth),
                           np.cos(polar)])
    R_BG, p_BG = model.X_BG.rotation().matrix(), model.X_BG.translation()
    points = np.array([R_BG @ model.shape.closest(p)[0] + p_BG for p in far])
    hull = ConvexHull(points)
    normals = hull.equations[:, :3]
    planes: dict[tuple, set] = {}
    for simplex, plane in zip(hull.simplices, hull.equations):
        planes.setdefault(tuple(np.round(plane, 6)), set()).update(simplex)
    faces = []
    for plane, corners in planes.items():
        corners = np.array(sorted(corners))
        centre = points[corners].mean(axis=0)
        u = points[corners[0]] - centre
        w = np.cross(plane[:3], u)
        order = np.argsort(np.arctan2((points[corners] - centre) @ w,
                                      (points[corners] - centre) @ u))
        faces.append(corners[order])
    creases = []
    for a, neighbours in enumerate(hull.neighbors):
        for b in neighbours[neighbours > a]:
            if normals[a] @ normals[b] < np.cos(np.radians(CREASE_DEG)):
                creases.append(sorted(set(hull.simplices[a]) & set(hull.simplices[b])))
    return points, faces, np.array(creases, dtype=int).reshape(-1, 2)


def _draw_grasp(ax, log: SimulationLog, k: int, plant, fingers, surface) -> float:
    """One configuration (sample k) of a run; returns its t1t2 / c1c2 angle [deg]."""
    context = plant.CreateDefaultContext()
    plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, k])
    X_HB = plant.GetBodyByName("object").EvalPoseInWorld(context)
    R, p = X_HB.rotation().matrix(), X_HB.translation()
    vertices, faces, creases = surface
    world = vertices @ R.T + p
    ax.add_collection3d(Poly3DCollection([world[face] for face in faces], facecolors="tab:orange",
                                         alpha=0.4, linewidths=0, shade=True,
                                         lightsource=LightSource(azdeg=225, altdeg=45)))
    if len(creases):  # a smooth body has none
        ax.add_collection3d(Line3DCollection(world[creases], colors="saddlebrown",
                                             linewidths=0.8))
    r = log.scenario.controller.r
    u, v = np.meshgrid(np.linspace(0, 2 * np.pi, 24), np.linspace(0, np.pi, 12))
    sphere = r * np.stack([np.cos(u) * np.sin(v), np.sin(u) * np.sin(v), np.cos(v)])
    chains = finger_chains(plant, context, fingers)
    for chain, color in zip(chains, ("tab:blue", "tab:green")):
        ax.plot(*chain.T, "-o", color=color, lw=3, ms=3)
        centre = chain[-1][:, None, None]
        ax.plot_surface(*(sphere + centre), color=color, alpha=0.25, linewidth=0)
    tips = np.array([chain[-1] for chain in chains])
    contacts = log.signals["contact_points"][:, k].reshape(2, 3)
    ax.plot(*tips.T, "k-", lw=1.2, label="t1t2")
    ax.plot(*contacts.T, "r--", lw=1.2, label="c1c2")
    ax.scatter(*contacts.T, color="r", s=10)
    eq = equilibrium_series({name: log.signals[name][:, [k]] for name in
                             ("finger_state", "contact_points", "contact_forces",
                              "contact_frames", "rolling_angles")},
                            log.scenario.controller.f_d, log.rig.hand)
    return float(eq.parallel_angle_deg[0])


def plot_configurations(logs: list[SimulationLog], path: str) -> None:
    """Fig. sys00: initial (top row) and final (bottom row) grasp of each run: finger links, tip
    spheres, the object, the lines t1t2 (tip centres) and c1c2 (contact points from the contact
    results)."""
    fig = plt.figure(figsize=(4.2 * len(logs), 8.4))
    for column, log in enumerate(logs):
        plant, fingers = log.plant, log.fingers
        surface = object_surface(load_object_model(log.scenario.object.shape))
        for row, (k, when) in enumerate(((FIRST, "initial"), (-1, "final"))):
            ax = fig.add_subplot(2, len(logs), row * len(logs) + column + 1, projection="3d")
            angle = _draw_grasp(ax, log, k, plant, fingers, surface)
            ax.set_title(f"{log.scenario.object.shape}, {when} (t = {log.t[k]:.1f} s)\n"
                         f"t1t2 vs c1c2: {angle:.3f} deg", fontsize=9)
            ax.set(xlim=(-0.105, 0.105), ylim=(-0.05, 0.05), zlim=(-0.09, 0.04))
            ax.set_box_aspect((0.21, 0.10, 0.13))
            ax.view_init(elev=18, azim=-75)
            ax.set_yticks([-0.04, 0.0, 0.04])
            ax.tick_params(labelsize=6)
            ax.set_xlabel("x [m]", fontsize=7)
            ax.set_zlabel("z [m]", fontsize=7)
            if row == 0 and column == 0:
                ax.legend(fontsize=7, loc="upper left")
    fig.suptitle("Initial and final configurations (cf. the paper's Fig. sys00)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
