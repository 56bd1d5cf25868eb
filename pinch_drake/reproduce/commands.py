"""`pinch-drake reproduce --out DIR [--quick] [--json FILE]`."""

from __future__ import annotations

import datetime
import os
import shlex
import subprocess
import sys
import time
from pathlib import Path

from pinch_drake.command_line import add_quiet_argument, check_outputs
from pinch_drake.output import (EXIT_FAILED, UserError, check_writable_folder, write_atomically,
                                write_json)

RESULTS_FILE, FIGURES_FILE = "RESULTS.md", "results.json"


def _output_folder(path: str) -> Path:
    out = Path(path)
    if out.exists() and not out.is_dir():
        raise UserError(f"--out: {path} is a file, not a folder")
    if not out.parent.is_dir():
        raise UserError(f"--out: folder {out.parent} does not exist")
    return out


def _commit() -> str:
    """The checkout's commit, and whether its working tree had changes (the run's code)."""
    here = Path(__file__).resolve().parent
    try:
        head = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=here, text=True,
                              capture_output=True, timeout=10, check=True).stdout.strip()
        changed = subprocess.run(["git", "status", "--porcelain", "--untracked-files=no"],
                                 cwd=here, text=True, capture_output=True, timeout=10,
                                 check=True).stdout.splitlines()
    except (OSError, subprocess.SubprocessError):
        return "unknown (not a git checkout)"
    return head + (f" with uncommitted changes in {len(changed)} tracked file(s)" if changed
                   else "")


def _command_line(args) -> str:
    words = ["pinch-drake", "reproduce", "--out", args.out]
    words += ["--quick"] if args.quick else []
    words += ["--tactile", args.tactile] if args.tactile else []
    words += ["--json", args.json] if args.json else []
    return shlex.join(words)


def _summary(claims, out: Path, results: dict) -> str:
    lines = [f"[{c.verdict.strip('*')}] {c.result}: {c.paper}" for c in claims]
    lines.append(f"wrote {out / RESULTS_FILE}, {out / FIGURES_FILE} and "
                 f"{len(results['figures'])} figures in {results['run']['wall_time_s'] / 60:.1f} "
                 f"min (load average {os.getloadavg()[0]:.2f})")
    return "\n".join(lines)


def cmd_reproduce(args) -> int:
    from pinch_drake.reproduce.report import claims, results_markdown
    from pinch_drake.reproduce.steps import Plan, Reproduction
    from pinch_drake.simulation import SimulationError
    from pinch_drake.output import cpu_name

    out = _output_folder(args.out)
    check_outputs(args, plot=None)
    check_writable_folder(out if out.is_dir() else out.parent, f"--out {args.out}")
    out.mkdir(exist_ok=True)
    reproduction = Reproduction(out, Plan.make(args.quick, args.tactile))
    started, load_start = time.perf_counter(), os.getloadavg()
    run = {"command": _command_line(args),
           "started_utc": datetime.datetime.now(datetime.timezone.utc).strftime("%Y-%m-%d %H:%M"),
           "cpu": cpu_name(), "commit": _commit(), "load_average_start": list(load_start)}
    try:
        reproduction.run(progress=sys.stderr.isatty() and not args.quiet)
    except SimulationError as e:
        print(f"pinch-drake: reproduce: {e}; {RESULTS_FILE} not written", file=sys.stderr)
        return EXIT_FAILED
    results = reproduction.results
    results["run"] = {**run, "wall_time_s": time.perf_counter() - started,
                      "load_average_end": list(os.getloadavg())}
    markdown = results_markdown(results)
    write_json(str(out / FIGURES_FILE), results)
    write_atomically(str(out / RESULTS_FILE), lambda tmp: Path(tmp).write_text(markdown))
    if args.json:
        write_json(args.json, results)
    print(_summary(claims(results), out, results))
    return 0


def add_commands(subparsers) -> None:
    p = subparsers.add_parser(
        "reproduce", help="regenerate the paper's simulated figures and tables into DIR with "
                          "RESULTS.md (exit 0 once every step ran; claims that do not hold are "
                          "reported there)")
    p.add_argument("--out", required=True, metavar="DIR", help="folder for RESULTS.md and figures")
    p.add_argument("--quick", action="store_true",
                   help="shortened runs and the shipped tactile weights (a few minutes)")
    p.add_argument("--tactile", choices=("retrain", "shipped"),
                   help="retrain the pose networks from freshly rendered presses (default of the "
                        "full run, ~25 min) or score the shipped ones (default with --quick)")
    p.add_argument("--json", metavar="FILE", help="write every measured figure as JSON")
    add_quiet_argument(p)
    p.set_defaults(run=cmd_reproduce)
