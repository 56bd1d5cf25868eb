"""The tactile pipeline as Drake systems: a simulated TacTip per fingertip and the estimator that
turns its frames into the contact frames of eq. (control) (paper, "System Integration").

Sensor frame = the finger's ``tip_center`` frame (z along link3, out through the dome's apex).
Image ports are abstract: each holds the camera frame as a numpy uint8 array (height x width),
so the same estimator reads simulated and real camera frames.
"""

from __future__ import annotations

import math

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.systems.framework import BasicVector, DiagramBuilder, LeafSystem, OutputPort
from pydrake.systems.primitives import Multiplexer

from pinch_drake import contact_frames
from pinch_drake.hand import Hand
from pinch_drake.rig import Rig
from pinch_drake.convex import Sphere
from pinch_drake.station import Station
from pinch_drake.tactile.contact import STARTUP_FRAMES, ContactDetector, e_ssim
from pinch_drake.tactile.geometry import ContactGeometry
from pinch_drake.tactile.model import PoseModel, load_model
from pinch_drake.tactile.pose import normal_from_pose, pose_from_normal
from pinch_drake.tactile.process import check_frame, process_frame
from pinch_drake.tactile.render import NO_CONTACT, RenderConfig, TacTipRenderer


def hertz_depth(normal_force: float, modulus: float, radius: float) -> float:
    """Indentation [m] of a sphere of ``radius`` pressed on a flat with ``normal_force``."""
    return (3.0 * normal_force / (4.0 * modulus * math.sqrt(radius))) ** (2.0 / 3.0)


class _TipKinematics:
    """A context of the hand's fingers-only plant, for finger ``finger``'s sensor-frame rotation
    R_HS."""

    def __init__(self, hand: Hand, finger: int):
        self._plant, self._frame = hand.kinematics.plant, hand.kinematics.tip_frames[finger]
        self._context = self._plant.CreateDefaultContext()
        self._n = hand.num_joints

    def R_HS(self, finger_state: np.ndarray) -> np.ndarray:
        self._plant.SetPositions(self._context, finger_state[:self._n])
        return self._frame.CalcPoseInWorld(self._context).rotation().matrix()


class TactileSensor(LeafSystem):
    """Sim only: renders finger ``finger``'s (0 or 1) TacTip frame of ``hand`` from the station's
    cheat ports.

    Inputs ``contact_frames`` (12), ``contact_forces`` (6), ``signed_distance`` (2) from
    ``contact_truth``, and ``finger_state`` [q1; q2; v1; v2]. Output ``image``: the latest frame (uint8
    numpy array), re-rendered every ``period`` seconds and at initialisation. The contact pose is
    the truth's n_z in the sensor frame; the depth is hertz_depth of the normal force while the
    tip touches (the dome's radius the hand's tip radius). Camera noise is seeded by (seed,
    sensor id, frame number): reruns are identical. A gel-model renderer (render.py) also gets
    the tangential part of the contact force and, with ``object_radius`` (a sphere object; None:
    a flat or large object), the object's curvature: see ``contact_geometry``.
    """

    def __init__(self, hand: Hand, finger: int, period: float, gel_modulus: float, seed: int,
                 render: RenderConfig, object_radius: float | None):
        super().__init__()
        self._curvature = 0.0 if object_radius is None else 1.0 / object_radius
        self.finger, self.sensor_id = finger, finger + 1
        self._period, self._modulus, self._seed = period, gel_modulus, seed
        self._radius = hand.tip_radius
        self.renderer = TacTipRenderer(self.sensor_id, render)
        self._kinematics = _TipKinematics(hand, finger)
        self._frames = self.DeclareVectorInputPort("contact_frames", 12)
        self._forces = self.DeclareVectorInputPort("contact_forces", 6)
        self._distance = self.DeclareVectorInputPort("signed_distance", 2)
        self._state = self.DeclareVectorInputPort("finger_state", 2 * hand.num_joints)
        blank = self.renderer.reference()
        self._image = self.DeclareAbstractState(AbstractValue.Make(blank))
        self.DeclarePeriodicUnrestrictedUpdateEvent(period, 0.0, self._update)
        self.DeclareInitializationUnrestrictedUpdateEvent(self._update)
        self.DeclareAbstractOutputPort(
            "image", lambda: AbstractValue.Make(blank),
            lambda context, out: out.set_value(context.get_abstract_state(self._image).get_value()),
            {self.abstract_state_ticket(self._image)})

    def contact_pose(self, context) -> tuple[float, float, float]:
        """(z, roll, pitch) the sensor feels now; z = NO_CONTACT when the tip does not touch."""
        i = self.finger
        frames = self._frames.Eval(context)
        t_x, t_y = frames[6 * i:6 * i + 3], frames[6 * i + 3:6 * i + 6]
        n_H = contact_frames.normal(t_x, t_y)
        roll, pitch = pose_from_normal(self._kinematics.R_HS(self._state.Eval(context)).T @ n_H)
        force = self._forces.Eval(context)[3 * i:3 * i + 3] @ n_H
        touching = self._distance.Eval(context)[i] < 0.0 and force > 0.0
        return (hertz_depth(force, self._modulus, self._radius) if touching else NO_CONTACT), roll, pitch

    def contact_geometry(self, context) -> ContactGeometry:
        """contact_pose's depth and normal, with the force's tangential part as the load on the
        gel (the tip pushes the object with f, the object the gel with -f) in the sensor frame
        and the object's curvature."""
        z, roll, pitch = self.contact_pose(context)
        i = self.finger
        R_HS = self._kinematics.R_HS(self._state.Eval(context))
        on_gel = -(R_HS.T @ self._forces.Eval(context)[3 * i:3 * i + 3])
        return ContactGeometry.from_pose(z, roll, pitch, curvature=self._curvature,
                                         tangential_force=on_gel if z > 0 else np.zeros(3))

    def startup_frames(self, count: int = STARTUP_FRAMES) -> list[np.ndarray]:
        """The ``count`` frames the camera gives before the run, nothing touching (the hand
        open, a few hundred ms before closing), with their own camera noise (seeded by seed,
        sensor id and 2^31 - 1 - k: no frame number of the run)."""
        return [self.renderer.reference(np.random.default_rng([self._seed, self.sensor_id,
                                                                2 ** 31 - 1 - k]))
                for k in range(count)]

    def _update(self, context, state) -> None:
        frame_number = int(round(context.get_time() / self._period))
        rng = np.random.default_rng([self._seed, self.sensor_id, frame_number])
        if self.renderer.config.model == "gel":
            image = self.renderer.render_contact(self.contact_geometry(context), rng)
        else:
            image = self.renderer.render(*self.contact_pose(context), rng)
        state.get_mutable_abstract_state(self._image).set_value(image)


