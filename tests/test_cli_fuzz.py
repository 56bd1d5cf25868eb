"""A property-based fuzz of the command line (issue 15): random scenario files (wrong types,
ranges, NaN, inf, missing, duplicate and unknown keys, broken syntax, binary noise) and random
option values on every subcommand, through ``cli.main`` in this process. Every case either runs
(exit 0, or 1 with its reason in at most two lines) or stops with exit 2 and one line, never a
traceback, never an exception reaching main unhandled, never a hang (each case has
CASE_TIMEOUT_S). Seeded (derandomized): CI runs the same FUZZ_CASES cases every time.

What is left out, and why: ``--fifo-priority`` and ``--cpu`` (they would change this process's
scheduling), ``--meshcat`` and ``--html`` (a server per case), LCM URLs other than ``memq://``
and unknown providers (no traffic leaves the process). Commands that run for minutes when their
input is valid (``reproduce``, ``hardware`` waiting for a hand, ``tactile train``/``tune``) get
an output folder or data set that cannot work, so their checks are what runs.
"""

import argparse
import contextlib
import dataclasses as dc
import io
import os
import signal
import typing

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from pinch_drake.cli import make_parser, main
from pinch_drake.resources import diagram_path
from pinch_drake.scenario import Scenario
from pinch_drake.simulation import PROGRESS_PREFIX

FUZZ_CASES = int(os.environ.get("PINCH_DRAKE_FUZZ_CASES", "500"))
CASE_TIMEOUT_S = 120
BUNDLED = sorted(p.stem for p in diagram_path("sim_cube").parent.glob("*.yaml"))
LEFT_OUT = {"--fifo-priority", "--cpu", "--meshcat", "--html", "--help", "--debug"}
# Run lengths and the bus given to every command that has them when the case does not draw them, so that a
# valid case runs for moments, not a scenario's own 30 s (the fuzz is of the input, not the run).
ALWAYS = {"--duration": "0.02", "--settle": "0.02", "--trials": "1", "--samples": "3",
          "--start": "0.01", "--hold": "0.01",
          "--lcm-url": "memq://", "--wait": "0.2"}  # and no LCM traffic leaves the process


def leaf_commands() -> dict[tuple, argparse.ArgumentParser]:
    """Every subcommand's own parser, by its words (``("experiment", "payload")``)."""
    out = {}

    def walk(parser, words):
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs:
            out[tuple(words)] = parser
        for action in subs:
            for name, child in action.choices.items():
                walk(child, words + [name])

    walk(make_parser(), [])
    return out


COMMANDS = leaf_commands()


def field_paths(schema=Scenario, prefix="") -> list[str]:
    """Dotted names of the scenario's fields, nested configs included."""
    out = []
    if dc.is_dataclass(schema):
        fields = typing.get_type_hints(schema)
    else:
        fields = {f.name: f.type for f in getattr(schema, "__fields__", ())}
    for name, hint in fields.items():
        out.append(prefix + name)
        inner = [t for t in (hint, *typing.get_args(hint))
                 if dc.is_dataclass(t) or getattr(t, "__fields__", None)]
        if inner:
            out += field_paths(inner[0], f"{prefix}{name}.")
    return out


FIELDS = field_paths()

# --- values ------------------------------------------------------------------------------------

# The valid numbers are small, so that a case that is valid runs for moments (a payload bisection
# runs --settle + trials x --duration simulated seconds).
NUMBER_TEXT = st.sampled_from(["0.005", "0.02", "0", "-1", "-0.5", "1e308", "1e400", "inf",
                               "-inf", "nan", "abc", "", "3,5", "0x10"])
