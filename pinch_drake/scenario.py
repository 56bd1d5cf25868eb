"""Typed scenario files: one YAML file per runnable diagram.

Scenarios are dataclasses loaded with Drake's ``yaml_load_typed``, so an unknown key is an error that
names the key. Units are SI and radians, except fields whose name says otherwise (``*_deg``).
"""

import copy
import dataclasses as dc
import math
import typing
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump
from pydrake.multibody.plant import MultibodyPlantConfig
from pydrake.systems.analysis import GetIntegrationSchemes, SimulatorConfig

from pinch_drake.hand import Hand, HandError, scenario_hand
from pinch_drake.tactile.config import TactileConfig
from pinch_drake.validation import (MAX_SECONDS, ScenarioError,  # noqa: F401
                                    all_finite, finite_nonnegative, finite_positive, load_typed,
                                    parse_yaml_value, require)
from pinch_drake.resources import ResourceError, diagram_path, model_path

OBJECT_SHAPES = ("cube", "trapezoid", "sphere", "ellipsoid", "cylinder")
CONTACT_FRAME_SOURCES = ("truth", "tactile")
STATION_CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")
# Integrators that can carry the continuous plant's stiff contact and Stribeck friction (an
# explicit one, runge_kutta3 included, did not finish 1 s of sim_trapezoid in minutes).
IMPLICIT_SCHEMES = ("implicit_euler", "radau1", "radau3", "velocity_implicit_euler")


@dc.dataclass
class ObjectConfig:
    """The grasped object, placed in the hand base frame: one of the paper's three (Fig. sys00),
    the bundled ellipsoid or cylinder, or the path of an SDF file (relative to the scenario file)
    with one link named ``object``, its frame at the centre of mass, and one convex collision
    geometry.

    By default the object is rigid and weighs what its file says. ``mass`` [kg] makes it a denser
    copy of the same shape (mass and inertia scaled alike; at least the file's mass);
    ``point_stiffness`` [N/m] (point contact) and ``hydroelastic_modulus`` [Pa] (hydroelastic
    contact, ``plant.contact_model``) make its surface compliant, like a foam or a thin cardboard
    wall, with Hunt-Crossley ``dissipation`` [s/m] (default ``contact.dissipation``).
    """

    shape: str = "cube"
    position: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    rpy_deg: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, 0.0])
    mass: typing.Optional[float] = None
    point_stiffness: typing.Optional[float] = None
    hydroelastic_modulus: typing.Optional[float] = None
    dissipation: typing.Optional[float] = None

    def validate(self) -> None:
        shape = self.shape
        require(shape in OBJECT_SHAPES or (shape.endswith(".sdf") and Path(shape).is_file()),
                "object.shape", f"unknown shape '{shape}' (choose from {', '.join(OBJECT_SHAPES)}, "
                                f"or give the path of an existing .sdf file)")
        for name in ("position", "rpy_deg"):
            values = getattr(self, name)
            require(len(values) == 3, f"object.{name}", f"needs 3 numbers, got {values}")
            require(all_finite(values), f"object.{name}", f"non-finite value in {values}")
        require(self.mass is None or finite_positive(self.mass), "object.mass",
                f"must be > 0 kg, got {self.mass}")
        for name in ("point_stiffness", "hydroelastic_modulus"):
            value = getattr(self, name)
            require(value is None or finite_positive(value), f"object.{name}",
                    f"must be > 0, got {value}")
        require(self.dissipation is None or finite_nonnegative(self.dissipation),
                "object.dissipation", f"damping must be >= 0, got {self.dissipation}")


