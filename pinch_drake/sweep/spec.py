"""The sweep spec: a typed YAML file (loaded like scenario files, so a misspelt key is an error
naming it) that expands into runs, each a complete scenario with a stable id.

A run is the base scenario with one value of each factor, for ``duration`` simulated seconds:
the grid's lists are crossed in full, and each grid point is repeated for ``monte_carlo.samples``
seeds. Sample k has the scenario seed ``monte_carlo.seed + k`` at every grid point, so the grid's
points are compared on the same jittered starts, polytopes and noise draws.

No ``from __future__ import annotations`` here: yaml_load_typed reads the field types.
"""

import copy
import dataclasses as dc
import hashlib
import itertools
import json
import math
import typing
from pathlib import Path

import numpy as np
from pydrake.common.yaml import yaml_dump_typed

from pinch_drake.hand import scenario_hand
from pinch_drake.scenario import (OBJECT_SHAPES, ConvergenceCriteria, Scenario, ScenarioError,
                                  load_scenario, load_typed, validate)

FACTORS = ("object", "f_d", "K_v", "friction", "frame_error_deg", "tactile_noise")
NUMERIC_FACTORS = FACTORS[1:]
POLYTOPE = "polytope"

# Held-out MAE [deg] of the wide-range pose networks that the closed-loop tactile scenarios use
# (benchmarks/results/tactile_evaluate_sensor<i>_wide.json, [roll_1, pitch_1, roll_2, pitch_2];
# tests/test_sweep.py checks that they agree with those files).
WIDE_NETWORK_MAE_DEG = [0.47957, 1.50329, 0.51026, 1.57754]
# For a zero-mean Gaussian error, E|x| = sigma sqrt(2 / pi).
SIGMA_PER_MAE = math.sqrt(math.pi / 2.0)
FACTOR_RANGES = {  # factor: (what is allowed, the test)
    "f_d": ("must be > 0 N", lambda v: v > 0),
    "K_v": ("must be >= 0", lambda v: v >= 0),
    "friction": ("must be >= 0", lambda v: v >= 0),
    "frame_error_deg": ("a magnitude in [0, 90) deg", lambda v: 0 <= v < 90),
    "tactile_noise": ("a multiple of the measured error, >= 0", lambda v: v >= 0),
}


@dc.dataclass
class Grid:
    """Factor values crossed in full; an empty list keeps the base scenario's value.

    ``object``: shapes (``scenario.OBJECT_SHAPES``; ``polytope``: a random convex polytope per
    sample, drawn from the sample's seed; ``polytope:<seed>``: one fixed polytope; or an .sdf
    path relative to the spec). ``f_d`` [N]. ``K_v`` [N m s/rad], one gain for every joint.
    ``friction``: the contacts' Coulomb coefficient. ``frame_error_deg`` [deg]: both measured
    contact frames turned by -e about their t_y (``controller.frame_error_deg``, the sense of
    sim_trapezoid_frame_error). ``tactile_noise``: random tilts of the measured frames whose
    standard deviations are this multiple of the tactile estimator's measured error
    (``SweepSpec.tactile_mae_deg``; ``controller.frame_noise_deg``).
    """

    object: typing.List[str] = dc.field(default_factory=list)
    f_d: typing.List[float] = dc.field(default_factory=list)
    K_v: typing.List[float] = dc.field(default_factory=list)
    friction: typing.List[float] = dc.field(default_factory=list)
    frame_error_deg: typing.List[float] = dc.field(default_factory=list)
    tactile_noise: typing.List[float] = dc.field(default_factory=list)


@dc.dataclass
class MonteCarlo:
    """``samples`` random draws per grid point, sample k seeded by ``seed + k``.

    Each draw jitters the initial grasp (``initial.tip_jitter`` [m] per axis and
    ``initial.object_jitter_deg``, see scenario.perturbed) and draws every factor given a range
    [lo, hi] here uniformly (a factor is either in the grid or here, not both).
    """

    samples: int = 1
    seed: int = 0
    tip_jitter: float = 0.0
    object_jitter_deg: float = 0.0
    f_d: typing.Optional[list[float]] = None
    K_v: typing.Optional[list[float]] = None
    friction: typing.Optional[list[float]] = None
    frame_error_deg: typing.Optional[list[float]] = None
    tactile_noise: typing.Optional[list[float]] = None


@dc.dataclass
class PolytopeConfig:
    """Random convex polytopes (sweep/polytope.py): the hull of ``vertices`` points at distances
    in [``min_radius_ratio``, 1] x ``radius`` [m] from the centre in uniformly random directions;
    uniform density, ``mass`` [kg] (the paper's objects' 2.1 g).

    The default size is about the paper's 48 mm objects'. Smaller ones have less inertia, and the
    sim station's spin friction (K_s applied explicitly at 1 kHz) then grows unstable: at a 1 ms
    plant step a 24 mm polytope (least principal inertia ~2e-7 kg m^2) diverged within 0.1 s.
    """

    vertices: int = 16
    radius: float = 0.032
    min_radius_ratio: float = 0.85
    mass: float = 0.0021