INT_TEXT = st.sampled_from(["1", "2", "0", "-1", "10000000000", "1.5", "x", ""])
YAML_VALUE = st.one_of(
    st.sampled_from([".nan", ".inf", "-.inf", "0", "-1", "1e300", "true", "null", "''", "[]",
                     "{}", "abc", "[1, 2]", "[.nan, 0, 0]", "[1, 2, 3, 4, 5, 6, 7, 8, 9]",
                     "{a: 1}", "[[1]]", "0.001", "4.0", "tactile", "truth", "smg", "F3"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(-10**12, 10**12).map(str))


@st.composite
def scenario_text(draw) -> bytes:
    """A bundled scenario's text with random mutations, or noise."""
    base = diagram_path(draw(st.sampled_from(BUNDLED))).read_text()
    lines = base.splitlines()
    for _ in range(draw(st.integers(0, 3))):
        kind = draw(st.sampled_from(["set", "set", "set", "delete", "unknown", "duplicate",
                                     "truncate", "tab", "bracket"]))
        if kind == "set":
            path = draw(st.sampled_from(FIELDS)).split(".")
            value = draw(YAML_VALUE)
            block = [f"{'  ' * k}{part}:" for k, part in enumerate(path[:-1])]
            lines += block + [f"{'  ' * (len(path) - 1)}{path[-1]}: {value}"]
        elif kind == "delete" and lines:
            del lines[draw(st.integers(0, len(lines) - 1))]
        elif kind == "unknown":
            lines.append(f"{draw(st.sampled_from(['fd', 'controler', 'object.size']))}: 1")
        elif kind == "duplicate" and lines:
            lines.append(draw(st.sampled_from(lines)))
        elif kind == "truncate":
            text = "\n".join(lines)
            lines = text[:draw(st.integers(0, len(text)))].splitlines()
        elif kind == "tab":
            lines.append("\tcontroller: {f_d: 1}")
        else:
            lines.append("initial: {tip1: [0.0, 0.0")
    text = "\n".join(lines) + "\n"
    if draw(st.integers(0, 19)) == 0:
        return draw(st.binary(min_size=1, max_size=200))
    return text.encode()


def spec_text(draw) -> str:
    """A sweep spec that, when valid, runs in seconds."""
    samples = draw(st.sampled_from(["1", "0", "-1", "2", "abc", "1000000000"]))
    duration = draw(st.sampled_from(["0.01", "0", "-1", ".nan"]))
    extra = draw(st.sampled_from(["", "grid:\n  object: [cube, pyramid]\n",
                                  "monte_carlo:\n  f_d: [5.0, 1.0]\n", "plant_time_step: .inf\n",
                                  "base: no_such\n", "samples: 3\n"]))
    return f"base: sim_cube\nduration: {duration}\nmonte_carlo:\n  samples: {samples}\n{extra}"


@st.composite
def case(draw, tmp):
    """(argv, files to write) of one fuzz case."""
    words = draw(st.sampled_from(sorted(COMMANDS)))
    parser = COMMANDS[words]
    argv, files = list(words), {}
    long_running = words in {("reproduce",), ("hardware",), ("tactile", "train"),
                             ("tactile", "tune")}
    for action in parser._actions:
        flags = action.option_strings
        if set(flags) & LEFT_OUT or action.dest in ("help", "debug"):
            continue
        if flags and not draw(st.booleans()):
            if flags[0] in ALWAYS:
                argv += [flags[0], ALWAYS[flags[0]]]
            continue
        name = flags[0] if flags else action.dest
        values = draw(values_of(action, name, tmp, files, long_running))
        if values is None:
            continue
        argv += ([name] if flags else []) + values
    return argv, files


@st.composite
def values_of(draw, action, name, tmp, files, long_running):
    if isinstance(action, (argparse._StoreTrueAction, argparse._StoreFalseAction)):
        return []
    count = action.nargs if isinstance(action.nargs, int) else (
        draw(st.integers(1, 3)) if action.nargs in ("+", "*") else 1)

    def one():
        if action.choices is not None and draw(st.integers(0, 3)) > 0:
            return str(draw(st.sampled_from(list(action.choices))))
        if name in ("scenario",):
            kind = draw(st.sampled_from(["file", "file", "bundled", "missing", "folder"]))
            if kind == "file":
                files["scenario.yaml"] = draw(scenario_text())
                return str(tmp / "scenario.yaml")
            if kind == "bundled":
                return draw(st.sampled_from(BUNDLED))
            return str(tmp / "nope.yaml") if kind == "missing" else str(tmp)
        if name == "spec":
            files["spec.yaml"] = spec_text(draw).encode()
            return draw(st.sampled_from([str(tmp / "spec.yaml"), str(tmp / "nope.yaml"),
                                         str(tmp)]))
        if name == "--set":
            return f"{draw(st.sampled_from(FIELDS + ['fd', 'controller.x']))}=" \
                   f"{draw(YAML_VALUE)}"
        if name in ("--json", "--plot"):
            return str(tmp / draw(st.sampled_from(["out.json", "out.png", "out.txt", "missing/o",
                                                   "", "sub"])))
        if name == "--out":
            if long_running:
                return draw(st.sampled_from(["/proc/out", str(tmp / "missing" / "x" / "y")]))
            return str(tmp / draw(st.sampled_from(["out", "out.pt", "sub", "missing/x/y"])))
        if name in ("--data", "--weights", "--params", "--hardware-config", "--camera"):
            files["junk.bin"] = draw(st.binary(max_size=64))
            return draw(st.sampled_from([str(tmp / "junk.bin"), str(tmp / "nope"), str(tmp),
                                         "0", ""]))
        if name == "--lcm-url":
            if long_running:
                return draw(st.sampled_from(["bogus://x", "", "memq"]))
            return draw(st.sampled_from(["memq://", "bogus://x", "", "memq"]))
        if name == "--scheduler":
            return draw(st.sampled_from(["bogus", "tcp://", ""]))
        if name == "--pulses":
            return draw(st.sampled_from(["0.001:1:0.002", "1:2", "a:b:c", "-1:1:1", "0:inf:1"]))
        kind = getattr(action.type, "__name__", "")
        if kind == "int":
            return draw(INT_TEXT)
        if kind in ("float", "positive_seconds", "positive_number", "nonnegative_number"):
            return draw(NUMBER_TEXT)
        return draw(st.sampled_from(["1", "2", "x", "", "default", "paper"]))

    return [one() for _ in range(count)]


class CaseTimeout(Exception):
    pass


def _timeout(signum, frame):
    raise CaseTimeout(f"no exit within {CASE_TIMEOUT_S} s")


@pytest.mark.slow
@settings(max_examples=FUZZ_CASES, deadline=None, derandomize=True, database=None,
          suppress_health_check=list(HealthCheck), print_blob=True)
@given(data=st.data())
def test_every_command_runs_or_stops_in_one_line(tmp_path_factory, data):
    tmp = tmp_path_factory.mktemp("case")
    (tmp / "sub").mkdir()
    argv, files = data.draw(case(tmp))
    for name, content in files.items():
        (tmp / name).write_bytes(content)
    out, err = io.StringIO(), io.StringIO()
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    previous = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(CASE_TIMEOUT_S)
    cwd = os.getcwd()
    os.chdir(tmp)  # default output folders (a sweep's sweep_<spec>) land in the case's folder
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = main(argv)
    finally:
        os.chdir(cwd)
        signal.alarm(0)
        signal.signal(signal.SIGALRM, previous)
        for s, handler in handlers.items():
            signal.signal(s, handler)
    stderr = err.getvalue()
    lines = [line for line in stderr.strip().splitlines()
             if not line.startswith(PROGRESS_PREFIX)]
    assert "Traceback" not in stderr, (argv, stderr)
    assert " failed: " not in stderr or "--debug shows where" not in stderr, (argv, stderr)
    assert code in (0, 1, 2), (argv, code, stderr)
    if code == 2:
        assert len(lines) == 1 and lines[0].startswith("pinch-drake: error: "), (argv, stderr)
    elif code == 1:
        assert 1 <= len(lines) <= 2 and all(
            line.startswith(("pinch-drake: ", "FAIL: ")) for line in lines), (argv, stderr)


def test_the_fuzz_reaches_every_command_and_field():
    """The strategies know every subcommand and every scenario field (a new one is fuzzed)."""
    assert {("simulate",), ("verify-passivity",), ("sweep",), ("tactile", "collect")} <= \
        set(COMMANDS)
    assert {"controller.f_d", "plant.time_step", "tactile.weights", "phases.closing_q",
            "perturbation.pulses", "object.shape"} <= set(FIELDS)
