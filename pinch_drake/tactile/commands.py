"""`pinch-drake tactile collect | train | evaluate | tune | import | finetune`."""

from __future__ import annotations

import dataclasses as dc
import json
import math
import shlex
import sys
import time
from pathlib import Path

from pinch_drake.command_line import check_outputs, process_count, seed
from pinch_drake.output import UserError, cpu_name, write_atomically, write_json
from pinch_drake.tactile.config import DEFAULT_TEST_SEED


def _command_line(command: str, args, options) -> str:
    """The command that reproduces this run, every option spelled out."""
    words = ["pinch-drake", "tactile", command]
    for name in options:
        value = getattr(args, name)
        if value is not None:
            words += ["--" + name.replace("_", "-"), str(value)]
    return " ".join(shlex.quote(w) for w in words)


def _sensor(value: str) -> int:
    if value not in ("1", "2"):
        raise UserError(f"--sensor: 1 or 2, got {value!r}")
    return int(value)


def _positive(name: str, value, integer: bool = False):
    if value is None:
        return None
    ok = math.isfinite(value) and value > 0 and (not integer or float(value).is_integer())
    if not ok:
        raise UserError(f"{name}: must be a positive {'integer' if integer else 'number'}, "
                        f"got {value}")
    return value


def _set_threads(threads: int) -> None:
    import torch

    _positive("--threads", threads, integer=True)
    torch.set_num_threads(threads)


def _ranges(args):
    from pinch_drake.tactile.pose import PoseRanges

    for option in ("z_min_mm", "z_range_mm", "roll_range_deg", "pitch_range_deg"):
        _positive("--" + option.replace("_", "-"), getattr(args, option))
    return PoseRanges.from_widths(args.z_min_mm, args.z_range_mm, args.roll_range_deg,
                                  args.pitch_range_deg)


def cmd_collect(args) -> int:
    from pinch_drake.tactile.data import collect, save
    from pinch_drake.tactile.render import RenderConfig

    sensor = _sensor(args.sensor)
    _positive("--samples", args.samples, integer=True)
    _positive("--rings", args.rings, integer=True)
    ranges = _ranges(args)
    render = RenderConfig(rings=args.rings)
    if args.render == "kinematic":
        from pinch_drake.tactile.render import KINEMATIC

        render = RenderConfig(rings=args.rings, **KINEMATIC)
    elif args.render != "gel":
        raise UserError(f"--render: gel or kinematic, got {args.render!r}")
    augment = None
    if args.augment:
        from pinch_drake.tactile.augment import Randomiser

        augment = Randomiser()
    data = collect(sensor, args.samples, args.seed, ranges, render,
                   progress=sys.stderr.isatty(), augment=augment)
    data.config["command"] = _command_line(
        "collect", args, ("sensor", "samples", "seed", "out", "rings", "render", "z_min_mm",
                          "z_range_mm", "roll_range_deg", "pitch_range_deg")) \
        + (" --augment" if args.augment else "")
    save(data, args.out)
    r = ranges.to_dict()
    print(f"sensor {sensor}: {args.samples} labelled presses + {len(data.free_images)} no-contact "
          f"frames (seed {args.seed}) in {args.out}; z {r['z_mm'][0]:.2f}..{r['z_mm'][1]:.2f} mm, "
          f"roll {r['roll_deg'][0]:.1f}..{r['roll_deg'][1]:.1f} deg, "
          f"pitch {r['pitch_deg'][0]:.1f}..{r['pitch_deg'][1]:.1f} deg")
    return 0


def _net_config(args):
    from pinch_drake.tactile.model import CONFIGS

    if args.config not in CONFIGS:
        raise UserError(f"--config: one of {', '.join(CONFIGS)}, got {args.config!r}")
    config = CONFIGS[args.config]
    trial = None
    if args.params:
        path = Path(args.params)
        if not path.is_file():
            raise UserError(f"--params: {args.params} does not exist")
        trial = json.loads(path.read_text())
        try:
            config = dc.replace(config, **trial["best_params"])
        except (KeyError, TypeError) as e:
            raise UserError(f"--params: {args.params} is not a `tactile tune` result ({e})")
    overrides = {k: v for k, v in (("max_minutes", args.max_minutes),
                                   ("max_epochs", args.max_epochs)) if v is not None}
    _positive("--max-minutes", args.max_minutes)
    _positive("--max-epochs", args.max_epochs, integer=True)
    return dc.replace(config, **overrides), trial


