"""The hands: model loading, mounting and joint ordering, described by a ``Hand``.

Two hands are bundled (``HANDS``), chosen by the scenario's ``hand`` field:

- ``sim_finger``: the paper's simulation, two copies of ``models/sdf/sim_finger.sdf`` (4 joints)
  welded to the hand base frame H, facing each other across the object along H's x axis: finger 1
  at -x curls towards +x, finger 2 at +x is the same finger turned by pi about z.
- ``smg``: a Shadow Modular Grasper-like hand, three copies of ``models/sdf/smg_finger.sdf``
  (3 joints) on a circle of radius SMG_PALM_RADIUS about H's z axis, 120 deg apart, each curling
  towards the palm centre. Two of them pinch (``hand_fingers``, default F1 and F2: with equal
  spacing every pair opposes equally well once each base joint turns its finger by 30 deg towards
  the other); the third is welded in a posture leaning away from the grasp.

Every vector that crosses a port holds the two pinching fingers, finger 1 first:
q = [q1; q2], v = [v1; v2], u = [u1; u2].
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis
from pydrake.math import RigidTransform, RotationMatrix
from pydrake.multibody.parsing import Parser
from pydrake.multibody.plant import MultibodyPlant

from pinch_drake.resources import model_path


@dc.dataclass(frozen=True)
class Hand:
    """A hand of identical fingers, two of which pinch (the paper's fingers 1 and 2).

    ``model``: one finger's SDF under models/, its joints revolute, base to tip, the first about
    the finger's base z axis, with a ``tip_center`` frame and a ``tip`` collision on ``tip_body``;
    ``fingers``: every finger's name (its model instance) and ``mounts`` its base pose X_HB in the
    hand frame; ``pinching``: the names of fingers 1 and 2; ``flexion_q``: the flexion joints'
    posture the IK stays close to (the base joint's nominal angle turns each pinching finger
    towards the other); ``spare_q``: the posture the other fingers are welded in;
    ``tip_radius`` [m]. Joint ranges and effort limits are the model's (``position_limits``).
    """

    name: str
    model: str
    fingers: tuple[str, ...]
    mounts: tuple[RigidTransform, ...]
    pinching: tuple[str, str]
    flexion_q: tuple[float, ...]
    spare_q: tuple[float, ...]
    tip_radius: float
    tip_body: str

    @property
    def joints_per_finger(self) -> int:
        return 1 + len(self.flexion_q)

    @property
    def num_joints(self) -> int:
        """Joints of the two pinching fingers (the size of q on the ports)."""
        return 2 * self.joints_per_finger

    def mount(self, finger: str) -> RigidTransform:
        return self.mounts[self.fingers.index(finger)]

    @property
    def finger_y(self) -> tuple[np.ndarray, np.ndarray]:
        """Each pinching finger's base y axis in the hand frame, the reference of its t_y
        (contact_frames.tangents_from_normal)."""
        # Rounded like nominal_q: finger 2 of sim_finger has exactly -H_y.
        return tuple(np.round(self.mount(f).rotation().col(1), 12) + 0.0 for f in self.pinching)

    @property
    def tangent_reference(self) -> np.ndarray:
        """The axis u of the controller's contact frames (contact_frames.mirror_frames): the unit
        vector along finger_y[0] - finger_y[1] (H's y axis for both bundled hands)."""
        u = self.finger_y[0] - self.finger_y[1]
        return u / np.linalg.norm(u)

    @property
    def nominal_q(self) -> np.ndarray:
        """[q1; q2] of the posture the IK stays close to: each base joint turns its finger's x axis
        (its curling direction) towards the other finger's base, the flexion joints at flexion_q."""
        q = []
        for me, other in (self.pinching, self.pinching[::-1]):
            d = self.mount(me).inverse() @ self.mount(other).translation()
            # Rounded so that the round-off of the mount rotations does not enter the posture.
            q += [round(math.atan2(d[1], d[0]), 12), *self.flexion_q]
        return np.array(q)

    @functools.cached_property
    def kinematics(self) -> "FingerKinematics":
        """The pinching fingers' plant and tip frames, built once per hand and shared read-only
        (each user makes its own Context)."""
        plant, instances = make_finger_plant(self)
        return FingerKinematics(plant, tuple(instances), tip_frames(plant, instances))

    @property
    def position_limits(self) -> tuple[np.ndarray, np.ndarray]:
        """(lower, upper) [rad] of [q1; q2], from the model."""
        plant = self.kinematics.plant
        return plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits()


@dc.dataclass(frozen=True)
class FingerKinematics:
    """A finalized plant of the two pinching fingers alone (q and v in port order), its model
    instances and the frames at the hemisphere centres, finger 1 first."""

    plant: MultibodyPlant
    instances: tuple
    tip_frames: tuple

    def tip_positions(self, finger_state: np.ndarray) -> np.ndarray:
        """Tip-centre positions (6 x T, [p_t1; p_t2], hand frame) from [q1; q2; ...] (columns)."""
        context = self.plant.CreateDefaultContext()
        n = self.plant.num_positions()
        out = np.empty((6, finger_state.shape[1]))
        for k in range(finger_state.shape[1]):
            self.plant.SetPositions(context, finger_state[:n, k])
            for i, frame in enumerate(self.tip_frames):
                out[3 * i:3 * i + 3, k] = frame.CalcPoseInWorld(context).translation()
        return out


SMG_PALM_RADIUS = 0.045  # m, an estimate: finger base axes from the palm centre


def _smg_mount(angle: float) -> RigidTransform:
    """A finger base on the palm circle at ``angle`` about z, its x axis towards the centre."""
    p = SMG_PALM_RADIUS * np.array([math.cos(angle), math.sin(angle), 0.0])
    return RigidTransform(RotationMatrix.MakeZRotation(angle + math.pi), p)


SIM_HAND = Hand(
    name="sim_finger", model="sdf/sim_finger.sdf", fingers=("finger1", "finger2"),
    mounts=(RigidTransform(RotationMatrix(), [-0.10, 0.0, -0.085]),
            RigidTransform(RotationMatrix.MakeZRotation(np.pi), [0.10, 0.0, -0.085])),
    pinching=("finger1", "finger2"),
    # A curled posture with the distal link about horizontal.
    flexion_q=(0.0, 0.9, 0.65), spare_q=(), tip_radius=0.015, tip_body="link3")

# F1 and F2 on the hand's -y side, so that they pinch along H's x axis; F3 on +y, leaning back.
SMG_HAND = Hand(
    name="smg", model="sdf/smg_finger.sdf", fingers=("F1", "F2", "F3"),
    mounts=tuple(_smg_mount(math.radians(a)) for a in (210.0, 330.0, 90.0)),
    pinching=("F1", "F2"),
    # The proximal link leaning out, the distal one in: the tips above the bases.
    flexion_q=(-0.3, 0.95), spare_q=(0.0, -0.7, 0.3), tip_radius=0.015, tip_body="distal")

HANDS = {hand.name: hand for hand in (SIM_HAND, SMG_HAND)}

class HandError(ValueError):
    """A hand name or finger choice that does not exist; the message names the field."""


@functools.lru_cache(maxsize=None)
def make_hand(name: str, pinching: tuple[str, ...] | None = None) -> Hand:
    """The bundled hand ``name`` with fingers 1 and 2 = ``pinching`` (default: the hand's)."""
    if name not in HANDS:
        raise HandError(f"hand: unknown hand '{name}' (choose from {', '.join(HANDS)})")
    hand = HANDS[name]
    if pinching is None:
        return hand
    if len(pinching) != 2 or len(set(pinching)) != 2 or not set(pinching) <= set(hand.fingers):
        raise HandError(f"hand_fingers: needs 2 different fingers of hand {name} (from "
                        f"{', '.join(hand.fingers)}), got {list(pinching)}")
    return dc.replace(hand, pinching=tuple(pinching))


def scenario_hand(scenario) -> Hand:
    """The hand a scenario names (its ``hand`` and ``hand_fingers`` fields)."""
    fingers = scenario.hand_fingers
    return make_hand(scenario.hand, None if fingers is None else tuple(fingers))


def add_fingers(plant: MultibodyPlant, hand: Hand, spare: bool = True) -> list:
    """Adds and welds the hand's fingers; returns the pinching fingers' instances, finger 1 first.

    With ``spare``, the other fingers are added too, each joint replaced by a weld at
    ``hand.spare_q`` (their actuators removed): they are geometry in the plant, with no state.
    """
    parser = Parser(plant)
    parser.SetAutoRenaming(True)
    instances = {}
    for name, X_HB in zip(hand.fingers, hand.mounts):
        if name not in hand.pinching and not spare:
            continue
        (instance,) = parser.AddModels(str(model_path(hand.model)))
        plant.RenameModelInstance(instance, name)
        plant.WeldFrames(plant.world_frame(), plant.GetFrameByName("base", instance), X_HB)
        if name not in hand.pinching:
            _weld_joints(plant, instance, hand.spare_q)
        instances[name] = instance
    return [instances[name] for name in hand.pinching]


def _weld_joints(plant: MultibodyPlant, instance, q) -> None:
    for joint, angle in zip(finger_joints(plant, [instance]), q):
        for index in plant.GetJointActuatorIndices():
            if plant.get_joint_actuator(index).joint().index() == joint.index():
                plant.RemoveJointActuator(plant.get_joint_actuator(index))
        parent, child = joint.frame_on_parent(), joint.frame_on_child()
        axis = joint.revolute_axis()
        plant.RemoveJoint(joint)
        plant.WeldFrames(parent, child, RigidTransform(AngleAxis(angle, axis), np.zeros(3)))


def finger_joints(plant: MultibodyPlant, instances) -> list:
    """The fingers' joints in port order (finger 1 base to tip, then finger 2)."""
    return [plant.get_joint(j) for inst in instances for j in plant.GetJointIndices(inst)
            if plant.get_joint(j).num_velocities() > 0]


def tip_frames(plant: MultibodyPlant, instances) -> tuple:
    """The frames at the hemisphere centres, finger 1 first."""
    return tuple(plant.GetFrameByName("tip_center", inst) for inst in instances)


def make_finger_plant(hand: Hand) -> tuple[MultibodyPlant, list]:
    """A finalized plant of the two pinching fingers for kinematics, q and v in port order."""
    plant = MultibodyPlant(time_step=0.0)
    instances = add_fingers(plant, hand, spare=False)
    plant.Finalize()
    for k, joint in enumerate(finger_joints(plant, instances)):
        assert joint.position_start() == k and joint.velocity_start() == k
    return plant, instances


def finger_state_selector(plant: MultibodyPlant, instances) -> np.ndarray:
    """The matrix S with [q1; q2; v1; v2] = S x for the full plant state x."""
    return plant.MakeStateSelectorMatrix([j.index() for j in finger_joints(plant, instances)])


def finger_actuation_selector(plant: MultibodyPlant, instances) -> np.ndarray:
    """The matrix B with u_plant = B [u1; u2] (the plant's actuator order may differ)."""
    return plant.MakeActuatorSelectorMatrix([j.index() for j in finger_joints(plant, instances)])