class Status:
    """The estimator's ``status`` output; anything but OK means the estimate was held."""

    OK, NO_CONTACT, OUT_OF_RANGE, BAD_FRAME, NOT_FINITE = range(5)
    NAMES = ("ok", "no contact", "out of range", "blank or saturated frame", "non-finite output")


# Discrete state layout: _ESTIMATED is 1 once an update has made a pose (status OK).
_Z, _ROLL, _PITCH, _E_SSIM, _CONTACT, _STATUS, _ESTIMATED = range(7)


class TactileEstimator(LeafSystem):
    """Camera frame -> processing -> CNN -> (z, roll, pitch) -> contact frame in the hand frame.

    Inputs ``image`` (abstract uint8 frame) and ``finger_state`` [q1; q2; v1; v2] of ``hand``.
    Every ``period`` seconds
    the frame is processed (process.py), compared with the model's no-contact reference
    (e_SSIM) and, on contact, passed through the pose network. Outputs:
    ``contact_frame`` [t_x; t_y] (6) of finger ``finger`` in the hand frame, from the held pose
    and the current tip kinematics (t_y from the finger's base y axis, contact_frames.py);
    ``pose`` [z, roll, pitch]; ``e_ssim`` (against the model's reference: the paper's
    statistic, logged); ``contact`` (1 when the frame shows contact and the predicted z > 0, and
    only once the estimator has made a pose: the initial zero pose is not an estimate, so the
    grasp does not switch to torque mode, or stay in it, on a frame the network could not
    place); ``status`` (a Status code) and ``estimate_held`` (1 when the last update kept the
    previous pose: no contact, a pose outside the trained ranges, a blank or saturated frame,
    or a non-finite network output). A frame of the wrong size or dtype raises ValueError.

    Contact is ``detector``'s test (contact.ContactDetector, calibrated on the sensor's own
    start-up frames) when given, else e_SSIM > the model's fixed threshold.
    """

    def __init__(self, hand: Hand, finger: int, model: PoseModel, period: float,
                 range_margin: float, detector: ContactDetector | None = None):
        super().__init__()
        self.finger, self.model, self._margin = finger, model, range_margin
        self.detector = detector
        self._y_ref = hand.finger_y[finger]
        self._kinematics = _TipKinematics(hand, finger)
        self._image = self.DeclareAbstractInputPort("image", AbstractValue.Make(model.reference))
        self._state = self.DeclareVectorInputPort("finger_state", 2 * hand.num_joints)
        initial = np.zeros(7)
        initial[_STATUS] = Status.NO_CONTACT
        self._estimate = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        held = {self.discrete_state_ticket(self._estimate)}
        self.DeclareVectorOutputPort("contact_frame", 6, self._calc_frame,
                                     held | {self._state.ticket()})
        for name, size, calc in (("pose", 3, lambda e: e[_Z:_PITCH + 1]),
                                 ("e_ssim", 1, lambda e: e[_E_SSIM:_E_SSIM + 1]),
                                 ("contact", 1, lambda e: [e[_CONTACT] * e[_ESTIMATED]]),
                                 ("status", 1, lambda e: e[_STATUS:_STATUS + 1]),
                                 ("estimate_held", 1,
                                  lambda e: [float(e[_STATUS] != Status.OK)])):
            self.DeclareVectorOutputPort(
                name, size, lambda context, out, calc=calc: out.SetFromVector(
                    calc(context.get_discrete_state(self._estimate).value())), held)

    def estimate(self, frame: np.ndarray, previous: np.ndarray) -> np.ndarray:
        """The next state [z, roll, pitch, e_ssim, contact, status, estimated] from a camera
        frame."""
        check_frame(frame)
        new = previous.copy()
        if frame.std() < 1.0 or (frame >= 250).mean() > 0.5:
            new[_STATUS] = Status.BAD_FRAME
            return new
        image = process_frame(frame)
        new[_E_SSIM] = e_ssim(image, self.model.reference)
        touching = (self.detector.touching(frame) if self.detector is not None
                    else new[_E_SSIM] > self.model.ssim_threshold)
        if not touching:
            new[_CONTACT], new[_STATUS] = 0.0, Status.NO_CONTACT
            return new
        pose = self.model.predict(image)
        if not np.all(np.isfinite(pose)):
            new[_STATUS] = Status.NOT_FINITE
        elif not self.model.ranges.contains(pose, self._margin):
            new[_CONTACT], new[_STATUS] = float(pose[0] > 0.0), Status.OUT_OF_RANGE
        else:
            new[_Z:_PITCH + 1], new[_CONTACT], new[_STATUS] = pose, 1.0, Status.OK
            new[_ESTIMATED] = 1.0
        return new

    def _update(self, context, discrete_state) -> None:
        previous = context.get_discrete_state(self._estimate).value()
        frame = self._image.Eval(context)
        discrete_state.get_mutable_vector(self._estimate).SetFromVector(
            self.estimate(frame, previous))

    def _calc_frame(self, context, output: BasicVector) -> None:
        e = context.get_discrete_state(self._estimate).value()
        n_H = self._kinematics.R_HS(self._state.Eval(context)) @ normal_from_pose(e[_ROLL],
                                                                                   e[_PITCH])
        output.SetFromVector(np.concatenate(contact_frames.tangents_from_normal(n_H, self._y_ref)))