@dc.dataclass
class ControllerConfig:
    """Parameters of eq. (control): f_d [N], K_v [N m s/rad per joint], r [m], period [s] (0: a
    continuous-time controller, as analysed in the paper's appendix).

    ``frame_error_deg`` [deg, per contact] is a systematic error of the measured contact surface
    orientation (section "Simulation results"): the frame the controller receives is the true one
    turned by this angle about its t_y axis.

    ``frame_noise_deg`` [deg; about t_x1, t_y1, t_x2, t_y2] adds a random error on top: standard
    deviations of Gaussian tilts of each frame about its own t_x and t_y axes, drawn afresh
    every ``frame_noise_period`` [s] from the scenario's ``seed`` and held in between (a stand-in
    for the tactile estimator's error, whose roll and pitch are tilts about t_x and t_y).

    Beyond the paper (docs/beyond_the_paper.md): ``rolling_setpoint`` [phi*, psi*] [rad], the
    rolling angles' set-points when the controller's ``rolling_setpoint`` input is unconnected;
    ``gravity_compensation`` adds -tau_g(q) of the fingers' own weight; ``load_mass`` [kg], a
    known object mass whose weight the tips carry (m g / 2 each); ``orientation_stiffness`` [N
    m/rad], the stiffness of the grasp-line set-point when the controller's ``grasp_line`` input
    is connected (an ObjectOrientationController).
    """

    f_d: float = 4.0
    K_v: typing.List[float] = dc.field(default_factory=lambda: [0.07] * 4)
    r: float = 0.015
    control_period: float = 0.001
    frame_error_deg: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    frame_noise_deg: typing.List[float] = dc.field(default_factory=lambda: [0.0] * 4)
    frame_noise_period: float = 0.1
    rolling_setpoint: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    gravity_compensation: bool = False
    load_mass: float = 0.0
    orientation_stiffness: float = 0.3

    def validate(self, hand: Hand) -> None:
        n = hand.joints_per_finger
        require(finite_positive(self.f_d), "controller.f_d",
                f"must be a positive force in N, got {self.f_d}")
        require(len(self.K_v) == n, "controller.K_v",
                f"needs {n} per-joint gains for hand {hand.name}, got {len(self.K_v)}")
        require(all(finite_nonnegative(k) for k in self.K_v), "controller.K_v",
                f"damping gains must be >= 0, got {self.K_v}")
        require(finite_positive(self.r), "controller.r", f"must be a positive radius in m, got "
                                                          f"{self.r}")
        require(finite_nonnegative(self.control_period), "controller.control_period",
                f"must be >= 0 s (0: continuous time), got {self.control_period}")
        require(len(self.frame_error_deg) == 2 and all(abs(e) < 90 for e in self.frame_error_deg),
                "controller.frame_error_deg",
                f"needs 2 angles within +-90 deg, got {self.frame_error_deg}")
        require(len(self.frame_noise_deg) == 4
                and all(finite_nonnegative(e) and e < 90 for e in self.frame_noise_deg),
                "controller.frame_noise_deg",
                f"needs 4 standard deviations in [0, 90) deg, got {self.frame_noise_deg}")
        require(finite_positive(self.frame_noise_period), "controller.frame_noise_period",
                f"must be > 0 s, got {self.frame_noise_period}")
        require(len(self.rolling_setpoint) == 2 and all_finite(self.rolling_setpoint)
                and all(abs(a) < math.pi / 2 for a in self.rolling_setpoint),
                "controller.rolling_setpoint",
                f"needs 2 angles [phi*, psi*] within +-pi/2 rad, got {self.rolling_setpoint}")
        require(finite_nonnegative(self.load_mass), "controller.load_mass",
                f"must be >= 0 kg, got {self.load_mass}")
        require(finite_nonnegative(self.orientation_stiffness), "controller.orientation_stiffness",
                f"must be >= 0 N m/rad, got {self.orientation_stiffness}")


@dc.dataclass
class ContactConfig:
    """Compliant contact between the soft tips and the rigid object.

    ``point_stiffness`` [N/m] is the tip stiffness for point contact (``plant.contact_model:
    point``); ``tip_modulus`` [Pa] the hydroelastic modulus of the tips for hydroelastic contact;
    ``dissipation`` [s/m] the Hunt-Crossley dissipation; ``relaxation_time`` [s] SAP's linear
    dissipation; ``friction`` the Coulomb coefficient (static = dynamic); ``resolution_hint`` [m]
    the tip mesh size; ``spin_friction`` [N m s] the paper's K_s about the interaction line
    (eqs. sys1, sys2).
    """

    point_stiffness: float = 2.0e4

    tip_modulus: float = 2.0e6
    dissipation: float = 5.0
    relaxation_time: float = 0.01
    friction: float = 1.0
    resolution_hint: float = 0.002
    spin_friction: float = 2e-4

    def validate(self) -> None:
        require(finite_positive(self.point_stiffness), "contact.point_stiffness",
                f"must be > 0 N/m, got {self.point_stiffness}")
        require(finite_positive(self.tip_modulus), "contact.tip_modulus",
                f"must be > 0 Pa, got {self.tip_modulus}")
        for name in ("dissipation", "relaxation_time", "friction", "spin_friction"):
            require(finite_nonnegative(getattr(self, name)), f"contact.{name}",
                    f"must be >= 0, got {getattr(self, name)}")
        require(finite_positive(self.resolution_hint), "contact.resolution_hint",
                f"must be > 0 m, got {self.resolution_hint}")


