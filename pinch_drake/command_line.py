"""What the subcommands' parsers share: the scenario argument with its ``--set`` overrides,
numbers that must be finite, and output files checked before any work."""

from __future__ import annotations

import argparse
import math

from pinch_drake.output import check_output_path, plot_suffixes
from pinch_drake.validation import MAX_SECONDS


def add_scenario_argument(parser: argparse.ArgumentParser, default: str | None = None) -> None:
    """The positional ``scenario`` (a YAML file or a bundled name; optional when ``default``) and
    ``--set KEY=VALUE``, repeatable."""
    if default is None:
        parser.add_argument("scenario", help="a scenario YAML file or a bundled name "
                                             "(e.g. sim_cube)")
    else:
        parser.add_argument("scenario", nargs="?", default=default,
                            help=f"a scenario YAML file or a bundled name (default: {default})")
    parser.add_argument("--set", action="append", default=[], metavar="KEY=VALUE",
                        dest="overrides",
                        help="override a scenario field, the value read as YAML (e.g. --set "
                             "controller.f_d=6 --set contact_frames=tactile); repeatable")


def add_quiet_argument(parser: argparse.ArgumentParser) -> None:
    """``--quiet``: no progress on stderr (simulation.advance: by default a bar on a terminal,
    else a line every few seconds of wall time)."""
    parser.add_argument("--quiet", action="store_true",
                        help="print no progress on stderr (default: a bar on a terminal, else a "
                             "line every few seconds of wall time)")


def progress_argument(args) -> bool | None:
    """The ``progress`` argument of simulate() and its callers for ``--quiet``: False (silent)
    or None (the default progress)."""
    return False if getattr(args, "quiet", False) else None


def load_scenario_argument(args):
    """The scenario ``args`` name, with its ``--set`` overrides, validated."""
    from pinch_drake.scenario import load_scenario

    return load_scenario(args.scenario, args.overrides)


def positive_seconds(text: str) -> float:
    """argparse type: a duration > 0 and <= MAX_SECONDS [s]."""
    return _finite(text, lambda x: 0 < x <= MAX_SECONDS, f"a duration > 0 s and <= {MAX_SECONDS:g} s")


def nonnegative_number(text: str) -> float:
    """argparse type: a finite number >= 0."""
    return _finite(text, lambda x: x >= 0, "a finite number >= 0")


def positive_number(text: str) -> float:
    """argparse type: a finite number > 0."""
    return _finite(text, lambda x: x > 0, "a finite number > 0")


def seed(text: str) -> int:
    """argparse type: a random seed, an integer in [0, 2**32) (what numpy's and Optuna's
    generators accept)."""
    return _integer(text, 0, 2**32 - 1, "a seed, an integer from 0 to 2**32 - 1")


def process_count(text: str) -> int:
    """argparse type: a number of CPU threads or worker processes, 1 to 1024."""
    return _integer(text, 1, 1024, "a number of threads or processes from 1 to 1024")


def _integer(text: str, low: int, high: int, what: str) -> int:
    try:
        x = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs {what}, got '{text}'") from None
    if not low <= x <= high:
        raise argparse.ArgumentTypeError(f"needs {what}, got {text}")
    return x


def _finite(text: str, ok, what: str) -> float:
    try:
        x = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"needs {what}, got '{text}'") from None
    if not (math.isfinite(x) and ok(x)):
        raise argparse.ArgumentTypeError(f"needs {what}, got {text}")
    return x


def check_outputs(args, json: str = "json", plot: str | None = "plot",
                  others: dict | None = None) -> None:
    """Checks, before any work, the output files the command was asked for: ``--json`` (.json),
    ``--plot`` (a type matplotlib writes) and ``others`` (option name -> suffixes)."""
    if json and getattr(args, json, None) is not None:
        check_output_path(getattr(args, json), f"--{json}", (".json",))
    if plot and getattr(args, plot, None) is not None:
        check_output_path(getattr(args, plot), f"--{plot}", plot_suffixes())
    for name, suffixes in (others or {}).items():
        value = getattr(args, name, None)
        if value is not None:
            check_output_path(value, f"--{name.replace('_', '-')}", suffixes)
