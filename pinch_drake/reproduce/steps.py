"""The steps of `pinch-drake reproduce`: each regenerates one of the paper's simulated results,
writes its figure and keeps its measured figures (JSON-ready) in ``Reproduction.results``."""

from __future__ import annotations

import copy
import dataclasses as dc
import time
from pathlib import Path
from typing import Callable

import numpy as np
import torch
from tqdm import tqdm

from pinch_drake.analysis.metrics import equilibrium_shift
from pinch_drake.analysis.equilibrium import equilibrium_series
from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.analysis.passivity import verify_passivity
from pinch_drake.analysis.perturbation import (default_perturbation, plot_perturbation,
                                               run_perturbation)
from pinch_drake.analysis.plots import plot_equilibria, plot_time_responses
from pinch_drake.output import write_atomically, write_json
from pinch_drake.reproduce.render import plot_configurations
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import SimulationError, simulate
from pinch_drake.tactile.config import DEFAULT_TEST_SEED
from pinch_drake.tactile.data import VAL_FRACTION, collect
from pinch_drake.tactile.evaluate import evaluate, plot_fig5
from pinch_drake.tactile.model import CONFIGS, NetConfig, PoseNet, load_model, to_input
from pinch_drake.tactile.pose import PoseRanges
from pinch_drake.tactile.render import RenderConfig
from pinch_drake.tactile.train import train

OBJECTS = {"cube": "sim_cube", "trapezoid": "sim_trapezoid", "sphere": "sim_sphere"}
QDOT_OBJECT = "trapezoid"  # Fig. qdot shows the trapezoid
FRAME_ERRORS_DEG = (-30.0, -15.0)  # section "Simulation of stable pinching", Fig. sysfp090err
QUICK_DURATION_S = 3.0  # simulated seconds per run with --quick
TEST_PRESSES = 1000  # held-out presses per sensor
QUICK_TRAIN_STEP_BATCH = 4  # images in the timed training step of the paper's network (--quick)
PERTURBATION_SCENARIO = "grasp_cube"  # `experiment perturbation`'s: closing, then grasping, as on the hand
# --quick: the default pushes (perturbation.DEFAULT_PULSES) earlier, with a shorter recovery window
QUICK_PULSE_STARTS_S = (2.0, 4.0)
QUICK_RECOVERY_TIMEOUT_S = 2.0
FIGURES = {
    "sys00": "sys00.png",
    "qdot": "qdot.png",
    "qdot_reference": "qdot_reference.png",
    "sysfp090err": "sysfp090err.png",
    "fig5_sensor1": "fig5_sensor1.png",
    "fig5_sensor2": "fig5_sensor2.png",
    "perturbation": "perturbation.png",
}


@dc.dataclass(frozen=True)
class Plan:
    """What a run does. The full run simulates each scenario for its own duration (30 s) and,
    with ``tactile == "retrain"``, re-collects each sensor's training presses and retrains its
    network with the recorded recipe; --quick shortens every simulation and uses the shipped
    weights. Either way the tactile test presses are rendered afresh on a held-out seed."""

    quick: bool
    tactile: str  # "retrain" | "shipped"
    duration: float | None  # simulated seconds per run; None: each scenario's own
    test_presses: int = TEST_PRESSES

    @classmethod
    def make(cls, quick: bool, tactile: str | None = None) -> "Plan":
        return cls(quick=quick, tactile=tactile or ("shipped" if quick else "retrain"),
                   duration=QUICK_DURATION_S if quick else None)


@dc.dataclass
class Step:
    name: str
    run: Callable[[], None]