@dc.dataclass
class InitialConfig:
    """The initial grasp: tip-centre targets in the hand base frame [m], solved by IK.

    Each target is first moved onto the object so that the tip sphere penetrates the object by
    ``penetration`` [m] along the closest-point normal: the simulation starts in contact.
    Alternatively ``q`` gives all 8 joint angles [rad] (finger 1 first) and skips the IK.
    With ``tip_jitter`` [m] or ``object_jitter_deg`` > 0, the tip targets and the object's roll,
    pitch and yaw are perturbed uniformly within +-jitter, drawn from the scenario's ``seed``.
    """

    tip1: typing.List[float] = dc.field(default_factory=lambda: [-0.04, 0.0, 0.0])
    tip2: typing.List[float] = dc.field(default_factory=lambda: [0.04, 0.0, 0.0])
    penetration: float = 0.0002
    q: typing.Optional[list[float]] = None
    tip_jitter: float = 0.0
    object_jitter_deg: float = 0.0

    def validate(self, hand: Hand) -> None:
        for name in ("tip1", "tip2"):
            values = getattr(self, name)
            require(len(values) == 3, f"initial.{name}", f"needs 3 numbers, got {values}")
            require(all_finite(values), f"initial.{name}", f"non-finite value in {values}")
        require(self.q is None or (len(self.q) == hand.num_joints and all_finite(self.q)),
                "initial.q", f"needs {hand.num_joints} finite joint angles for hand {hand.name} "
                             f"(finger 1 first), got {self.q}")
        require(finite_nonnegative(self.penetration), "initial.penetration",
                f"must be >= 0 m, got {self.penetration}")
        for name in ("tip_jitter", "object_jitter_deg"):
            require(finite_nonnegative(getattr(self, name)), f"initial.{name}",
                    f"must be >= 0, got {getattr(self, name)}")


@dc.dataclass
class ConvergenceCriteria:
    """When a run counts as converged (issue #2's acceptance thresholds)."""

    force_error_rel: float = 0.02
    parallel_angle_deg: float = 0.5
    joint_speed: float = 1e-3
    object_linear_speed: float = 1e-3
    object_angular_speed: float = 1e-2
    beta_residual_deg: float = 0.5

    def validate(self) -> None:
        for field in dc.fields(self):
            value = getattr(self, field.name)
            require(finite_positive(value), f"convergence.{field.name}",
                    f"must be a finite threshold > 0, got {value}")


@dc.dataclass
class PhasesConfig:
    """The grasp's closing phase (section "System Integration"; control/grasp_phase.py).

    The fingers start at ``initial.q`` (open) and are driven in position mode to ``closing_q``
    (all joint angles [rad], finger 1 first; targets past the object, so the tips press on it) by
    the station's joint PD (``position_kp`` [N m/rad], ``position_kd`` [N m s/rad], the hand's own
    position mode), the command moving at ``closing_speed`` [rad/s] per joint so that the tips
    touch slowly instead of striking the object, until both contact flags have been up for ``contact_debounce`` [s]; then torque
    mode under eq. (control). A flag down for longer than ``contact_loss_timeout`` [s] while
    grasping re-closes; no contact on both tips within ``closing_timeout`` [s] of a closing's
    start holds the joints where they are (MODE_HOLD).
    """

    closing_q: typing.List[float] = dc.field(default_factory=list)
    contact_debounce: float = 0.005
    contact_loss_timeout: float = 0.05
    closing_timeout: float = 5.0
    closing_speed: float = 1.0
    position_kp: float = 2.0
    position_kd: float = 0.05

    def validate(self, hand: Hand) -> None:
        require(len(self.closing_q) == hand.num_joints and all_finite(self.closing_q),
                "phases.closing_q", f"needs {hand.num_joints} finite joint angles for hand "
                                    f"{hand.name} (finger 1 first), got {self.closing_q}")
        for name in ("contact_debounce", "contact_loss_timeout", "position_kd"):
            require(finite_nonnegative(getattr(self, name)), f"phases.{name}",
                    f"must be >= 0, got {getattr(self, name)}")
        for name in ("closing_timeout", "closing_speed", "position_kp"):
            require(finite_positive(getattr(self, name)), f"phases.{name}",
                    f"must be > 0, got {getattr(self, name)}")


