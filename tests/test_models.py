"""The bundled SDF models: the paper's objects and the 4-DOF finger."""

import numpy as np
import pytest
from pydrake.geometry import Box, CalcVolume, Convex, Sphere
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import AddMultibodyPlantSceneGraph, MultibodyPlant
from pydrake.systems.framework import DiagramBuilder
from pydrake.multibody.tree import CalcSpatialInertia

from pinch_drake.hand import make_finger_plant, make_hand, tip_frames
from pinch_drake.resources import model_path

HAND = make_hand("sim_finger")

OBJECTS = {
    "cube": Box(0.048, 0.048, 0.048),
    "sphere": Sphere(0.024),
    "trapezoid": Convex(str(model_path("sdf/trapezoid_prism.obj"))),
}


@pytest.mark.parametrize("name", OBJECTS)
def test_object_inertia_is_that_of_its_uniform_shape(name):
    """Mass 0.0021 kg (Fig. sys00) and the rotational inertia of the uniform-density shape."""
    plant = MultibodyPlant(0.0)
    Parser(plant).AddModels(str(model_path(f"sdf/{name}.sdf")))
    plant.Finalize()
    body = plant.GetBodyByName("object")
    assert body.default_mass() == pytest.approx(0.0021)
    shape = OBJECTS[name]
    expected = CalcSpatialInertia(shape, 0.0021 / CalcVolume(shape))
    np.testing.assert_allclose(body.default_rotational_inertia().CopyToFullMatrix3(),
                               expected.CalcRotationalInertia().CopyToFullMatrix3(),
                               rtol=1e-3, atol=1e-10)
    np.testing.assert_allclose(expected.get_com(), 0.0, atol=1e-7)  # body frame at the CoM


def test_trapezoid_has_the_papers_dimensions():
    """Height 0.048 m, small base 0.0277 m, side faces at 30 and 15 deg from the vertical."""
    v = np.array([[float(x) for x in line.split()[1:]]
                  for line in model_path("sdf/trapezoid_prism.obj").read_text().splitlines()
                  if line.startswith("v ")])
    xz = np.unique(v[:, [0, 2]].round(7), axis=0)
    bottom, top = xz[xz[:, 1] < 0], xz[xz[:, 1] > 0]
    assert np.ptp(v[:, 2]) == pytest.approx(0.048) and np.ptp(v[:, 1]) == pytest.approx(0.048)
    assert np.ptp(top[:, 0]) == pytest.approx(0.0277)
    left = np.degrees(np.arctan2(top[:, 0].min() - bottom[:, 0].min(), 0.048))
    right = np.degrees(np.arctan2(bottom[:, 0].max() - top[:, 0].max(), 0.048))
    assert (left, right) == (pytest.approx(30.0, abs=1e-3), pytest.approx(15.0, abs=1e-3))


def test_finger_has_four_geared_joints_and_a_tip_frame():
    plant, instances = make_finger_plant(HAND)
    assert plant.num_positions() == 8 and plant.num_actuators() == 8
    for i in range(plant.num_actuators()):
        actuator = plant.get_joint_actuator(plant.GetJointActuatorIndices()[i])
        reflected = actuator.default_rotor_inertia() * actuator.default_gear_ratio() ** 2
        assert reflected == pytest.approx(2e-3)
        assert 0.07 * 1e-3 / reflected < 2  # explicit K_v damping stable at 1 ms
    assert all(frame.name() == "tip_center" for frame in tip_frames(plant, instances))


def test_finger_tip_collision_is_a_sphere_of_radius_r_at_tip_center():
    builder = DiagramBuilder()
    plant, scene_graph = AddMultibodyPlantSceneGraph(builder, 0.001)
    (finger,) = Parser(plant).AddModels(str(model_path("sdf/sim_finger.sdf")))
    plant.Finalize()
    inspector = scene_graph.model_inspector()
    (tip,) = plant.GetCollisionGeometriesForBody(plant.GetBodyByName("link3", finger))
    assert inspector.GetName(tip).endswith("tip")
    assert isinstance(inspector.GetShape(tip), Sphere)
    assert inspector.GetShape(tip).radius() == HAND.tip_radius == 0.015
    X_BT = plant.GetFrameByName("tip_center", finger).GetFixedPoseInBodyFrame()
    np.testing.assert_allclose(inspector.GetPoseInFrame(tip).translation(), X_BT.translation())