def joint_speed_windows(log) -> dict:
    """The largest joint speed [rad/s] over the run's sixth tenth and over its last tenth: a grasp
    that settles drops by orders of magnitude between the two, one that drifts does not."""
    x = log.signals["finger_state"]
    speed = np.abs(x[x.shape[0] // 2:]).max(axis=0)
    end = log.t[-1]
    middle, last = (log.t >= 0.5 * end) & (log.t < 0.6 * end), log.t >= 0.9 * end
    return {"middle_s": [0.5 * end, 0.6 * end], "middle": float(speed[middle].max()),
            "end_s": [0.9 * end, end], "end": float(speed[last].max())}


def _grasp_figures(log) -> dict:
    """`simulate`'s metrics, the joint speed windows and the criteria they are judged by."""
    return {**compute_metrics(log), "joint_speed_windows": joint_speed_windows(log),
            "criteria": dc.asdict(log.scenario.convergence)}


def shallow_outliers(data, predicted: np.ndarray, worst_fraction: float = 0.01) -> dict:
    """Where the worst predictions are (the paper: outliers come from little or no contact): the
    share of the ``worst_fraction`` largest errors (each component over its range, the largest
    of the three) that lie in the shallowest quarter of the depth range, where a uniform draw puts
    a quarter, and the MAE there and below it."""
    lo, hi = (np.array(r) for r in zip(*data.ranges.to_dict().values()))
    units = np.array([1e-3, np.pi / 180, np.pi / 180])  # z_mm, roll_deg, pitch_deg -> SI
    width = (hi - lo) * units
    error = np.abs(predicted - data.poses)
    worst = np.argsort((error / width).max(axis=1))[-max(1, int(worst_fraction * len(error))):]
    z, z_quarter = data.poses[:, 0], lo[0] * units[0] + 0.25 * width[0]
    shallow = z < z_quarter
    to_report = np.array([1e3, 180 / np.pi, 180 / np.pi])
    return {"worst": int(len(worst)), "worst_shallow_fraction": float(np.mean(shallow[worst])),
            "shallow_below_mm": float(1e3 * z_quarter),
            "mae_shallow": dict(zip(("z_mm", "roll_deg", "pitch_deg"),
                                    (error[shallow].mean(axis=0) * to_report).tolist())),
            "mae_deeper": dict(zip(("z_mm", "roll_deg", "pitch_deg"),
                                   (error[~shallow].mean(axis=0) * to_report).tolist()))}


def training_step_seconds(config, batch: int, sample_images: np.ndarray) -> float:
    """Wall time of one training step (forward, backward, Adam) of a network."""
    net = PoseNet(config)
    optimizer = torch.optim.Adam(net.parameters(), lr=config.learning_rate)
    x = to_input(sample_images[:batch])
    start = time.perf_counter()
    optimizer.zero_grad()
    torch.nn.functional.mse_loss(net(x), torch.zeros(len(x), 3)).backward()
    optimizer.step()
    return time.perf_counter() - start


class Reproduction:
    """Runs the steps into ``out`` and gathers ``results`` for RESULTS.md and --json."""

    def __init__(self, out: Path, plan: Plan):
        self.out, self.plan = out, plan
        self.results: dict = {"plan": dc.asdict(plan), "grasps": {name: {} for name in OBJECTS},
                              "tactile": {}, "figures": {}}
        self._logs: dict = {}
        self._passivity: dict = {}
        self._models: dict = {}
        self._test_images: dict = {}

    def steps(self) -> list[Step]:
        steps = [Step(f"sim station: {name}", lambda name=name: self.grasp_sim(name))
                 for name in OBJECTS]
        steps += [Step("Fig. sys00 and qdot", self.draw_grasps)]
        steps += [Step(f"reference station: {name}", lambda name=name: self.grasp_reference(name))
                  for name in OBJECTS]
        steps += [Step("Fig. sysfp090err: orientation errors", self.frame_error)]
        for sensor in (1, 2):
            if self.plan.tactile == "retrain":
                steps.append(Step(f"tactile sensor {sensor}: collect and train",
                                  lambda sensor=sensor: self.tactile_train(sensor)))
            steps.append(Step(f"tactile sensor {sensor}: held-out evaluation",
                              lambda sensor=sensor: self.tactile_evaluate(sensor)))
        steps.append(Step("Table tbl:deepcnn: hyperparameters", self.deepcnn))
        steps.append(Step("Fig. perturbation: pushes on a finger", self.perturbation))
        return steps

    def run(self, progress: bool) -> None:
        """Runs every step on one torch thread, with a progress bar over the steps; records each
        step's wall time."""
        steps = self.steps()
        self.results["step_wall_time_s"] = {}
        threads = torch.get_num_threads()
        torch.set_num_threads(1)
        try:
            with tqdm(steps, unit="step", disable=not progress,
                      bar_format="{l_bar}{bar}| {n}/{total} steps [{elapsed}<{remaining}]") as bar:
                for step in bar:
                    bar.set_description(step.name)
                    start = time.perf_counter()
                    try:
                        step.run()
                    except SimulationError as e:
                        raise SimulationError(f"{step.name}: {e}") from None
                    self.results["step_wall_time_s"][step.name] = time.perf_counter() - start
        finally:
            torch.set_num_threads(threads)

    def _figure(self, key: str, draw: Callable[[str], None]) -> None:
        write_atomically(str(self.out / FIGURES[key]), draw)
        self.results["figures"][key] = FIGURES[key]

    # Fig. sys00, Fig. qdot and the appendix: the three objects on both stations.

    def grasp_sim(self, name: str) -> None:
        log = simulate(load_scenario(OBJECTS[name]), self.plan.duration, progress=False)
        self._logs[name, "sim"] = log
        self.results["grasps"][name]["sim"] = _grasp_figures(log)

    def grasp_reference(self, name: str) -> None:
        result = verify_passivity(load_scenario(OBJECTS[name]), "reference", self.plan.duration,
                                  progress=False)
        self._passivity[name] = result
        self.results["grasps"][name]["reference"] = {**_grasp_figures(result.log),
                                                     "passivity": result.report}
        if name == QDOT_OBJECT:
            self._qdot("qdot_reference", result.log)

    def _qdot(self, key: str, log) -> None:
        eq = equilibrium_series(log.signals, log.scenario.controller.f_d, log.rig.hand)
        self._figure(key, lambda tmp: plot_time_responses(log, eq, tmp))

    def draw_grasps(self) -> None:
        self._figure("sys00", lambda tmp: plot_configurations(
            [self._logs[name, "sim"] for name in OBJECTS], tmp))
        self._qdot("qdot", self._logs[QDOT_OBJECT, "sim"])

    # Fig. sysfp090err: `experiment frame-error`'s runs, its baseline shared with the above.

    def frame_error(self) -> None:
        baseline = self._passivity["trapezoid"]
        scenario = copy.deepcopy(baseline.log.scenario)
        scenario.controller.frame_error_deg = list(FRAME_ERRORS_DEG)
        with_error = verify_passivity(scenario, "reference", self.plan.duration, progress=False)
        self.results["frame_error"] = {
            "errors_deg": list(FRAME_ERRORS_DEG),
            "with_error": {**_grasp_figures(with_error.log), "passivity": with_error.report},
            "equilibrium_shift": equilibrium_shift(baseline.log, with_error.log)}
        labels = ["without error (brown in the paper)",
                  f"errors {FRAME_ERRORS_DEG[0]:g}, {FRAME_ERRORS_DEG[1]:g} deg (grey)"]
        self._figure("sysfp090err", lambda tmp: plot_equilibria(
            [baseline.log, with_error.log], labels, tmp))

    # Fig. fig5, Table tbl:performance, Table tbl:deepcnn: the tactile pose networks.

    def tactile_train(self, sensor: int) -> None:
        """Re-collects the sensor's training presses and retrains its network exactly as the
        shipped one was made (its JSON: data recipe, tuned network, seed), on one thread."""

        recipe = load_model(sensor).info
        made = recipe["data"]
        data = collect(sensor, made["samples"], made["seed"], PoseRanges.from_dict(made["ranges"]),
                       RenderConfig(**made["render"]))
        config = NetConfig(**recipe["net"])
        model, history = train(data, config, recipe["seed"])  # on one thread: Reproduction.run
        model.info = {"command": "pinch-drake reproduce (retrained as the shipped network: "
                                 f"{recipe['command']})",
                      "seed": recipe["seed"], "net": dc.asdict(config), "data": data.config,
                      "threads": 1, "train_time_s": history.wall_time_s,
                      "epochs": len(history.val_loss), "best_epoch": history.best_epoch,
                      "stopped": history.stopped,
                      "history": {"train_loss": history.train_loss, "val_loss": history.val_loss},
                      "ssim_threshold": model.ssim_threshold}
        folder = self.out / "tactile"
        folder.mkdir(exist_ok=True)
        write_atomically(str(folder / f"sensor{sensor}.pt"), model.save)
        write_json(str(folder / f"sensor{sensor}.json"), model.info)
        self._models[sensor] = model

    def tactile_evaluate(self, sensor: int) -> None:
        shipped = load_model(sensor)
        model = self._models.get(sensor, shipped)
        test = collect(sensor, self.plan.test_presses, DEFAULT_TEST_SEED, model.ranges,
                       RenderConfig(**model.info["data"]["render"]))
        figures, predicted = evaluate(model, test)
        info = model.info
        entry = {"weights": "retrained in this run" if model is not shipped else
                 "shipped (models/tactile)", **figures,
                 "outliers": shallow_outliers(test, predicted),
                 "training": {key: info[key] for key in ("train_time_s", "epochs", "best_epoch",
                                                         "stopped", "threads", "seed")},
                 "best_val_loss": float(min(info["history"]["val_loss"])),
                 "train_presses": info["data"]["samples"], "net": info["net"]}
        if model is not shipped:
            entry["shipped_mae"] = evaluate(shipped, test)[0]["mae"]
        self.results["tactile"][f"sensor{sensor}"] = entry
        self._test_images[sensor] = test.images
        self._figure(f"fig5_sensor{sensor}",
                     lambda tmp: plot_fig5(tmp, test, predicted, info["history"]))

    def deepcnn(self) -> None:
        """The hyperparameters used beside the paper's, and what one training step of each costs
        here: the reason ours is smaller."""
        ours = NetConfig(**self.results["tactile"]["sensor1"]["net"])
        paper = CONFIGS["paper"]
        images = self._test_images[1]
        paper_batch = QUICK_TRAIN_STEP_BATCH if self.plan.quick else paper.batch_size
        step = {"paper_batch": paper_batch,
                "paper_s": training_step_seconds(paper, paper_batch, images),
                "ours_batch": ours.batch_size,
                "ours_s": training_step_seconds(ours, ours.batch_size, images)}
        self.results["deepcnn"] = {
            "paper": dc.asdict(paper),
            "ours": {f"sensor{s}": self.results["tactile"][f"sensor{s}"]["net"] for s in (1, 2)},
            "training_step": step,
            "train_images": int(round(self.results["tactile"]["sensor1"]["train_presses"]
                                      * (1 - VAL_FRACTION)))}

    # Fig. perturbation: `experiment perturbation`'s run.

    def perturbation(self) -> None:
        config = default_perturbation()
        if self.plan.quick:
            config = dc.replace(config, recovery_timeout=QUICK_RECOVERY_TIMEOUT_S, pulses=[
                dc.replace(pulse, start=start)
                for pulse, start in zip(config.pulses, QUICK_PULSE_STARTS_S)])
        result = run_perturbation(load_scenario(PERTURBATION_SCENARIO), config, progress=False)
        self.results["perturbation"] = result.report
        self._figure("perturbation", lambda tmp: plot_perturbation(result, tmp))