@dc.dataclass
class PulseConfig:
    """One push on a finger (Fig. perturbation; sim station only): a constant force of
    ``magnitude`` [N] along ``direction`` (hand frame, normalised) on the link ``body`` of finger
    ``finger`` (1 or 2; "" is the hand's tip link), at the link's frame origin, from ``start`` [s]
    for ``duration`` [s], on the 1 ms grid of station.disturbance.PULSE_PERIOD."""

    start: float = 0.0
    magnitude: float = 1.0
    duration: float = 0.1
    direction: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0, -1.0])
    finger: int = 2
    body: str = ""

    def validate(self, field: str, earliest: float) -> None:
        """``field``: this pulse's name in the scenario; ``earliest``: the previous one's end."""
        require(math.isfinite(self.start) and self.start >= earliest, f"{field}.start",
                f"must be >= {earliest:g} s (pulses in time order, after the previous one's end), "
                f"got {self.start}")
        require(finite_positive(self.duration), f"{field}.duration",
                f"must be > 0 s, got {self.duration}")
        require(finite_nonnegative(self.magnitude), f"{field}.magnitude",
                f"must be >= 0 N, got {self.magnitude}")
        require(len(self.direction) == 3 and all_finite(self.direction) and any(self.direction),
                f"{field}.direction", f"needs 3 finite numbers, not all zero, got {self.direction}")
        require(self.finger in (1, 2), f"{field}.finger", f"must be 1 or 2, got {self.finger}")


@dc.dataclass
class PerturbationConfig:
    """External force ``pulses`` during a run, in time order and not overlapping, and how soon
    after each pulse's end the joint speeds must be back below ``convergence.joint_speed``
    (``recovery_timeout`` [s]) for the grasp to count as recovered."""

    pulses: typing.List[PulseConfig] = dc.field(default_factory=list)
    recovery_timeout: float = 5.0

    def validate(self) -> None:
        require(finite_positive(self.recovery_timeout), "perturbation.recovery_timeout",
                f"must be > 0 s, got {self.recovery_timeout}")
        end = 0.0
        for k, pulse in enumerate(self.pulses):
            pulse.validate(f"perturbation.pulses[{k}]", end)
            end = pulse.start + pulse.duration


# The reorientation experiment's default targets [deg about the grasp frame's y and z axes]: 8 on
# a 20 deg circle, 45 deg apart, in order, so that each step from the previous one is 15.3 deg
# (the first 20 deg from the grasp's own orientation).
DEFAULT_REORIENT_TARGETS_DEG = [
    [round(20.0 * math.cos(math.radians(a)), 6), round(20.0 * math.sin(math.radians(a)), 6)]
    for a in range(0, 360, 45)]


@dc.dataclass
class ReorientConfig:
    """In-hand reorientation (docs/beyond_the_paper.md; control/orientation.py): from ``start``
    [s] on, the object is turned to each of ``targets_deg`` in turn, ``hold`` [s] each: [a, b]
    [deg], the rotation a y_g + b z_g relative to the grasp's orientation at ``start``, where x_g
    is the grasp line t1t2 then, y_g the hand's tangent reference made orthogonal to it and z_g =
    x_g x y_g (the rotation about x_g, the pinch axis, is not controlled). The command moves
    towards each target at ``rate_deg_s``; the outer loop updates every ``period`` [s]. With
    ``follow_rolling`` the rolling set-points follow the rolling angles while the command moves
    (ObjectOrientationController); else they stay [0, 0], the paper's. ``integral_gain`` [1/s]
    turns the grasp-line set-point by the integral of the error of the object's axis as the
    contact normals measure it (0: no such feedback), by at most ``max_correction_deg``."""

    targets_deg: typing.List[typing.List[float]] = dc.field(
        default_factory=lambda: copy.deepcopy(DEFAULT_REORIENT_TARGETS_DEG))
    start: float = 3.0
    hold: float = 3.0
    rate_deg_s: float = 20.0
    period: float = 0.001
    follow_rolling: bool = False
    integral_gain: float = 1.0
    max_correction_deg: float = 5.0

    def validate(self) -> None:
        require(len(self.targets_deg) > 0 and all(
            len(t) == 2 and all_finite(t) and all(abs(a) <= 45.0 for a in t)
            for t in self.targets_deg), "reorient.targets_deg",
            f"needs a list of [a, b] angle pairs within +-45 deg, got {self.targets_deg}")
        require(finite_nonnegative(self.start), "reorient.start", f"must be >= 0 s, got "
                                                                  f"{self.start}")
        require(finite_nonnegative(self.integral_gain), "reorient.integral_gain",
                f"must be >= 0 1/s, got {self.integral_gain}")
        for name in ("hold", "rate_deg_s", "period", "max_correction_deg"):
            require(finite_positive(getattr(self, name)), f"reorient.{name}",
                    f"must be > 0, got {getattr(self, name)}")


