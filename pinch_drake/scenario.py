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
from pydrake.common.yaml import yaml_dump, yaml_load, yaml_load_typed
from pydrake.multibody.plant import MultibodyPlantConfig

from pinch_drake.hand import HandError, scenario_hand
from pinch_drake.tactile.config import TactileConfig
from pinch_drake.resources import ResourceError, diagram_path, model_path

OBJECT_SHAPES = ("cube", "trapezoid", "sphere", "ellipsoid", "cylinder")
CONTACT_FRAME_SOURCES = ("truth", "tactile")
STATION_CONTACT_APPROXIMATIONS = ("sap", "lagged", "similar")


class ScenarioError(ValueError):
    """A scenario that cannot be run; the message names the file and the field."""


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
    """

    f_d: float = 4.0
    K_v: typing.List[float] = dc.field(default_factory=lambda: [0.07] * 4)
    r: float = 0.015
    control_period: float = 0.001
    frame_error_deg: typing.List[float] = dc.field(default_factory=lambda: [0.0, 0.0])
    frame_noise_deg: typing.List[float] = dc.field(default_factory=lambda: [0.0] * 4)
    frame_noise_period: float = 0.1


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


@dc.dataclass
class ConvergenceCriteria:
    """When a run counts as converged (issue #2's acceptance thresholds)."""

    force_error_rel: float = 0.02
    parallel_angle_deg: float = 0.5
    joint_speed: float = 1e-3
    object_linear_speed: float = 1e-3
    object_angular_speed: float = 1e-2
    beta_residual_deg: float = 0.5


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


@dc.dataclass
class PerturbationConfig:
    """External force ``pulses`` during a run, in time order and not overlapping, and how soon
    after each pulse's end the joint speeds must be back below ``convergence.joint_speed``
    (``recovery_timeout`` [s]) for the grasp to count as recovered."""

    pulses: typing.List[PulseConfig] = dc.field(default_factory=list)
    recovery_timeout: float = 5.0


@dc.dataclass
class Scenario:
    """One runnable diagram. The plant steps at 0.1 ms while the controller runs at 1 kHz: Drake's
    SAP-family solvers regularise friction so that a stuck contact creeps at a speed proportional
    to the step and to the inverse mass (2.1 g here); at 1 ms the trapezoid's loaded contacts
    crept at 1 mm/s and the prism was squeezed out, at 0.1 ms they creep at 0.1 mm/s."""

    name: str = "sim_cube"
    object: ObjectConfig = dc.field(default_factory=ObjectConfig)
    controller: ControllerConfig = dc.field(default_factory=ControllerConfig)
    plant: MultibodyPlantConfig = dc.field(
        default_factory=lambda: MultibodyPlantConfig(
            time_step=1e-4, contact_model="point", discrete_contact_approximation="lagged",
            stiction_tolerance=1e-5)
    )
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


def load_scenario(path_or_name) -> Scenario:
    """Loads and validates a scenario from a file path or a bundled name such as ``sim_cube``."""
    path = Path(path_or_name)
    if not path.exists():
        try:
            path = diagram_path(str(path_or_name))
        except ResourceError as e:
            raise ScenarioError(str(e)) from None
    scenario = load_typed(Scenario, path, defaults=Scenario())
    if scenario.object.shape.endswith(".sdf"):
        scenario.object.shape = str((path.parent / scenario.object.shape).resolve())
    validate(scenario, where=str(path))
    return scenario


def load_typed(schema, path: Path, defaults=None):
    """``yaml_load_typed`` of the file, its errors as one-line ScenarioErrors naming the file and,
    for a value of the wrong type or shape, the dotted name of the field."""
    try:
        return yaml_load_typed(schema=schema, filename=str(path), defaults=defaults)
    except RuntimeError as e:
        raise ScenarioError(f"{path}: {_first_line(e)}") from None
    except (AssertionError, TypeError, ValueError) as e:  # Drake's YAML reader on a wrong shape
        field = _bad_field(schema, yaml_load(filename=str(path), private=True))
        raise ScenarioError(f"{path}: {field + ': ' if field else ''}a value has the wrong type "
                            f"or shape ({e})") from None


def _bad_field(schema, data, prefix: str = "") -> str | None:
    """The dotted name of the first field in the YAML mapping ``data`` that ``schema`` cannot
    load, descending into nested dataclasses."""
    if not isinstance(data, dict):
        return None
    hints = typing.get_type_hints(schema)
    for key, value in data.items():
        try:
            yaml_load_typed(schema=schema, data=yaml_dump({key: value}),
                            allow_schema_with_no_yaml=True)
        except (AssertionError, TypeError, ValueError):
            hint = hints.get(key)
            inner = [t for t in (hint, *typing.get_args(hint)) if dc.is_dataclass(t)]
            deeper = _bad_field(inner[0], value, f"{prefix}{key}.") if inner else None
            return deeper or f"{prefix}{key}"
        except RuntimeError:
            continue
    return None


def validate(scenario: Scenario, where: str = "scenario") -> None:
    """Raises ScenarioError naming the first field whose value cannot be simulated."""

    def check(ok: bool, field: str, message: str) -> None:
        if not ok:
            raise ScenarioError(f"{where}: {field}: {message}")

    try:
        hand = scenario_hand(scenario)
    except HandError as e:
        raise ScenarioError(f"{where}: {e}") from None
    n = hand.joints_per_finger
    c = scenario.controller
    check(_finite_positive(c.f_d), "controller.f_d", f"must be a positive force in N, got {c.f_d}")
    check(len(c.K_v) == n, "controller.K_v",
          f"needs {n} per-joint gains for hand {hand.name}, got {len(c.K_v)}")
    check(all(math.isfinite(k) and k >= 0 for k in c.K_v), "controller.K_v",
          f"damping gains must be >= 0, got {c.K_v}")
    check(_finite_positive(c.r), "controller.r", f"must be a positive radius in m, got {c.r}")
    check(math.isfinite(c.control_period) and c.control_period >= 0, "controller.control_period",
          f"must be >= 0 s (0: continuous time), got {c.control_period}")
    check(len(c.frame_error_deg) == 2 and all(abs(e) < 90 for e in c.frame_error_deg),
          "controller.frame_error_deg", f"needs 2 angles within +-90 deg, got {c.frame_error_deg}")
    check(len(c.frame_noise_deg) == 4 and all(0 <= e < 90 for e in c.frame_noise_deg),
          "controller.frame_noise_deg",
          f"needs 4 standard deviations in [0, 90) deg, got {c.frame_noise_deg}")
    check(_finite_positive(c.frame_noise_period), "controller.frame_noise_period",
          f"must be > 0 s, got {c.frame_noise_period}")
    shape = scenario.object.shape
    check(shape in OBJECT_SHAPES or (shape.endswith(".sdf") and Path(shape).is_file()),
          "object.shape", f"unknown shape '{shape}' (choose from {', '.join(OBJECT_SHAPES)}, or "
                          f"give the path of an existing .sdf file)")
    for field, values in (("object.position", scenario.object.position),
                          ("object.rpy_deg", scenario.object.rpy_deg),
                          ("initial.tip1", scenario.initial.tip1),
                          ("initial.tip2", scenario.initial.tip2),
                          ("initial.q", scenario.initial.q or [])):
        check(all(math.isfinite(x) for x in values), field, f"non-finite value in {values}")
    check(len(scenario.object.position) == 3, "object.position", "needs 3 numbers")
    check(len(scenario.object.rpy_deg) == 3, "object.rpy_deg", "needs 3 numbers")
    p = scenario.plant
    check(_finite_positive(p.time_step), "plant.time_step", "must be > 0 (a discrete plant)")
    check(p.discrete_contact_approximation in STATION_CONTACT_APPROXIMATIONS,
          "plant.discrete_contact_approximation",
          f"'{p.discrete_contact_approximation}' (choose from "
          f"{', '.join(STATION_CONTACT_APPROXIMATIONS)})")
    k = scenario.contact
    check(_finite_positive(k.point_stiffness), "contact.point_stiffness", "must be > 0 N/m")
    check(_finite_positive(k.tip_modulus), "contact.tip_modulus", "must be > 0 Pa")
    check(math.isfinite(k.dissipation) and k.dissipation >= 0, "contact.dissipation",
          f"damping must be >= 0, got {k.dissipation}")
    check(math.isfinite(k.relaxation_time) and k.relaxation_time >= 0, "contact.relaxation_time",
          f"must be >= 0, got {k.relaxation_time}")
    check(math.isfinite(k.friction) and k.friction >= 0, "contact.friction", "must be >= 0")
    check(_finite_positive(k.resolution_hint), "contact.resolution_hint", "must be > 0 m")
    check(math.isfinite(k.spin_friction) and k.spin_friction >= 0, "contact.spin_friction",
          f"damping must be >= 0, got {k.spin_friction}")
    i = scenario.initial
    check(len(i.tip1) == 3 and len(i.tip2) == 3, "initial.tip1/tip2", "need 3 numbers each")
    check(i.q is None or len(i.q) == hand.num_joints, "initial.q",
          f"needs {hand.num_joints} joint angles for hand {hand.name} (finger 1 first)")
    check(math.isfinite(i.penetration) and i.penetration >= 0, "initial.penetration",
          f"must be >= 0 m, got {i.penetration}")
    check(i.tip_jitter >= 0 and i.object_jitter_deg >= 0, "initial.tip_jitter/object_jitter_deg",
          "must be >= 0")
    check(_finite_positive(scenario.duration), "duration", "must be > 0 s")
    check(scenario.contact_frames in CONTACT_FRAME_SOURCES, "contact_frames",
          f"'{scenario.contact_frames}' (choose from {', '.join(CONTACT_FRAME_SOURCES)})")
    t = scenario.tactile
    check(_finite_positive(t.camera_period) and _finite_positive(t.estimator_period),
          "tactile.camera_period/estimator_period", "must be > 0 s")
    check(len(t.weights) in (0, 2), "tactile.weights",
          f"needs two files (finger 1, finger 2) or none, got {t.weights}")
    g = scenario.phases
    if g is not None:
        check(len(g.closing_q) == hand.num_joints and all(math.isfinite(x) for x in g.closing_q),
              "phases.closing_q", f"needs {hand.num_joints} finite joint angles for hand "
                                  f"{hand.name} (finger 1 first), got {g.closing_q}")
        check(i.q is not None, "initial.q", "a scenario with phases starts open at initial.q")
        check(c.control_period > 0, "controller.control_period",
              "phases need a discrete controller (> 0 s) whose rolling angles can be reset")
        for field in ("contact_debounce", "contact_loss_timeout"):
            value = getattr(g, field)
            check(math.isfinite(value) and value >= 0, f"phases.{field}", f"must be >= 0 s, got {value}")
        for field in ("closing_timeout", "closing_speed", "position_kp"):
            check(_finite_positive(getattr(g, field)), f"phases.{field}",
                  f"must be > 0, got {getattr(g, field)}")
        check(math.isfinite(g.position_kd) and g.position_kd >= 0, "phases.position_kd",
              f"must be >= 0, got {g.position_kd}")
    o = scenario.object
    check(o.mass is None or _finite_positive(o.mass), "object.mass", f"must be > 0 kg, got {o.mass}")
    for field in ("point_stiffness", "hydroelastic_modulus"):
        value = getattr(o, field)
        check(value is None or _finite_positive(value), f"object.{field}",
              f"must be > 0, got {value}")
    check(o.dissipation is None or (math.isfinite(o.dissipation) and o.dissipation >= 0),
          "object.dissipation", f"damping must be >= 0, got {o.dissipation}")
    if scenario.perturbation is not None:
        _validate_perturbation(scenario.perturbation, check)


def _validate_perturbation(u: PerturbationConfig, check) -> None:
    check(_finite_positive(u.recovery_timeout), "perturbation.recovery_timeout",
          f"must be > 0 s, got {u.recovery_timeout}")
    end = 0.0
    for k, pulse in enumerate(u.pulses):
        field = f"perturbation.pulses[{k}]"
        check(math.isfinite(pulse.start) and pulse.start >= end, f"{field}.start",
              f"must be >= {end:g} s (pulses in time order, after the previous one's end), got "
              f"{pulse.start}")
        check(_finite_positive(pulse.duration), f"{field}.duration",
              f"must be > 0 s, got {pulse.duration}")
        check(math.isfinite(pulse.magnitude) and pulse.magnitude >= 0, f"{field}.magnitude",
              f"must be >= 0 N, got {pulse.magnitude}")
        check(len(pulse.direction) == 3 and all(math.isfinite(x) for x in pulse.direction)
              and any(pulse.direction), f"{field}.direction",
              f"needs 3 finite numbers, not all zero, got {pulse.direction}")
        check(pulse.finger in (1, 2), f"{field}.finger", f"must be 1 or 2, got {pulse.finger}")
        end = pulse.start + pulse.duration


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


def _finite_positive(x: float) -> bool:
    return math.isfinite(x) and x > 0


def _first_line(e: Exception) -> str:
    return str(e).strip().splitlines()[0]
