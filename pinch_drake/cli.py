"""The `pinch-drake` command line: one parser, each subsystem's subcommands, one error path.

Every exception that reaches ``main`` ends as one line on stderr: a user error (bad input: a file,
field or option and what would be valid) exits 2, a run that failed exits 1, Ctrl-C exits 130;
``--debug`` shows the traceback instead.
"""

from __future__ import annotations

import argparse
import importlib
import sys
import traceback

from pinch_drake.output import EXIT_FAILED, EXIT_USER_ERROR, UserError
from pinch_drake.resources import ResourceError
from pinch_drake.validation import ScenarioError

EXIT_INTERRUPTED = 130

# Each subsystem registers its own subcommands: add_commands(subparsers) sets `run` on each parser.
_COMMAND_MODULES: list[str] = [
    "pinch_drake.commands",
    "pinch_drake.analysis.commands",
    "pinch_drake.tactile.commands",
    "pinch_drake.hardware.commands",
    "pinch_drake.reproduce.commands",
    "pinch_drake.sweep.commands",
]


class _Parser(argparse.ArgumentParser):
    """argparse, with its usage errors as one line (and exit 2) like every other user error."""

    def error(self, message: str):
        self.exit(EXIT_USER_ERROR, f"pinch-drake: error: {self.prog}: {message} (see "
                                   f"{self.prog} --help)\n")


def make_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="pinch-drake", description="The tactile pinching controller of "
                     "Psomopoulou et al. (RA-L 2021) as one Drake diagram.")
    parser.add_argument("--debug", action="store_true",
                        help="show the traceback of an error instead of one line")
    sub = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)
    for commands in _COMMAND_MODULES:
        importlib.import_module(commands).add_commands(sub)
    _add_debug_flag(sub)
    return parser


def _add_debug_flag(sub) -> None:
    """``--debug`` after the subcommand too (SUPPRESS: the top-level value stands unless given)."""
    for parser in sub.choices.values():
        parser.add_argument("--debug", action="store_true", default=argparse.SUPPRESS,
                            help="show the traceback of an error instead of one line")
        for action in parser._subparsers._group_actions if parser._subparsers else ():
            _add_debug_flag(action)


def main(argv=None) -> int:
    try:
        args = make_parser().parse_args(argv)
    except SystemExit as e:  # --help, or a usage error already printed in one line
        return e.code if isinstance(e.code, int) else EXIT_USER_ERROR
    try:
        return args.run(args)
    except KeyboardInterrupt:
        if args.debug:
            traceback.print_exc()
        print("pinch-drake: interrupted; no results written", file=sys.stderr)
        return EXIT_INTERRUPTED
    except (UserError, ScenarioError, ResourceError) as e:
        if args.debug:
            traceback.print_exc()
        print(f"pinch-drake: error: {_one_line(e)}", file=sys.stderr)
        return EXIT_USER_ERROR
    except Exception as e:  # noqa: BLE001 (the one place every other failure is reported)
        if args.debug:
            traceback.print_exc()
        print(f"pinch-drake: {args.command} failed: {type(e).__name__}: {_one_line(e)} "
              f"(--debug shows where)", file=sys.stderr)
        return EXIT_FAILED


def _one_line(e: BaseException) -> str:
    lines = str(e).strip().splitlines()
    return lines[0] if lines else type(e).__name__


if __name__ == "__main__":
    sys.exit(main())