def cmd_train(args) -> int:
    from pinch_drake.tactile import data as tactile_data
    from pinch_drake.tactile.train import train

    sensor = _sensor(args.sensor)
    check_outputs(args, json=None, others={"out": (".pt",)})
    config, trial = _net_config(args)
    _set_threads(args.threads)
    data = tactile_data.load(args.data)
    data.check_splittable()
    if data.sensor != sensor:
        raise UserError(f"--data: {args.data} holds sensor {data.sensor}'s presses, not {sensor}'s")
    model, history = train(data, config, args.seed, progress=sys.stderr.isatty())
    model.info = {
        "command": _command_line("train", args, ("sensor", "data", "out", "config", "params",
                                                 "seed", "max_minutes", "max_epochs", "threads",
                                                 "plot")),
        "seed": args.seed, "config_name": args.config, "net": dc.asdict(config),
        "data": data.config, "data_dir": str(args.data), "threads": args.threads,
        "cpu": cpu_name(), "train_time_s": history.wall_time_s, "epochs": len(history.val_loss),
        "best_epoch": history.best_epoch, "stopped": history.stopped,
        "history": {"train_loss": history.train_loss, "val_loss": history.val_loss},
        "ssim_threshold": model.ssim_threshold, "tune": trial,
    }
    write_atomically(args.out, model.save)
    write_json(str(Path(args.out).with_suffix(".json")), model.info)
    if args.plot:
        write_atomically(args.plot, lambda tmp: _plot_loss(tmp, model.info["history"], sensor))
    print(f"sensor {sensor}: trained {len(history.val_loss)} epochs in "
          f"{history.wall_time_s / 60:.1f} min on {args.threads} thread(s) ({history.stopped}); "
          f"best validation MSE {min(history.val_loss):.3e} at epoch {history.best_epoch + 1}; "
          f"e_SSIM threshold {model.ssim_threshold:.4f}; wrote {args.out}")
    return 0


def cmd_import(args) -> int:
    from pinch_drake.tactile.data import save
    from pinch_drake.tactile.real import import_folder

    sensor = _sensor(args.sensor)
    data = import_folder(args.dir, sensor, args.labels)
    data.config["command"] = _command_line("import", args, ("sensor", "labels", "out")) \
        .replace("tactile import", f"tactile import {shlex.quote(args.dir)}")
    save(data, args.out)
    r = data.config["ranges"]
    print(f"sensor {sensor}: imported {len(data.poses)} labelled presses + "
          f"{len(data.free_images)} no-contact frames from {args.dir} into {args.out}; "
          f"z {r['z_mm'][0]:.2f}..{r['z_mm'][1]:.2f} mm, roll {r['roll_deg'][0]:.1f}.."
          f"{r['roll_deg'][1]:.1f} deg, pitch {r['pitch_deg'][0]:.1f}..{r['pitch_deg'][1]:.1f} deg")
    return 0


def cmd_finetune(args) -> int:
    from pinch_drake.tactile import data as tactile_data
    from pinch_drake.tactile.model import load_model
    from pinch_drake.tactile.train import train

    sensor = _sensor(args.sensor)
    check_outputs(args, json=None, plot=None, others={"out": (".pt",)})
    for name in ("max_minutes", "max_epochs", "learning_rate"):
        _positive("--" + name.replace("_", "-"), getattr(args, name),
                  integer=name == "max_epochs")
    _set_threads(args.threads)
    start = load_model(sensor, args.weights)
    data = tactile_data.load(args.data)
    if data.sensor != sensor:
        raise UserError(f"--data: {args.data} holds sensor {data.sensor}'s presses, not {sensor}'s")
    if not Path(args.out).parent.is_dir():
        raise UserError(f"--out: folder {Path(args.out).parent} does not exist")
    _positive("--patience", args.patience, integer=True)
    config = dc.replace(start.config, learning_rate=args.learning_rate,
                        max_epochs=args.max_epochs, max_minutes=args.max_minutes,
                        patience=args.patience)
    model, history = train(data, config, args.seed, progress=sys.stderr.isatty(), start=start)
    model.info = {
        "command": _command_line("finetune", args, ("sensor", "data", "weights", "out", "seed",
                                                    "learning_rate", "max_minutes", "max_epochs",
                                                    "patience", "threads")),
        "finetuned_from": str(args.weights or f"models/tactile/sensor{sensor}.pt"),
        "start_info": {k: start.info.get(k) for k in ("command", "data")},
        "seed": args.seed, "net": dc.asdict(model.config), "data": data.config,
        "data_dir": str(args.data), "threads": args.threads, "cpu": cpu_name(),
        "train_time_s": history.wall_time_s, "epochs": len(history.val_loss),
        "best_epoch": history.best_epoch, "stopped": history.stopped,
        "history": {"train_loss": history.train_loss, "val_loss": history.val_loss},
        "ssim_threshold": model.ssim_threshold,
    }
    write_atomically(args.out, model.save)
    write_json(str(Path(args.out).with_suffix(".json")), model.info)
    print(f"sensor {sensor}: fine-tuned {len(history.val_loss)} epochs on {len(data.poses)} "
          f"presses in {history.wall_time_s / 60:.1f} min on {args.threads} thread(s) "
          f"({history.stopped}); best validation MSE {min(history.val_loss):.3e} at epoch "
          f"{history.best_epoch + 1}; wrote {args.out}")
    return 0


