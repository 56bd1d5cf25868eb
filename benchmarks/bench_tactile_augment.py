"""Domain randomisation against none at an equal budget (issue 13, item 2): the same presses
(sensor, seed, ranges and renderer of the shipped network's data), collected once plain and once
with augment.Randomiser on each raw frame, each trained with the shipped network's settings for
the same ``--minutes`` on one thread; then both networks through bench_tactile_shift's suite on
held-out raw frames.

    python benchmarks/bench_tactile_augment.py [--sensor 1] [--samples 2000] [--minutes 4]
        [--presses 200] [--json FILE] [--save-dir DIR]
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import os
import sys
import time
from pathlib import Path

os.environ.setdefault("OMP_NUM_THREADS", "1")
sys.path.insert(0, str(Path(__file__).resolve().parent))

import bench_tactile_shift as shift  # noqa: E402
from run_clock import RunClock  # noqa: E402


def main(argv=None) -> int:
    import torch

    from pinch_drake.tactile.augment import Randomiser, conditions
    from pinch_drake.tactile.config import TactileConfig
    from pinch_drake.tactile.data import collect
    from pinch_drake.tactile.model import load_model
    from pinch_drake.tactile.render import RenderConfig
    from pinch_drake.tactile.train import train

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--sensor", type=int, default=1)
    parser.add_argument("--samples", type=int, default=2000)
    parser.add_argument("--minutes", type=float, default=4.0)
    parser.add_argument("--presses", type=int, default=200)
    parser.add_argument("--free", type=int, default=50)
    parser.add_argument("--seed", type=int, default=424242)
    parser.add_argument("--json", metavar="FILE")
    parser.add_argument("--save-dir", metavar="DIR", help="keep both networks' .pt there")
    parser.add_argument("--arms", nargs="+", default=["plain", "augmented"],
                        choices=["plain", "augmented"])
    parser.add_argument("--zoom", type=float, default=None, help="Randomiser.zoom override")
    args = parser.parse_args(argv)
    torch.set_num_threads(1)
    clock = RunClock()
    shipped = load_model(args.sensor)
    data_config = shipped.info["data"]
    render = RenderConfig(**data_config["render"])
    config = dc.replace(shipped.config, max_minutes=args.minutes, max_epochs=1000,
                        patience=1000)  # the budget is the time, the same for both
    figures = {"sensor": args.sensor, "samples": args.samples, "minutes": args.minutes,
               "seed": args.seed, "runs": {}}
    margin = TactileConfig().range_margin
    randomiser = Randomiser() if args.zoom is None else Randomiser(zoom=args.zoom)
    figures["augment"] = randomiser.to_dict()
    for name, augment in (("plain", None), ("augmented", randomiser)):
        if name not in args.arms:
            continue
        data = collect(args.sensor, args.samples, int(data_config["seed"]), shipped.ranges,
                       render, augment=augment)
        t0 = time.process_time()
        model, history = train(data, config, 0)
        model.info = {"data": data.config, "net": dc.asdict(config),
                      "train_time_s": history.wall_time_s, "epochs": len(history.val_loss)}
        if args.save_dir:
            model.save(str(Path(args.save_dir) / f"sensor{args.sensor}_{name}.pt"))
        frames = shift.render_set(model, args.presses, args.free, args.seed)
        run = {"epochs": len(history.val_loss), "train_wall_s": history.wall_time_s,
               "train_cpu_s": time.process_time() - t0, "conditions": {}}
        for cname, alter in conditions().items():
            r = shift.run_condition(model, frames, alter, args.seed, margin)
            run["conditions"][cname] = {"mae": r["mae"], "in_range": r["in_range"]}
            m = r["mae"]
            print(f"{name:9s} {cname:15s} MAE z {m['z_mm']:.4f} mm roll {m['roll_deg']:.3f} "
                  f"pitch {m['pitch_deg']:.3f} deg, in range {100 * r['in_range']:.0f} %",
                  flush=True)
        figures["runs"][name] = run
        print(f"{name}: {run['epochs']} epochs in {run['train_wall_s']:.0f} s wall, "
              f"{run['train_cpu_s']:.0f} s CPU", flush=True)
    ratio = {}
    for cname in conditions() if len(figures["runs"]) == 2 else ():
        p, a = (figures["runs"][k]["conditions"][cname]["mae"] for k in ("plain", "augmented"))
        ratio[cname] = {k: p[k] / a[k] for k in p}
    figures["plain_over_augmented"] = ratio
    return clock.finish(figures, args.json)


if __name__ == "__main__":
    sys.exit(main())
