"""Held-out evaluation of a pose model: Table tbl:performance's MAE, Fig. fig5's scatter, the
e_SSIM contact threshold's error rate, and the per-frame latency of processing + inference."""

from __future__ import annotations

import math
import time

import numpy as np
import torch

from pinch_drake.tactile.contact import e_ssim, error_rate
from pinch_drake.tactile.data import TactileData
from pinch_drake.tactile.model import PoseModel
from pinch_drake.tactile.process import process_frame
from pinch_drake.tactile.render import RenderConfig, TacTipRenderer

LATENCY_FRAMES = 200


def frame_latency_ms(model: PoseModel, frames: list[np.ndarray], repeats: int = 1) -> dict:
    """Median and p99 [ms] of process_frame + predict per camera frame, on one CPU thread."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    try:
        model.predict(process_frame(frames[0]))  # warm-up: first call allocates
        times = []
        for _ in range(repeats):
            for frame in frames:
                start = time.perf_counter()
                model.predict(process_frame(frame))
                times.append(time.perf_counter() - start)
    finally:
        torch.set_num_threads(threads)
    t = 1e3 * np.asarray(times)
    return {"median": float(np.median(t)), "p99": float(np.percentile(t, 99))}


def evaluate(model: PoseModel, data: TactileData) -> tuple[dict, np.ndarray]:
    """The JSON figures and the predictions (N, 3) on ``data``."""
    if data.sensor != model.sensor:
        raise ValueError(f"test data are from sensor {data.sensor}, the model is sensor "
                         f"{model.sensor}'s")
    predicted = np.concatenate([model.predict(data.images[k:k + 256])
                                for k in range(0, len(data.images), 256)])
    mae = np.abs(predicted - data.poses).mean(axis=0)
    if data.config.get("render") is not None:
        renderer = TacTipRenderer(data.sensor, RenderConfig(**data.config["render"]))
        rng = np.random.default_rng([data.config["seed"], data.sensor, 1])
        frames = [renderer.render(*pose, rng) for pose in data.poses[:LATENCY_FRAMES]]
    else:  # imported frames (real.py): only their processed images are kept
        frames = list(data.images[:LATENCY_FRAMES])
    e_contact = np.array([e_ssim(image, model.reference) for image in data.images])
    e_free = np.array([e_ssim(image, model.reference) for image in data.free_images])
    figures = {
        "sensor": data.sensor,
        "n_test": int(len(data.poses)),
        "mae": {"z_mm": float(mae[0] * 1e3), "roll_deg": math.degrees(mae[1]),
                "pitch_deg": math.degrees(mae[2])},
        "latency_ms": frame_latency_ms(model, frames),
        "test_seed": data.config["seed"],
        "ranges": data.config["ranges"],
        "contact": {"e_ssim_threshold": model.ssim_threshold,
                    "error_rate": error_rate(e_contact, e_free, model.ssim_threshold),
                    "n_contact": int(len(e_contact)), "n_free": int(len(e_free)),
                    "e_ssim_free_max": float(e_free.max()),
                    "e_ssim_contact_min": float(e_contact.min())},
    }
    return figures, predicted


def table(figures: dict) -> str:
    """Table tbl:performance's layout for one sensor."""
    r, m = figures["ranges"], figures["mae"]
    width = {k: r[k][1] - r[k][0] for k in r}
    s = figures["sensor"]
    rows = [f"Pose component   Sensor {s} MAE   range",
            f"vertical z       {m['z_mm']:8.3f} mm   {width['z_mm']:.1f} mm",
            f"roll phi         {m['roll_deg']:8.3f} deg  {width['roll_deg']:.0f} deg",
            f"pitch theta      {m['pitch_deg']:8.3f} deg  {width['pitch_deg']:.0f} deg"]
    c, lat = figures["contact"], figures["latency_ms"]
    rows += [f"({figures['n_test']} held-out presses, seed {figures['test_seed']}; "
             f"latency {lat['median']:.2f} ms median, {lat['p99']:.2f} ms p99 on one thread; "
             f"e_SSIM threshold {c['e_ssim_threshold']:.4f}, contact error rate "
             f"{100 * c['error_rate']:.2f} % over {c['n_contact']} presses + {c['n_free']} "
             f"no-contact frames)"]
    return "\n".join(rows)


def plot_loss(ax, history: dict) -> None:
    epochs = np.arange(1, len(history["train_loss"]) + 1)
    ax.semilogy(epochs, history["train_loss"], label="training")
    ax.semilogy(epochs, history["val_loss"], label="validation")
    ax.set_xlabel("epoch")
    ax.set_ylabel("MSE (scaled pose)")
    ax.legend()


def plot_fig5(path: str, data: TactileData, predicted: np.ndarray, history: dict | None) -> None:
    """Loss curves (when the model carries them) and prediction vs truth coloured by z."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    panels = 4 if history else 3
    fig, axes = plt.subplots(1, panels, figsize=(4 * panels, 3.8), constrained_layout=True)
    if history:
        plot_loss(axes[0], history)
        axes = axes[1:]
    units = [(1e3, "z [mm]"), (180 / math.pi, "roll [deg]"), (180 / math.pi, "pitch [deg]")]
    z_mm = data.poses[:, 0] * 1e3
    for k, (ax, (gain, label)) in enumerate(zip(axes, units)):
        truth, pred = gain * data.poses[:, k], gain * predicted[:, k]
        points = ax.scatter(truth, pred, c=z_mm, s=4, cmap="viridis")
        lo, hi = truth.min(), truth.max()
        ax.plot([lo, hi], [lo, hi], "k--", lw=0.8)
        ax.set_xlabel(f"true {label}")
        ax.set_ylabel(f"predicted {label}")
    fig.colorbar(points, ax=axes[-1], label="z [mm]")
    fig.suptitle(f"tactile sensor {data.sensor}: held-out presses (seed {data.config['seed']})")
    fig.savefig(path, dpi=110)
    plt.close(fig)