@dc.dataclass
class SlipAdaptiveConfig:
    """Slip-adaptive grasp force (control/slip_adaptive.py): while the tips' midpoint moves faster
    than ``threshold`` [m/s], f_d rises at ``rise_rate`` [N/s] up to ``max_ratio`` (< 2) times
    ``controller.f_d``; ``hold`` [s] after the last such sample it falls back at ``fall_rate``
    [N/s]. Updated every ``period`` [s]."""

    threshold: float = 2e-3
    rise_rate: float = 200.0
    fall_rate: float = 0.5
    hold: float = 1.0
    max_ratio: float = 1.9
    period: float = 0.001

    def validate(self) -> None:
        for name in ("threshold", "rise_rate", "fall_rate", "period"):
            require(finite_positive(getattr(self, name)), f"slip_adaptive.{name}",
                    f"must be > 0, got {getattr(self, name)}")
        require(finite_nonnegative(self.hold), "slip_adaptive.hold",
                f"must be >= 0 s, got {self.hold}")
        require(math.isfinite(self.max_ratio) and 1.0 <= self.max_ratio < 2.0,
                "slip_adaptive.max_ratio", f"must be in [1, 2), got {self.max_ratio}")


@dc.dataclass
class Scenario:
    """One runnable diagram. The plant steps at 0.1 ms while the controller runs at 1 kHz: Drake's
    SAP-family solvers regularise friction so that a stuck contact creeps at a speed proportional
    to the step and to the inverse mass (2.1 g here); at 1 ms the trapezoid's loaded contacts
    crept at 1 mm/s and the prism was squeezed out, at 0.1 ms they creep at 0.1 mm/s.

    ``plant.time_step: 0`` selects Drake's continuous-time plant instead: compliant point (or
    hydroelastic) contact with Stribeck friction, whose stuck contacts slip at most
    ``plant.stiction_tolerance`` whatever the step, integrated by ``simulator`` (Drake's
    SimulatorConfig: ``integration_scheme``, one of IMPLICIT_SCHEMES for that plant,
    ``accuracy``, ``max_step_size`` [s]); docs/sim_speed.md has the measured options. With a
    discrete plant ``simulator`` only integrates continuous controller states, if any.
    """

    name: str = "sim_cube"
    object: ObjectConfig = dc.field(default_factory=ObjectConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    plant: MultibodyPlantConfig = dc.field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=1e-4, contact_model="point", discrete_contact_approximation="lagged",
            stiction_tolerance=1e-5)
    )
    simulator: SimulatorConfig = dc.field(default_factory=SimulatorConfig)
    contact: ContactConfig = dc.field(default_factory=ContactConfig)
    initial: InitialConfig = dc.field(default_factory=InitialConfig)
    convergence: ConvergenceCriteria = dc.field(default_factory=ConvergenceCriteria)
    duration: float = 30.0
    gravity: bool = False
    # With gravity, whether it pulls on the fingers' links too; false: the hand's own driver
    # carries their weight (eq. sys1 has no gravity term) and only the object's weight is felt.
    gravity_on_fingers: bool = True
    seed: int = 0
    # The hand (pinch_drake.hand.HANDS) and, for a hand of more than two fingers, which two pinch
    # (finger 1 first; default the hand's own choice).
    hand: str = "sim_finger"
    hand_fingers: typing.Optional[list[str]] = None
    # Where the controller's contact frames come from: the station's ground truth, or simulated
    # TacTip images through the pose networks (section "dnn"), configured by ``tactile``.
    contact_frames: str = "truth"
    tactile: TactileConfig = dc.field(default_factory=TactileConfig)
    # A grasp that starts open and closes (PhasesConfig); None: the run starts in contact, in
    # torque mode.
    phases: typing.Optional[PhasesConfig] = None
    # External force pulses on the fingers (PerturbationConfig; sim station only); None: none.
    perturbation: typing.Optional[PerturbationConfig] = None
    # In-hand reorientation targets (ReorientConfig); None: the grasp holds its orientation.
    reorient: typing.Optional[ReorientConfig] = None
    # Slip-adaptive grasp force (SlipAdaptiveConfig); None: f_d stays controller.f_d.
    slip_adaptive: typing.Optional[SlipAdaptiveConfig] = None

    def validate(self) -> None:
        """Raises ScenarioError ``<field>: <what is valid>`` for the first field that cannot be
        simulated, and for combinations the code does not support."""
        try:
            hand = scenario_hand(self)
        except HandError as e:
            raise ScenarioError(str(e)) from None
        self.object.validate()
        self.controller.validate(hand)
        _validate_plant(self.plant)
        _validate_simulator(self.simulator, continuous=self.plant.time_step == 0)
        self.contact.validate()
        self.initial.validate(hand)
        self.convergence.validate()
        require(finite_positive(self.duration) and self.duration <= MAX_SECONDS, "duration",
                f"must be > 0 s and <= {MAX_SECONDS:g} s, got {self.duration}")
        require(self.contact_frames in CONTACT_FRAME_SOURCES, "contact_frames",
                f"'{self.contact_frames}' (choose from {', '.join(CONTACT_FRAME_SOURCES)})")
        self.tactile.validate()
        if self.phases is not None:
            self.phases.validate(hand)
            require(self.initial.q is not None, "initial.q",
                    "a scenario with phases starts open at initial.q")
            require(self.controller.control_period > 0, "controller.control_period",
                    "phases need a discrete controller (> 0 s) whose rolling angles can be reset")
        if self.perturbation is not None:
            self.perturbation.validate()
        if self.reorient is not None:
            self.reorient.validate()
        if self.slip_adaptive is not None:
            self.slip_adaptive.validate()


