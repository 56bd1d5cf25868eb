"""What the gel renderer's frames tell about the pose: the marker displacement field's
sensitivity to z, roll and pitch (image px per mm and per degree, mean over markers, central
differences at poses drawn from the paper's ranges) for the gel and the kinematic model, and
how the shipped networks (trained on the kinematic model) do on gel frames, and a 5-nearest-
neighbour pixel lookup's MAE on each model's frames.

    python benchmarks/bench_tactile_gel.py [--sensor 1] [--poses 40] [--frames 200]
        [--knn-train 2000] [--json FILE]
"""

from __future__ import annotations

import argparse
import math
import os
import sys
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from pinch_drake.output import write_json  # noqa: E402
from pinch_drake.tactile.pose import PoseRanges  # noqa: E402
from pinch_drake.tactile.render import KINEMATIC, RenderConfig, TacTipRenderer  # noqa: E402

STEPS = (0.05e-3, math.radians(0.5), math.radians(0.5))  # central-difference steps
UNITS = (1e3, math.degrees(1.0), math.degrees(1.0))  # per mm, per deg


def sensitivity(renderer: TacTipRenderer, poses: np.ndarray) -> dict:
    """Mean over poses and markers of |d pixel / d component| [px/mm, px/deg], and the
    fraction of that motion carried by the 20 % of markers that move most (1 / 0.2 = uniform
    zoom-like spread gives 0.2)."""
    out = {}
    for i, name in enumerate(("z", "roll", "pitch")):
        grads, top = [], []
        for pose in poses:
            hi, lo = pose.copy(), pose.copy()
            hi[i] += STEPS[i]
            lo[i] -= STEPS[i]
            d = np.linalg.norm(renderer.marker_pixels(*hi)[0] - renderer.marker_pixels(*lo)[0],
                               axis=1) / (2 * STEPS[i] * UNITS[i])
            grads.append(d.mean())
            k = max(1, len(d) // 5)
            top.append(np.sort(d)[-k:].sum() / max(d.sum(), 1e-12))
        out[name] = {"px_per_unit": float(np.mean(grads)), "top20_share": float(np.mean(top))}
    return out


def shipped_on_gel(sensor: int, frames: int, seed: int) -> dict:
    """MAE of sensor ``sensor``'s shipped network on its own renderer's frames and on the gel
    renderer's, same poses (held-out seed), and the fraction of gel frames in range."""
    import torch

    from pinch_drake.tactile.model import load_model
    from pinch_drake.tactile.process import process_frame

    torch.set_num_threads(1)
    model = load_model(sensor)
    own = TacTipRenderer(sensor, RenderConfig(**model.info["data"]["render"]))
    gel = TacTipRenderer(sensor)
    rng = np.random.default_rng([seed, sensor])
    poses = model.ranges.sample(rng, frames)
    result = {}
    for name, renderer in (("kinematic", own), ("gel", gel)):
        predicted = np.array([model.predict(process_frame(renderer.render(*p, rng)))
                              for p in poses])
        error = np.abs(predicted - poses)
        result[name] = {"mae": {"z_mm": float(error[:, 0].mean() * 1e3),
                                "roll_deg": float(np.degrees(error[:, 1].mean())),
                                "pitch_deg": float(np.degrees(error[:, 2].mean()))},
                        "in_range": float(np.mean([model.ranges.contains(p, 0.1)
                                                   for p in predicted]))}
    return result


def knn_baseline(sensor: int, train: int, test: int, seed: int) -> dict:
    """MAE of a 5-nearest-neighbour lookup on processed pixels (mean of the neighbours' poses)
    against ``train`` presses, on ``test`` held-out presses, per renderer: how much of the
    task a lookup table solves (issue 13's criterion: a network must beat it by 3 x)."""
    from pinch_drake.tactile.data import collect

    out = {}
    for name, config in (("gel", RenderConfig()), ("kinematic", RenderConfig(**KINEMATIC))):
        known = collect(sensor, train, seed, PoseRanges(), config)
        query = collect(sensor, test, seed + 1, PoseRanges(), config)
        A = known.images.reshape(train, -1).astype(np.float32)
        B = query.images.reshape(test, -1).astype(np.float32)
        d2 = (B * B).sum(1)[:, None] - 2 * B @ A.T + (A * A).sum(1)[None, :]
        nearest = np.argsort(d2, axis=1)[:, :5]
        error = np.abs(known.poses[nearest].mean(axis=1) - query.poses)
        out[name] = {"z_mm": float(error[:, 0].mean() * 1e3),
                     "roll_deg": float(np.degrees(error[:, 1].mean())),
                     "pitch_deg": float(np.degrees(error[:, 2].mean()))}
    return out


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", type=int, default=1, choices=(1, 2))
    parser.add_argument("--poses", type=int, default=40)
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--seed", type=int, default=424242)
    parser.add_argument("--knn-train", type=int, default=2000)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    start = time.perf_counter()
    load_before = os.getloadavg()
    poses = PoseRanges().sample(np.random.default_rng(args.seed), args.poses)
    figures = {"sensor": args.sensor, "poses": args.poses, "seed": args.seed}
    for name, config in (("gel", RenderConfig()), ("kinematic", RenderConfig(**KINEMATIC))):
        figures[f"sensitivity_{name}"] = s = sensitivity(TacTipRenderer(args.sensor, config),
                                                         poses)
        print(f"{name:9s} marker motion: " + ", ".join(
            f"{k} {v['px_per_unit']:.2f} px/{'mm' if k == 'z' else 'deg'} (top 20 % of markers "
            f"carry {100 * v['top20_share']:.0f} %)" for k, v in s.items()))
    figures["shipped_network"] = net = shipped_on_gel(args.sensor, args.frames, args.seed)
    for name, r in net.items():
        m = r["mae"]
        print(f"shipped sensor{args.sensor}.pt on {name} frames: MAE z {m['z_mm']:.3f} mm, roll "
              f"{m['roll_deg']:.2f} deg, pitch {m['pitch_deg']:.2f} deg; "
              f"{100 * r['in_range']:.0f} % in range ({args.frames} frames, seed {args.seed})")
    figures["knn"] = knn = knn_baseline(args.sensor, args.knn_train, args.frames, args.seed)
    for name, m in knn.items():
        print(f"5-NN pixel lookup on {name} frames ({args.knn_train} presses): MAE z "
              f"{m['z_mm']:.3f} mm, roll {m['roll_deg']:.2f} deg, pitch {m['pitch_deg']:.2f} deg")
    figures["load_average_before_after"] = [load_before[0], os.getloadavg()[0]]
    figures["wall_s"] = time.perf_counter() - start
    if args.json:
        write_json(args.json, figures)
    return 0


if __name__ == "__main__":
    sys.exit(main())
