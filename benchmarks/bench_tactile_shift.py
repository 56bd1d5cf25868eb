"""Robustness of the tactile pipeline to what a real camera does (issue 13, item 4).

For each sensor's network (default: the shipped models/tactile/sensor<i>.pt), presses of a
held-out seed are rendered once with the renderer configuration the network was trained on;
each condition alters the raw frames before processing (pinch_drake.tactile.augment.conditions:
noise sigma 4 and 8 /255, brightness x0.85 and x1.15, blur sigma 1 and 2 px, camera shifts of
1, 2 and 4 raw px in x and y, a 2 deg camera roll) and reports, per condition and sensor:

- the pose MAE (z mm, roll deg, pitch deg) and the fraction of poses inside the estimator's
  range margin (TactileConfig.range_margin);
- contact false-positive and false-negative rates of the start-up-calibrated ContactDetector
  (its reference and threshold from STARTUP_FRAMES no-contact frames under the same
  condition: the sensor as it is on the day), FPR over no-contact frames, FNR over the held-out
  presses and, separately, over presses of 0.2 mm (``contact_fnr_0.2mm``); beside them the
  shipped fixed e_SSIM threshold's rates (``essim_fpr``, ``essim_fnr``);

and, on the clean frames, a 5-nearest-neighbour lookup on processed pixels against the
network's own training presses (rendered again from its data configuration).

    python benchmarks/bench_tactile_shift.py [--sensors 1 2] [--presses 500] [--free 200]
        [--seed 424242] [--weights A.pt B.pt] [--knn-train 5000] [--json FILE]

JSON: conditions.<name>.sensor<i>.{mae{z_mm, roll_deg, pitch_deg}, contact_fpr, contact_fnr,
...}, knn.sensor<i>.mae, and the paper's Table tbl:performance figures as ``paper``.
"""

from __future__ import annotations

import argparse
import math
import os
import sys

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from run_clock import RunClock  # noqa: E402

PAPER_MAE = {"z_mm": 0.05, "roll_deg": 0.22, "pitch_deg": 0.18}
LIGHT_DEPTH = 0.2e-3


def _mae(predicted: np.ndarray, truth: np.ndarray) -> dict:
    m = np.abs(predicted - truth).mean(axis=0)
    return {"z_mm": float(m[0] * 1e3), "roll_deg": math.degrees(m[1]),
            "pitch_deg": math.degrees(m[2])}