def _validate_plant(p: MultibodyPlantConfig) -> None:
    """Drake's MultibodyPlantConfig, as the stations use it."""
    require(finite_nonnegative(p.time_step), "plant.time_step",
            f"must be > 0 s (a discrete plant) or 0 (continuous time), got {p.time_step}")
    require(p.discrete_contact_approximation in STATION_CONTACT_APPROXIMATIONS,
            "plant.discrete_contact_approximation",
            f"'{p.discrete_contact_approximation}' (choose from "
            f"{', '.join(STATION_CONTACT_APPROXIMATIONS)})")
    require(finite_positive(p.stiction_tolerance), "plant.stiction_tolerance",
            f"must be > 0 m/s, got {p.stiction_tolerance}")


def _validate_simulator(c: SimulatorConfig, continuous: bool) -> None:
    """Drake's SimulatorConfig; a continuous plant needs an implicit integrator."""
    schemes = IMPLICIT_SCHEMES if continuous else tuple(GetIntegrationSchemes())
    require(c.integration_scheme in schemes, "simulator.integration_scheme",
            f"'{c.integration_scheme}' (choose from {', '.join(schemes)}"
            + ("; plant.time_step 0 is a stiff continuous plant)" if continuous else ")"))
    require(finite_positive(c.accuracy) and c.accuracy <= 1, "simulator.accuracy",
            f"must be in (0, 1], got {c.accuracy}")
    require(finite_positive(c.max_step_size), "simulator.max_step_size",
            f"must be > 0 s, got {c.max_step_size}")
    require(c.start_time == 0, "simulator.start_time", f"must be 0 s, got {c.start_time}")
    require(finite_nonnegative(c.target_realtime_rate), "simulator.target_realtime_rate",
            f"must be >= 0 (0: as fast as possible), got {c.target_realtime_rate}")


