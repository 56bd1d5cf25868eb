"""`pinch-drake sweep SPEC.yaml`: a Monte Carlo / grid robustness sweep, resumable, on a local
process pool or a Dask cluster."""

from __future__ import annotations

import dataclasses as dc
import os
import sys
from pathlib import Path

from pinch_drake.command_line import (add_quiet_argument, check_outputs, process_count,
                                      progress_argument)
from pinch_drake.output import EXIT_FAILED, UserError, write_atomically, write_json

MAX_RUNS = 100_000  # a spec beyond this is refused before it is expanded (--max-runs)


def run_description(spec, base) -> str:
    """What one run of the sweep is, in words, from the spec and its base scenario."""
    step = spec.plant_time_step or base.plant.time_step
    c = spec.convergence or base.convergence
    m = spec.monte_carlo
    start = (f"starts jittered by up to {1e3 * m.tip_jitter:g} mm per tip axis and "
             f"{m.object_jitter_deg:g} deg per object angle"
             if m.tip_jitter or m.object_jitter_deg else "the base's start")
    return (f"{base.name} ({start}), {spec.duration:g} s simulated on the sim station at a "
            f"{1e3 * step:g} ms plant step, control period "
            f"{1e3 * base.controller.control_period:g} ms; converged = at the end force error "
            f"<= {100 * c.force_error_rel:g} %, t1t2/c1c2 <= {c.parallel_angle_deg:g} deg, "
            f"joint speeds <= {c.joint_speed:g} rad/s, object <= {c.object_linear_speed:g} m/s "
            f"and {c.object_angular_speed:g} rad/s, beta residuals <= {c.beta_residual_deg:g} "
            f"deg, with no contact lost")


def cmd_sweep(args) -> int:
    from pinch_drake.sweep.runner import FolderLock
    from pinch_drake.sweep.spec import expand, load_spec, run_count

    if args.max_runs < 1:
        raise UserError(f"--max-runs: must be >= 1, got {args.max_runs}")
    check_outputs(args, plot=None)
    spec_path = Path(args.spec)
    spec, base = load_spec(spec_path)
    count = run_count(spec)
    if count > args.max_runs:
        raise UserError(f"{spec_path}: the spec makes {count} runs (grid points x "
                        f"monte_carlo.samples), more than --max-runs {args.max_runs}; shrink "
                        f"the spec or raise --max-runs")
    out = Path(args.out) if args.out else Path(f"sweep_{spec_path.stem}")
    if out.exists() and not out.is_dir():
        raise UserError(f"--out {out}: exists and is not a folder")
    if not out.parent.resolve().is_dir():
        raise UserError(f"--out {out}: folder {out.parent} does not exist")
    out.mkdir(exist_ok=True)
    workers = args.workers or os.cpu_count() or 1
    where = f"the Dask cluster at {args.scheduler}" if args.scheduler else f"{workers} workers"
    with FolderLock(out):  # before anything in the folder is written
        tasks = expand(spec, base, (out / "objects").resolve(), where=str(spec_path))
        return _run_locked(args, spec_path, spec, base, out, tasks, workers, where)


def _run_locked(args, spec_path, spec, base, out: Path, tasks, workers: int, where: str) -> int:
    from pinch_drake.sweep.polytope import write_polytope
    from pinch_drake.sweep.runner import RunStore, SweepError, run_sweep
    from pinch_drake.sweep.summary import summarise, text_report, write_outputs

    objects = (out / "objects").resolve()
    for seed in sorted({t.params["polytope_seed"] for t in tasks if "polytope_seed" in t.params}):
        write_polytope(seed, objects, **dc.asdict(spec.polytope))  # for the user to look at
    write_atomically(str(out / "spec.yaml"), lambda tmp: Path(tmp).write_text(
        spec_path.read_text()))
    try:
        done = run_sweep(tasks, out, workers, args.scheduler,
                         progress=progress_argument(args))
    except KeyboardInterrupt:
        saved = len(RunStore(out).finished() & {t.run_id for t in tasks})
        print(f"pinch-drake: sweep interrupted: {saved} of {len(tasks)} runs saved in {out}; "
              f"run the same command to resume", file=sys.stderr)
        return 130
    except SweepError as e:
        print(f"pinch-drake: sweep stopped: {e}", file=sys.stderr)
        return EXIT_FAILED
    records = RunStore(out).load(t.run_id for t in tasks)
    summary = summarise(records, {"description": run_description(spec, base),
                                  "base": base.name, "duration_s": spec.duration,
                                  "plant_time_step_s": spec.plant_time_step
                                  or base.plant.time_step})
    files = write_outputs(summary, records, out, spec_path.stem)
    print(text_report(summary, spec_path.stem))
    rate = "" if done["runs_per_s"] is None else f", {done['runs_per_s']:.3f} runs/s"
    print(f"  this time: ran {len(done['ran'])} runs in {done['wall_time_s']:.1f} s{rate} on "
          f"{where}; {done['skipped']} already done")
    print(f"  wrote {', '.join(str(f) for f in files)}")
    if args.json:
        write_json(args.json, {**summary, "invocation": {
            "ran": len(done["ran"]), "ran_run_ids": done["ran"], "skipped": done["skipped"],
            "wall_time_s": done["wall_time_s"], "runs_per_s": done["runs_per_s"],
            "workers": None if args.scheduler else workers, "scheduler": args.scheduler,
            "out": str(out)}})
    return 0


def add_commands(sub) -> None:
    p = sub.add_parser("sweep", help="Monte Carlo / grid robustness sweep of scenarios "
                                     "(resumable; process pool or Dask)")
    p.add_argument("spec", help="a sweep spec YAML file (see diagrams/sweeps/)")
    where = p.add_mutually_exclusive_group()
    where.add_argument("--workers", type=process_count, metavar="N",
                       help="local worker processes (default: the number of CPUs)")
    where.add_argument("--scheduler", metavar="ADDRESS",
                       help="run on the Dask cluster whose scheduler is at ADDRESS "
                            "(e.g. tcp://127.0.0.1:8786)")
    p.add_argument("--out", metavar="DIR",
                   help="folder of the run records and summary (default: sweep_<spec name>); "
                        "rerunning into it resumes")
    p.add_argument("--max-runs", type=int, default=MAX_RUNS, metavar="N",
                   help=f"refuse a spec that makes more runs than this (default {MAX_RUNS})")
    p.add_argument("--json", metavar="FILE", help="write the summary as JSON")
    add_quiet_argument(p)
    p.set_defaults(run=cmd_sweep)