def render_set(model, presses: int, free: int, seed: int):
    """Raw frames: held-out presses, 0.2 mm presses, start-up and no-contact frames."""
    from pinch_drake.tactile.contact import STARTUP_FRAMES
    from pinch_drake.tactile.render import RenderConfig, TacTipRenderer

    data = model.info.get("data", {})
    renderer = TacTipRenderer(model.sensor, RenderConfig(**data.get("render", {})))
    rng = np.random.default_rng([seed, model.sensor])
    poses = model.ranges.sample(rng, presses)
    light = model.ranges.sample(rng, max(1, presses // 5))
    light[:, 0] = LIGHT_DEPTH
    return {"poses": poses,
            "presses": [renderer.render(*p, rng) for p in poses],
            "light": [renderer.render(*p, rng) for p in light],
            "startup": [renderer.reference(rng) for _ in range(STARTUP_FRAMES)],
            "free": [renderer.reference(rng) for _ in range(free)]}


def run_condition(model, frames: dict, alter, seed: int, margin: float) -> dict:
    from pinch_drake.tactile.contact import ContactDetector, e_ssim
    from pinch_drake.tactile.process import process_frame

    rng = np.random.default_rng([seed, model.sensor, 7])
    altered = {k: [alter(f, rng) for f in v] for k, v in frames.items() if k != "poses"}
    detector = ContactDetector.calibrate(altered["startup"])
    images = np.stack([process_frame(f) for f in altered["presses"]])
    predicted = np.concatenate([model.predict(images[k:k + 256])
                                for k in range(0, len(images), 256)])
    inside = np.mean([model.ranges.contains(p, margin) for p in predicted])
    hit = {k: np.array([detector.touching(f) for f in altered[k]])
           for k in ("presses", "light", "free")}
    essim = {k: np.array([e_ssim(process_frame(f), model.reference) > model.ssim_threshold
                          for f in altered[k]]) for k in ("presses", "free")}
    return {"mae": _mae(predicted, frames["poses"]), "in_range": float(inside),
            "contact_fpr": float(hit["free"].mean()),
            "contact_fnr": float(1.0 - hit["presses"].mean()),
            "contact_fnr_0.2mm": float(1.0 - hit["light"].mean()),
            "contact_threshold": detector.threshold,
            "essim_fpr": float(essim["free"].mean()),
            "essim_fnr": float(1.0 - essim["presses"].mean())}


def knn(model, frames: dict, train: int, k: int = 5) -> dict:
    """5-NN on processed pixels against ``train`` presses of the network's training data."""
    from pinch_drake.tactile.data import collect
    from pinch_drake.tactile.process import process_frame
    from pinch_drake.tactile.render import RenderConfig

    data = model.info.get("data", {})
    known = collect(model.sensor, train, int(data.get("seed", 0)), model.ranges,
                    RenderConfig(**data.get("render", {})))
    A = known.images.reshape(train, -1).astype(np.float32)
    B = np.stack([process_frame(f) for f in frames["presses"]]).reshape(
        len(frames["presses"]), -1).astype(np.float32)
    a2 = (A * A).sum(1)
    predicted = []
    for s in range(0, len(B), 100):
        d2 = a2[None, :] - 2 * B[s:s + 100] @ A.T
        nearest = np.argpartition(d2, k, axis=1)[:, :k]
        predicted.append(known.poses[nearest].mean(axis=1))
    return {"mae": _mae(np.concatenate(predicted), frames["poses"]), "train": train}


def main(argv=None) -> int:
    import torch

    from pinch_drake.tactile.augment import conditions
    from pinch_drake.tactile.config import TactileConfig
    from pinch_drake.tactile.model import load_model

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensors", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--weights", nargs="+", help="one file per sensor (default: shipped)")
    parser.add_argument("--presses", type=int, default=500)
    parser.add_argument("--free", type=int, default=200)
    parser.add_argument("--seed", type=int, default=424242)
    parser.add_argument("--knn-train", type=int, default=5000, help="0: no 5-NN baseline")
    parser.add_argument("--only", nargs="+", help="a subset of the conditions")
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    margin = TactileConfig().range_margin
    clock = RunClock()
    suite = conditions()
    if args.only:
        suite = {k: v for k, v in suite.items() if k in args.only or k == "clean"}
    figures = {"seed": args.seed, "presses": args.presses, "free": args.free,
               "paper": PAPER_MAE, "conditions": {name: {} for name in suite}, "knn": {},
               "weights": {}}
    for i, sensor in enumerate(args.sensors):
        path = args.weights[i] if args.weights else None
        model = load_model(sensor, path)
        figures["weights"][f"sensor{sensor}"] = str(path or f"models/tactile/sensor{sensor}.pt")
        frames = render_set(model, args.presses, args.free, args.seed)
        for name, alter in suite.items():
            r = run_condition(model, frames, alter, args.seed, margin)
            figures["conditions"][name][f"sensor{sensor}"] = r
            m = r["mae"]
            ratio = max(m[k] / PAPER_MAE[k] for k in PAPER_MAE)
            print(f"sensor {sensor} {name:15s} MAE z {m['z_mm']:.4f} mm roll {m['roll_deg']:.3f} "
                  f"pitch {m['pitch_deg']:.3f} deg (worst {ratio:.2f} x paper), in range "
                  f"{100 * r['in_range']:.0f} %; contact FPR {100 * r['contact_fpr']:.1f} % FNR "
                  f"{100 * r['contact_fnr']:.1f} % (0.2 mm: {100 * r['contact_fnr_0.2mm']:.1f} %)"
                  f"; fixed e_SSIM FPR {100 * r['essim_fpr']:.0f} % FNR "
                  f"{100 * r['essim_fnr']:.0f} %", flush=True)
        if args.knn_train:
            figures["knn"][f"sensor{sensor}"] = b = knn(model, frames, args.knn_train)
            net = figures["conditions"]["clean"][f"sensor{sensor}"]["mae"]
            print(f"sensor {sensor} 5-NN pixel lookup ({args.knn_train} presses): MAE z "
                  f"{b['mae']['z_mm']:.4f} mm roll {b['mae']['roll_deg']:.3f} pitch "
                  f"{b['mae']['pitch_deg']:.3f} deg; network better by " + ", ".join(
                      f"{k} {b['mae'][k] / net[k]:.2f} x" for k in PAPER_MAE), flush=True)
    return clock.finish(figures, args.json)


if __name__ == "__main__":
    sys.exit(main())