def load_scenario(path_or_name, overrides=()) -> Scenario:
    """Loads and validates a scenario from a file path or a bundled name such as ``sim_cube``,
    then applies ``overrides``: ``KEY=VALUE`` strings (``apply_overrides``, the command line's
    ``--set``)."""
    path = Path(path_or_name)
    if not path.exists():
        try:
            path = diagram_path(str(path_or_name))
        except ResourceError as e:
            raise ScenarioError(str(e)) from None
    scenario = load_typed(Scenario, path, defaults=Scenario())
    if scenario.object.shape.endswith(".sdf"):
        scenario.object.shape = str((path.parent / scenario.object.shape).resolve())
    scenario = apply_overrides(scenario, overrides)
    where = " ".join([str(path), *(f"--set {item}" for item in overrides)])
    validate(scenario, where=where)
    return scenario


def apply_overrides(scenario: Scenario, overrides) -> Scenario:
    """The scenario with each ``KEY=VALUE`` of ``overrides`` applied in order: KEY a dotted field
    name (``controller.f_d``), VALUE parsed as YAML (``6``, ``[0.1, 0.1, 0.1, 0.1]``,
    ``tactile``), loaded with ``yaml_load_typed`` over the scenario so that a bad key or value is
    the same one-line ScenarioError as in a file, naming ``--set KEY=VALUE``. Not validated: the
    caller validates the result."""
    for item in overrides:
        key, sep, text = item.partition("=")
        where = f"--set {item}"
        if not sep or not key or not all(part.isidentifier() for part in key.split(".")):
            raise ScenarioError(f"{where}: needs KEY=VALUE with KEY a dotted field name such as "
                                f"controller.f_d")
        _check_field_path(Scenario, key.split("."), where)
        value = parse_yaml_value(text, where)
        for part in reversed(key.split(".")):
            value = {part: value}
        scenario = load_typed(Scenario, None, defaults=scenario, text=yaml_dump(value),
                              where=where)
        if key == "object.shape" and scenario.object.shape.endswith(".sdf"):
            scenario.object.shape = str(Path(scenario.object.shape).resolve())
    return scenario


def _fields(schema) -> dict:
    """Field name -> type of a dataclass or of a Drake config class (``__fields__``)."""
    if dc.is_dataclass(schema):
        return typing.get_type_hints(schema)
    return {f.name: f.type for f in getattr(schema, "__fields__", ())}


def _check_field_path(schema, parts: list[str], where: str, prefix: str = "") -> None:
    """ScenarioError naming the first of the dotted ``parts`` that is not a field of ``schema``
    (descending into nested configs, Optional ones included)."""
    fields = _fields(schema)
    name = parts[0]
    if name not in fields:
        owner = prefix.rstrip(".") or "the scenario"
        raise ScenarioError(f"{where}: {owner} has no field '{name}' (fields: "
                            f"{', '.join(fields)})")
    inner = [t for t in (fields[name], *typing.get_args(fields[name])) if _fields(t)]
    if len(parts) > 1:
        if not inner:
            raise ScenarioError(f"{where}: {prefix}{name} is a value, it has no field "
                                f"'{parts[1]}'")
        _check_field_path(inner[0], parts[1:], where, f"{prefix}{name}.")


def validate(scenario: Scenario, where: str = "scenario") -> None:
    """Raises ScenarioError ``<where>: <field>: <what is valid>`` for the first field whose value
    cannot be simulated (each config checks its own fields: ``<Config>.validate``)."""
    try:
        scenario.validate()
    except ScenarioError as e:
        raise ScenarioError(f"{where}: {e}") from None


def perturbed(scenario: Scenario) -> Scenario:
    """The scenario with its initial tip targets and object pose jittered by ``seed``."""
    i = scenario.initial
    if i.tip_jitter == 0 and i.object_jitter_deg == 0:
        return scenario
    rng = np.random.default_rng(scenario.seed)
    out = copy.deepcopy(scenario)
    out.initial.tip1 = (np.asarray(i.tip1) + rng.uniform(-1, 1, 3) * i.tip_jitter).tolist()
    out.initial.tip2 = (np.asarray(i.tip2) + rng.uniform(-1, 1, 3) * i.tip_jitter).tolist()
    out.object.rpy_deg = (np.asarray(scenario.object.rpy_deg)
                          + rng.uniform(-1, 1, 3) * i.object_jitter_deg).tolist()
    return out


def object_model_file(shape: str) -> Path:
    """The SDF file of ``object.shape``: a bundled model, or the user's file."""
    return Path(shape) if shape.endswith(".sdf") else model_path(f"sdf/{shape}.sdf")

