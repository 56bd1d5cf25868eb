"""The grasped object as the analysis and the reference station see it: mass, inertia, surface."""

from __future__ import annotations

import dataclasses as dc

import numpy as np
from pydrake.geometry import Box as DrakeBox
from pydrake.geometry import Convex, Cylinder as DrakeCylinder, Ellipsoid as DrakeEllipsoid, Mesh
from pydrake.geometry import SceneGraph
from pydrake.geometry import Sphere as DrakeSphere
from pydrake.math import RigidTransform
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from pinch_drake.scenario import ScenarioError, object_model_file
from pinch_drake.convex import (Box, ConvexPolytope, ConvexShape, Cylinder, Ellipsoid,
                                        Sphere)


@dc.dataclass(frozen=True)
class ObjectModel:
    """The rigid object: mass, rotational inertia about its centre of mass (the body origin) in
    the body frame B, and its surface, posed in B by X_BG."""

    mass: float
    inertia: np.ndarray
    shape: ConvexShape
    X_BG: RigidTransform

    def closest(self, R_HB, p_HB, p_H):
        """(c, n, d) of ``ConvexShape.closest`` for the hand-frame point p_H, in the hand frame."""
        R_BG, p_BG = self.X_BG.rotation().matrix(), self.X_BG.translation()
        R_HG, p_HG = R_HB @ R_BG, R_HB @ p_BG + p_HB
        c, n, d = self.shape.closest(R_HG.T @ (p_H - p_HG))
        return R_HG @ c + p_HG, R_HG @ n, d


def shape_from_drake(shape) -> ConvexShape:
    """The closest-point shape of a Drake collision shape (box, sphere, cylinder, ellipsoid,
    convex mesh)."""
    if isinstance(shape, DrakeBox):
        return Box(0.5 * shape.size())
    if isinstance(shape, DrakeSphere):
        return Sphere(shape.radius())
    if isinstance(shape, DrakeCylinder):
        return Cylinder(shape.radius(), shape.length())
    if isinstance(shape, DrakeEllipsoid):
        return Ellipsoid([shape.a(), shape.b(), shape.c()])
    if isinstance(shape, (Convex, Mesh)):
        return ConvexPolytope.from_obj(shape.source().path(), shape.scale3())
    raise ValueError(f"reference station: unsupported object shape {type(shape).__name__}")


def load_object_model(shape: str) -> ObjectModel:
    """Mass, inertia and convex collision shape of the object ``shape`` (``object.shape``).

    Raises ScenarioError naming ``object.shape`` if the file is not a single body named
    ``object`` with its frame at the centre of mass and one convex, non-degenerate collision
    geometry.
    """
    path = object_model_file(shape)

    def error(message: str) -> ScenarioError:
        return ScenarioError(f"object.shape: {path.name}: {message}")

    plant = MultibodyPlant(time_step=0.0)
    scene_graph = SceneGraph()
    plant.RegisterAsSourceForSceneGraph(scene_graph)
    try:
        (model,) = Parser(plant).AddModels(str(path))
        plant.Finalize()
        body = plant.GetBodyByName("object", model)
    except (RuntimeError, ValueError) as e:
        raise error(str(e).strip().splitlines()[0]) from None
    if np.linalg.norm(body.default_com()) > 1e-9:
        raise error(f"the body frame must be at the centre of mass (it is at "
                    f"{body.default_com().tolist()})")
    geometries = plant.GetCollisionGeometriesForBody(body)
    if len(geometries) != 1:
        raise error(f"needs exactly one collision geometry, got {len(geometries)}")
    inspector = scene_graph.model_inspector()
    try:
        surface = shape_from_drake(inspector.GetShape(geometries[0]))
    except ValueError as e:
        raise error(str(e)) from None
    return ObjectModel(
        mass=body.default_mass(),
        inertia=body.default_rotational_inertia().CopyToFullMatrix3(),
        shape=surface,
        X_BG=inspector.GetPoseInFrame(geometries[0]))


def scenario_object_model(scenario) -> ObjectModel:
    """``load_object_model`` of the scenario's object, weighing ``object.mass`` when given: a
    denser copy of the same shape, mass and inertia scaled alike (ScenarioError if lighter than
    the model, which the sim station could not build)."""
    model = load_object_model(scenario.object.shape)
    mass = scenario.object.mass
    if mass is None:
        return model
    if mass < model.mass:
        raise ScenarioError(f"object.mass: {mass:g} kg is lighter than the model's own "
                            f"{model.mass:g} kg (it can only be made denser)")
    return dc.replace(model, mass=mass, inertia=model.inertia * (mass / model.mass))