@dc.dataclass
class SweepSpec:
    """A sweep: ``base`` scenario (a bundled name or a path relative to the spec), run for
    ``duration`` [s] on the sim station, with the plant stepping at ``plant_time_step`` [s]
    (default: the base's) and judged by ``convergence`` (default: the base's criteria).

    ``tactile_mae_deg`` [deg; roll_1, pitch_1, roll_2, pitch_2] is the tactile estimator's
    measured mean absolute error that ``tactile_noise`` multiplies: tilts about t_x (roll) and
    t_y (pitch) with standard deviation sqrt(pi/2) MAE, redrawn every estimator period.
    """

    base: str = "sim_cube"
    duration: float = 5.0
    plant_time_step: typing.Optional[float] = None
    convergence: typing.Optional[ConvergenceCriteria] = None
    grid: Grid = dc.field(default_factory=Grid)
    monte_carlo: MonteCarlo = dc.field(default_factory=MonteCarlo)
    polytope: PolytopeConfig = dc.field(default_factory=PolytopeConfig)
    tactile_mae_deg: typing.List[float] = dc.field(
        default_factory=lambda: list(WIDE_NETWORK_MAE_DEG))


@dc.dataclass(frozen=True)
class RunTask:
    """One run as plain data (picklable for a process pool or a Dask cluster): the complete
    scenario as YAML, its object named by its label (a generated polytope is written by the
    worker into ``objects_dir``)."""

    run_id: str
    params: dict
    scenario_yaml: str
    polytope: dict
    objects_dir: str


def load_spec(path) -> tuple[SweepSpec, Scenario]:
    """The validated spec and its base scenario; ScenarioError naming the file and field."""
    path = Path(path)
    if not path.is_file():
        raise ScenarioError(f"{path}: sweep spec not found")
    spec = load_typed(SweepSpec, path, defaults=SweepSpec())
    where = str(path)
    base_path = path.parent / spec.base
    try:
        base = load_scenario(base_path if base_path.suffix == ".yaml" else spec.base)
    except ScenarioError as e:
        raise ScenarioError(f"{where}: base: {e}") from None
    spec.grid.object = [_object_label(o, path.parent) for o in spec.grid.object]
    _validate(spec, base, where)
    return spec, base


def _object_label(name: str, folder: Path) -> str:
    return str((folder / name).resolve()) if name.endswith(".sdf") else name


def _validate(spec: SweepSpec, base: Scenario, where: str) -> None:
    def check(ok: bool, field: str, message: str) -> None:
        if not ok:
            raise ScenarioError(f"{where}: {field}: {message}")

    def finite(x) -> bool:
        return isinstance(x, (int, float)) and math.isfinite(x)

    check(finite(spec.duration) and spec.duration > 0, "duration", "must be > 0 s")
    check(spec.plant_time_step is None or (finite(spec.plant_time_step)
                                           and spec.plant_time_step > 0),
          "plant_time_step", f"must be > 0 s, got {spec.plant_time_step}")
    for name in spec.grid.object:
        shape_ok = (name in OBJECT_SHAPES or name == POLYTOPE or polytope_seed(name)
                    is not None or (name.endswith(".sdf") and Path(name).is_file()))
        check(shape_ok, "grid.object",
              f"unknown object '{name}' (choose from {', '.join(OBJECT_SHAPES)}, {POLYTOPE}, "
              f"{POLYTOPE}:<seed>, or the path of an existing .sdf file)")
    for factor, (allowed, ok) in FACTOR_RANGES.items():
        values = getattr(spec.grid, factor)
        for v in values:
            check(finite(v) and ok(v), f"grid.{factor}", f"{v} is out of range ({allowed})")
        span = getattr(spec.monte_carlo, factor)
        if span is None:
            continue
        check(not values, f"monte_carlo.{factor}", f"also in grid.{factor}; give one of them")
        check(len(span) == 2 and all(finite(v) for v in span) and span[0] <= span[1],
              f"monte_carlo.{factor}", f"needs a range [lo, hi] with lo <= hi, got {span}")
        check(ok(span[0]) and ok(span[1]), f"monte_carlo.{factor}",
              f"range {span} is out of range ({allowed})")
    m = spec.monte_carlo
    check(isinstance(m.samples, int) and m.samples >= 1, "monte_carlo.samples", "must be >= 1")
    check(m.seed >= 0, "monte_carlo.seed", "must be >= 0")
    check(finite(m.tip_jitter) and m.tip_jitter >= 0, "monte_carlo.tip_jitter", "must be >= 0 m")
    check(finite(m.object_jitter_deg) and m.object_jitter_deg >= 0,
          "monte_carlo.object_jitter_deg", "must be >= 0 deg")
    p = spec.polytope
    check(p.vertices >= 4, "polytope.vertices", f"needs at least 4, got {p.vertices}")
    check(finite(p.radius) and p.radius > 0, "polytope.radius", "must be > 0 m")
    check(finite(p.min_radius_ratio) and 0 < p.min_radius_ratio <= 1,
          "polytope.min_radius_ratio", "must be in (0, 1]")
    check(finite(p.mass) and p.mass > 0, "polytope.mass", "must be > 0 kg")
    check(len(spec.tactile_mae_deg) == 4 and all(finite(v) and v >= 0
                                                  for v in spec.tactile_mae_deg),
          "tactile_mae_deg", f"needs 4 angles >= 0 deg, got {spec.tactile_mae_deg}")


