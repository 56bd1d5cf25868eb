"""The two-finger hand of the paper's simulation: model loading, mounting and joint ordering.

Both fingers are copies of ``models/sdf/sim_finger.sdf`` welded to the hand base frame H (the world
frame here), facing each other across the object along H's x axis: finger 1 at -x curls towards +x,
finger 2 at +x is the same finger turned by pi about z. Every vector that crosses a port uses
finger 1 first: q = [q1; q2], v = [v1; v2], u = [u1; u2].
"""

from __future__ import annotations

import numpy as np
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from pinch_drake.resources import model_path

FINGER_NAMES = ("finger1", "finger2")
JOINTS_PER_FINGER = 4
NUM_JOINTS = 2 * JOINTS_PER_FINGER
TIP_RADIUS = 0.015
FINGER_MOUNTS = (
    RigidTransform(RotationMatrix(), [-0.10, 0.0, -0.085]),
    RigidTransform(RotationMatrix.MakeZRotation(np.pi), [0.10, 0.0, -0.085]),
)
# A curled posture with the distal link about horizontal: the posture the IK stays close to.
NOMINAL_FINGER_Q = np.array([0.0, 0.0, 0.9, 0.65])


def add_fingers(plant: MultibodyPlant) -> list:
    """Adds and welds both fingers; returns their model instances, finger 1 first."""
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    instances = []
    for name, X_HB in zip(FINGER_NAMES, FINGER_MOUNTS):
        (instance,) = parser.AddModels(str(model_path("sdf/sim_finger.sdf")))
        plant.RenameModelInstance(instance, name)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", instance), X_HB)
        instances.append(instance)
    return instances


def finger_joints(plant: MultibodyPlant, instances) -> list:
    """The 8 finger joints in port order (finger 1 j1..j4, then finger 2 j1..j4)."""
    return [plant.GetJointByName(f"j{k}", inst) for inst in instances
            for k in range(1, JOINTS_PER_FINGER + 1)]


def tip_frames(plant: MultibodyPlant, instances) -> tuple:
    """The frames at the hemisphere centres, finger 1 first."""
    return tuple(plant.GetFrameByName("tip_center", inst) for inst in instances)


def make_finger_plant() -> tuple[MultibodyPlant, list]:
    """A finalized fingers-only plant for kinematics, with q and v in port order."""
    plant = MultibodyPlant(time_step=0.0)
    instances = add_fingers(plant)
    plant.Finalize()
    for k, joint in enumerate(finger_joints(plant, instances)):
        assert joint.position_start() == k and joint.velocity_start() == k
    return plant, instances


def finger_state_selector(plant: MultibodyPlant, instances) -> np.ndarray:
    """The matrix S with [q1; q2; v1; v2] = S x for the full plant state x."""
    nq, nv = plant.num_positions(), plant.num_velocities()
    S = np.zeros((2 * NUM_JOINTS, nq + nv))
    for k, joint in enumerate(finger_joints(plant, instances)):
        S[k, joint.position_start()] = 1.0
        S[NUM_JOINTS + k, nq + joint.velocity_start()] = 1.0
    return S


def finger_actuation_selector(plant: MultibodyPlant, instances) -> np.ndarray:
    """The matrix B with u_plant = B [u1; u2] (the plant's actuator order may differ)."""
    B = np.zeros((plant.num_actuated_dofs(), NUM_JOINTS))
    for k, joint in enumerate(finger_joints(plant, instances)):
        (actuator_index,) = [i for i in plant.GetJointActuatorIndices()
                             if plant.get_joint_actuator(i).joint().index() == joint.index()]
        B[plant.get_joint_actuator(actuator_index).input_start(), k] = 1.0
    return B