def add_tactile_contact_frames(builder: DiagramBuilder, station: Station, rig: Rig) -> OutputPort:
    """Adds both fingertips' TactileSensor (reading the sim station's cheat ports) and
    TactileEstimator for the rig's hand and ``scenario.tactile``, named ``tactile_sensor<i>`` /
    ``tactile_estimator<i>``; returns the 12-vector [t_x1, t_y1, t_x2, t_y2] port, the contract
    of ``contact_truth.contact_frames``. Each estimator's contact detector is calibrated on its
    sensor's start-up frames (TactileSensor.startup_frames); a Multiplexer
    ``tactile_estimate_held`` gives both estimators' ``estimate_held`` [finger 1, finger 2]."""
    config, hand = rig.scenario.tactile, rig.hand
    shape = rig.object_model.shape
    object_radius = shape.R if isinstance(shape, Sphere) else None
    mux = builder.AddNamedSystem("tactile_contact_frames", Multiplexer([6, 6]))
    held = builder.AddNamedSystem("tactile_estimate_held", Multiplexer(2))
    for finger in range(2):
        sensor_id = finger + 1
        model = load_model(sensor_id, config.weights[finger] if config.weights else None)
        render = RenderConfig(**(model.info.get("data") or {}).get("render") or {})
        sensor = builder.AddNamedSystem(f"tactile_sensor{sensor_id}", TactileSensor(
            hand, finger, config.camera_period, config.gel_modulus, config.seed, render,
            object_radius))
        estimator = builder.AddNamedSystem(f"tactile_estimator{sensor_id}", TactileEstimator(
            hand, finger, model, config.estimator_period, config.range_margin,
            ContactDetector.calibrate(sensor.startup_frames())))
        for name in ("contact_frames", "contact_forces", "signed_distance"):
            builder.Connect(station.port(f"contact_truth.{name}"), sensor.GetInputPort(name))
        for system in (sensor, estimator):
            builder.Connect(station.port("fingers.state_measured"),
                            system.GetInputPort("finger_state"))
        builder.Connect(sensor.GetOutputPort("image"), estimator.GetInputPort("image"))
        builder.Connect(estimator.GetOutputPort("contact_frame"), mux.get_input_port(finger))
        builder.Connect(estimator.GetOutputPort("estimate_held"), held.get_input_port(finger))
    return mux.get_output_port()
