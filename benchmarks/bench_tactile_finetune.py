"""Fine-tuning on frames of a sensor the network was not trained on (issue 13, item 5):
a folder of presses rendered with another fabrication (sensor id ``--variant``: camera pose,
marker jitter, gel), saved as 640 x 480 JPEG as a real collection would be, imported with
real.import_folder, and sensor ``--sensor``'s shipped network fine-tuned on ``--train`` of them
(tactile finetune's defaults, one thread). Reports the MAE on held-out variant frames before and
after, beside the shipped network's on its own sensor's held-out frames; the criterion is
after <= 1.5 x own on every component.

    python benchmarks/bench_tactile_finetune.py [--sensor 1] [--variant 3] [--train 500]
        [--test 300] [--json FILE]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import math
import os
import sys
import tempfile
import time

os.environ.setdefault("OMP_NUM_THREADS", "1")

import numpy as np  # noqa: E402

from run_clock import RunClock  # noqa: E402


def _mae(model, data) -> dict:
    p = np.concatenate([model.predict(data.images[k:k + 256])
                        for k in range(0, len(data.images), 256)])
    m = np.abs(p - data.poses).mean(axis=0)
    return {"z_mm": float(m[0] * 1e3), "roll_deg": math.degrees(m[1]),
            "pitch_deg": math.degrees(m[2])}


def main(argv=None) -> int:
    import torch

    from pinch_drake.tactile.data import collect
    from pinch_drake.tactile.model import load_model
    from pinch_drake.tactile.real import export_folder, import_folder
    from pinch_drake.tactile.render import RenderConfig, TacTipRenderer
    from pinch_drake.tactile.train import train

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", type=int, default=1)
    parser.add_argument("--variant", type=int, default=3)
    parser.add_argument("--train", type=int, default=500)
    parser.add_argument("--test", type=int, default=300)
    parser.add_argument("--seed", type=int, default=424243)
    parser.add_argument("--max-epochs", type=int, default=150)
    parser.add_argument("--max-minutes", type=float, default=8.0)
    parser.add_argument("--learning-rate", type=float, default=1e-3)
    parser.add_argument("--patience", type=int, default=8)
    parser.add_argument("--json", metavar="FILE")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    clock = RunClock()
    shipped = load_model(args.sensor)
    render = RenderConfig(**shipped.info["data"]["render"])
    variant = TacTipRenderer(args.variant, render)
    rng = np.random.default_rng([args.seed, args.variant])
    with tempfile.TemporaryDirectory() as tmp:
        export_folder(variant, shipped.ranges.sample(rng, args.train), 20, f"{tmp}/train", rng)
        export_folder(variant, shipped.ranges.sample(rng, args.test), 5, f"{tmp}/test", rng)
        tuning = import_folder(f"{tmp}/train", args.sensor)
        test = import_folder(f"{tmp}/test", args.sensor)
    own = collect(args.sensor, args.test, args.seed, shipped.ranges, render)
    config = dc.replace(shipped.config, learning_rate=args.learning_rate,
                        max_epochs=args.max_epochs, max_minutes=args.max_minutes,
                        patience=args.patience)
    t0 = time.process_time()
    tuned, history = train(tuning, config, 0, start=shipped)
    figures = {"sensor": args.sensor, "variant_fabrication": args.variant, "train": args.train,
               "test": args.test, "seed": args.seed, "frames": "640x480 JPEG quality 90",
               "learning_rate": args.learning_rate, "patience": args.patience,
               "own_sensor": _mae(shipped, own), "variant_before": _mae(shipped, test),
               "variant_after": _mae(tuned, test),
               "finetune": {"epochs": len(history.val_loss), "stopped": history.stopped,
                            "wall_s": history.wall_time_s, "cpu_s": time.process_time() - t0}}
    own_m, after = figures["own_sensor"], figures["variant_after"]
    figures["after_over_own"] = {k: after[k] / own_m[k] for k in own_m}
    figures["met_1.5x"] = all(v <= 1.5 for v in figures["after_over_own"].values())
    for name in ("own_sensor", "variant_before", "variant_after"):
        m = figures[name]
        print(f"{name:15s} MAE z {m['z_mm']:.4f} mm, roll {m['roll_deg']:.3f} deg, pitch "
              f"{m['pitch_deg']:.3f} deg")
    print("after / own: " + ", ".join(f"{k} {v:.2f} x" for k, v in
                                      figures["after_over_own"].items())
          + f" (criterion <= 1.5: {'met' if figures['met_1.5x'] else 'NOT met'}); fine-tune "
          f"{len(history.val_loss)} epochs, {history.wall_time_s:.0f} s wall ({history.stopped})")
    return clock.finish(figures, args.json)


if __name__ == "__main__":
    sys.exit(main())