def _plot_loss(path: str, history: dict, sensor: int) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from pinch_drake.tactile.evaluate import plot_loss

    fig, ax = plt.subplots(figsize=(5, 3.8), constrained_layout=True)
    plot_loss(ax, history)
    ax.set_title(f"tactile sensor {sensor}: training and validation loss")
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cmd_evaluate(args) -> int:
    from pinch_drake.tactile import data as tactile_data
    from pinch_drake.tactile.evaluate import evaluate, plot_fig5, table
    from pinch_drake.tactile.model import load_model
    from pinch_drake.tactile.render import RenderConfig

    sensor = _sensor(args.sensor)
    check_outputs(args)
    _positive("--samples", args.samples, integer=True)
    model = load_model(sensor, args.weights)
    if args.data:
        data = tactile_data.load(args.data)
    else:
        trained_on = model.info.get("data", {})
        if args.seed == trained_on.get("seed"):
            raise UserError(f"--seed: {args.seed} generated this model's training data; "
                            f"pick a held-out seed")
        render = RenderConfig(**(trained_on.get("render") or {}))
        data = tactile_data.collect(sensor, args.samples, args.seed, model.ranges, render,
                                    progress=sys.stderr.isatty())
    try:
        figures, predicted = evaluate(model, data)
    except ValueError as e:
        raise UserError(f"--data: {e}") from None
    print(table(figures))
    if args.json:
        write_json(args.json, figures)
    if args.plot:
        history = model.info.get("history")
        write_atomically(args.plot, lambda tmp: plot_fig5(tmp, data, predicted, history))
    return 0


def cmd_tune(args) -> int:
    from pinch_drake.tactile import data as tactile_data
    from pinch_drake.tactile.tune import tune

    check_outputs(args, plot=None)
    _positive("--trials", args.trials, integer=True)
    _positive("--minutes-per-trial", args.minutes_per_trial)
    _set_threads(args.threads)
    if args.data:
        data = tactile_data.load(args.data)
    else:
        _positive("--samples", args.samples, integer=True)
        data = tactile_data.collect(_sensor(args.sensor), args.samples, args.seed)
    data.check_splittable()
    started = time.perf_counter()
    result = tune(data, args.trials, args.minutes_per_trial, args.seed,
                  progress=sys.stderr.isatty())
    result["wall_time_s"] = time.perf_counter() - started
    result["threads"] = args.threads
    result["command"] = _command_line("tune", args, ("trials", "minutes_per_trial", "sensor",
                                                     "data", "samples", "seed", "threads",
                                                     "json"))
    print(f"tune: {args.trials} trials in {result['wall_time_s'] / 60:.1f} min; best validation "
          f"MSE {result['best_value']:.3e} (trial {result['best_trial']}): "
          + ", ".join(f"{k}={v}" for k, v in result["best_params"].items()))
    if args.json:
        write_json(args.json, result)
    return 0


def _add_range_options(p) -> None:
    p.add_argument("--z-min-mm", type=float, default=0.5, help="shallowest depth (default 0.5)")
    p.add_argument("--z-range-mm", type=float, default=2.5, help="depth range (default 2.5)")
    p.add_argument("--roll-range-deg", type=float, default=16.0,
                   help="total roll range, centred on 0 (default 16)")
    p.add_argument("--pitch-range-deg", type=float, default=12.0,
                   help="total pitch range, centred on 0 (default 12)")