def polytope_seed(shape: str) -> int | None:
    """N for the object label ``polytope:N`` (a generated polytope), else None."""
    prefix, _, seed = shape.partition(":")
    return int(seed) if prefix == POLYTOPE and seed.isdigit() else None


def run_count(spec: SweepSpec) -> int:
    """How many runs ``expand`` makes: the grid's points times the Monte Carlo samples."""
    return math.prod(len(getattr(spec.grid, f) or [None]) for f in FACTORS) * \
        spec.monte_carlo.samples


def expand(spec: SweepSpec, base: Scenario, objects_dir: Path,
           where: str = "sweep") -> list[RunTask]:
    """Every run of the spec, in order: grid points (factors crossed in FACTORS order) x samples.

    Each run's scenario is validated; the run id is a hash of its complete scenario (and of the
    polytope settings when the object is a generated polytope), so it changes exactly when
    something that changes the run does.
    """
    grid = {f: getattr(spec.grid, f) or [None] for f in FACTORS}
    tasks = []
    for values in itertools.product(*grid.values()):
        point = dict(zip(FACTORS, values))
        for k in range(spec.monte_carlo.samples):
            seed = spec.monte_carlo.seed + k
            params = {**_draws(spec, seed), **{f: v for f, v in point.items() if v is not None}}
            scenario = _run_scenario(spec, base, params, seed)
            generated = polytope_seed(scenario.object.shape) is not None
            checked = copy.deepcopy(scenario)
            if generated:  # its files are written by whoever runs it
                checked.object.shape = "cube"
            try:
                validate(checked, where=f"{where}: run")
            except ScenarioError as e:
                raise ScenarioError(f"{e} (parameters {params})") from None
            text = yaml_dump_typed(scenario)
            polytope = dc.asdict(spec.polytope) if generated else {}
            run_id = hashlib.sha256(json.dumps({"scenario": text, "polytope": polytope},
                                               sort_keys=True).encode()).hexdigest()[:16]
            params = {"object": params.get("object") or base.object.shape,
                      **{f: params[f] for f in NUMERIC_FACTORS if f in params},
                      "sample": k, "seed": seed}
            if generated:
                params["polytope_seed"] = polytope_seed(scenario.object.shape)
            tasks.append(RunTask(run_id, params, text, polytope, str(objects_dir)))
    return tasks


def _draws(spec: SweepSpec, seed: int) -> dict:
    """The Monte Carlo factors of sample ``seed``: uniform in their ranges, FACTORS order."""
    rng = np.random.default_rng([seed, 1])  # scenario.perturbed draws from default_rng(seed)
    out = {}
    for factor in NUMERIC_FACTORS:
        span = getattr(spec.monte_carlo, factor)
        if span is not None:
            out[factor] = float(rng.uniform(span[0], span[1]))
    return out


def _run_scenario(spec: SweepSpec, base: Scenario, params: dict, seed: int) -> Scenario:
    """The base scenario with the run's factor values; a generated polytope's object.shape is its
    label ``polytope:<seed>``."""
    s = copy.deepcopy(base)
    s.name = f"{base.name}_sweep"
    s.duration, s.seed = spec.duration, seed
    if spec.plant_time_step is not None:
        s.plant.time_step = spec.plant_time_step
    if spec.convergence is not None:
        s.convergence = spec.convergence
    s.initial.tip_jitter = spec.monte_carlo.tip_jitter
    s.initial.object_jitter_deg = spec.monte_carlo.object_jitter_deg
    shape = params.get("object") or base.object.shape
    s.object.shape = f"{POLYTOPE}:{seed}" if shape == POLYTOPE else shape
    c = s.controller
    if "f_d" in params:
        c.f_d = params["f_d"]
    if "K_v" in params:
        c.K_v = [params["K_v"]] * scenario_hand(s).joints_per_finger
    if "friction" in params:
        s.contact.friction = params["friction"]
    if "frame_error_deg" in params:
        c.frame_error_deg = [-params["frame_error_deg"]] * 2
    if "tactile_noise" in params:
        c.frame_noise_deg = [params["tactile_noise"] * SIGMA_PER_MAE * mae
                             for mae in spec.tactile_mae_deg]
        c.frame_noise_period = s.tactile.estimator_period
    return s