def add_commands(subparsers) -> None:
    tactile = subparsers.add_parser("tactile", help="simulated TacTip data, pose networks")
    sub = tactile.add_subparsers(dest="tactile_command", required=True)

    p = sub.add_parser("collect", help="render labelled presses of one sensor")
    p.add_argument("--sensor", required=True, help="1 or 2")
    p.add_argument("--samples", type=int, default=5000)
    p.add_argument("--out", required=True, metavar="DIR")
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--rings", type=int, default=6, help="marker rings: 6 -> 127, 10 -> 331")
    p.add_argument("--render", default="gel", help="gel (default) | kinematic (the shipped "
                   "networks' renderer)")
    p.add_argument("--augment", action="store_true", help="domain randomisation of each "
                   "press's frame (tactile/augment.py Randomiser: shift, roll, zoom, pin size, "
                   "blur, brightness, contrast, noise)")
    _add_range_options(p)
    p.set_defaults(run=cmd_collect)

    p = sub.add_parser("train", help="train a sensor's pose network on collected presses")
    p.add_argument("--sensor", required=True, help="1 or 2")
    p.add_argument("--data", required=True, metavar="DIR")
    p.add_argument("--out", required=True, metavar="FILE", help="weights (.pt); a .json beside")
    p.add_argument("--config", default="default", help="default | paper (Table tbl:deepcnn)")
    p.add_argument("--params", metavar="FILE", help="a `tactile tune --json` result to apply")
    p.add_argument("--seed", type=seed, default=0, help="split and initialisation seed")
    p.add_argument("--max-minutes", type=float)
    p.add_argument("--max-epochs", type=int)
    p.add_argument("--threads", type=process_count, default=1, help="torch CPU threads (default 1)")
    p.add_argument("--plot", metavar="FILE", help="loss curves")
    p.set_defaults(run=cmd_train)

    p = sub.add_parser("evaluate", help="MAE, latency and contact errors on held-out presses")
    p.add_argument("--sensor", required=True, help="1 or 2")
    p.add_argument("--weights", metavar="FILE", help="default: the shipped models/tactile ones")
    p.add_argument("--samples", type=int, default=500)
    p.add_argument("--seed", type=seed, default=DEFAULT_TEST_SEED)
    p.add_argument("--data", metavar="DIR", help="a collected set instead of rendering one")
    p.add_argument("--json", metavar="FILE")
    p.add_argument("--plot", metavar="FILE", help="Fig. fig5: loss and prediction vs truth")
    p.set_defaults(run=cmd_evaluate)

    p = sub.add_parser("import", help="a folder of real sensor frames + labels.csv -> a data set")
    p.add_argument("dir", metavar="DIR", help="PNG/JPEG frames and a CSV "
                   "file,z_mm,roll_deg,pitch_deg (empty pose: no contact)")
    p.add_argument("--sensor", required=True, help="1 or 2")
    p.add_argument("--labels", metavar="CSV", help="default: DIR/labels.csv")
    p.add_argument("--out", required=True, metavar="DIR", help="the data set (as collect's)")
    p.set_defaults(run=cmd_import)

    p = sub.add_parser("finetune", help="continue training a sensor's network on new presses")
    p.add_argument("--sensor", required=True, help="1 or 2")
    p.add_argument("--data", required=True, metavar="DIR", help="a collected or imported set")
    p.add_argument("--weights", metavar="FILE", help="start from (default: the shipped ones)")
    p.add_argument("--out", required=True, metavar="FILE", help="weights (.pt); a .json beside")
    p.add_argument("--seed", type=seed, default=0, help="split seed")
    p.add_argument("--learning-rate", type=float, default=1e-3)
    p.add_argument("--max-epochs", type=int, default=150)
    p.add_argument("--max-minutes", type=float, default=8.0)
    p.add_argument("--patience", type=int, default=8, help="early stop after this many epochs "
                   "without a better validation loss")
    p.add_argument("--threads", type=process_count, default=1, help="torch CPU threads (default 1)")
    p.set_defaults(run=cmd_finetune)

    p = sub.add_parser("tune", help="Bayesian (TPE) search over the network's hyperparameters")
    p.add_argument("--trials", type=int, default=8)
    p.add_argument("--minutes-per-trial", type=float, default=1.5)
    p.add_argument("--sensor", default="1", help="1 or 2 (when collecting)")
    p.add_argument("--data", metavar="DIR", help="default: collect --samples presses")
    p.add_argument("--samples", type=int, default=1500)
    p.add_argument("--seed", type=seed, default=0)
    p.add_argument("--threads", type=process_count, default=1)
    p.add_argument("--json", metavar="FILE", help="the best trial and all trials")
    p.set_defaults(run=cmd_tune)
