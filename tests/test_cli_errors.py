"""Bad input and interruptions as a user meets them (issue 15, section 1): each ends in one line
naming the file, field or option, with the documented exit code (2 bad input, 1 a failed run,
130 interrupted), no traceback, and no output file left behind. In process (cli.main) where a
process is not what is tested."""

import contextlib
import io
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pinch_drake.cli import main

EXIT_USER_ERROR, EXIT_FAILED, EXIT_INTERRUPTED = 2, 1, 130


def run(*argv):
    """(exit code, stdout, stderr) of cli.main."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(list(argv))
    return code, out.getvalue(), err.getvalue()


def one_line(argv, code, *names):
    got, out, err = run(*argv)
    lines = err.strip().splitlines()
    assert got == code, err
    assert "Traceback" not in err and len(lines) == 1, err
    assert lines[0].startswith("pinch-drake: ")
    for name in names:
        assert name in lines[0], lines[0]
    return lines[0]


# --- scenario files that are not well-formed ----------------------------------------------------

@pytest.mark.parametrize("text, names", [
    ("controller:\n  f_d: [4.0\n", ("not valid YAML", "line")),
    ("controller:\n  f_d: 4.0\ncontroller:\n  f_d: 5.0\n", ("controller", "given twice")),
    ("controller:\n  f_d: 4.0\n  f_d: 5.0\n", ("f_d", "given twice")),
    ("- just\n- a list\n", ("mapping",)),
    ("controller: 3\n", ("controller",)),
])
def test_malformed_scenario_yaml_is_one_line(tmp_path, text, names):
    path = tmp_path / "bad.yaml"
    path.write_text(text)
    one_line(["simulate", str(path), "--duration", "0.01"], EXIT_USER_ERROR, "bad.yaml", *names)


def test_a_binary_file_as_the_scenario_is_one_line(tmp_path):
    path = tmp_path / "noise.yaml"
    path.write_bytes(bytes(range(256)) * 4)
    one_line(["simulate", str(path)], EXIT_USER_ERROR, "noise.yaml", "not a text file")


def test_a_folder_as_the_scenario_is_one_line(tmp_path):
    one_line(["simulate", str(tmp_path)], EXIT_USER_ERROR, str(tmp_path), "folder")


# --- --set ----------------------------------------------------------------------------------------

@pytest.mark.parametrize("item, names", [
    ("controller.fd=6", ("controller.fd=6", "no field 'fd'")),
    ("controller.f_d=-1", ("controller.f_d", "must be a positive force")),
    ("controller.f_d=abc", ("controller.f_d", "wrong type")),
    ("controller.f_d", ("KEY=VALUE",)),
    ("contact_frames=camera", ("contact_frames", "choose from")),
    ("initial.q=[1, 2]", ("initial.q", "needs 8")),
])
def test_bad_overrides_are_one_line(item, names):
    one_line(["simulate", "sim_cube", "--set", item, "--duration", "0.01"], EXIT_USER_ERROR,
             *names)


def test_an_override_changes_the_run(tmp_path, capsys):
    out = tmp_path / "m.json"
    assert main(["simulate", "sim_cube", "--set", "controller.f_d=6", "--duration", "0.05",
                 "--json", str(out)]) == 0
    import json
    metrics = json.loads(out.read_text())
    assert max(metrics["grasp_force_N"]) > 4.5  # pressing towards 6 N, not the file's 4


# --- numbers that must be finite -----------------------------------------------------------------

@pytest.mark.parametrize("argv, option", [
    (["simulate", "--duration", "inf"], "--duration"),
    (["simulate", "--duration", "nan"], "--duration"),
    (["simulate", "--duration", "-1"], "--duration"),
    (["verify-passivity", "sim_cube", "--duration", "inf"], "--duration"),
    (["experiment", "payload", "--settle", "inf"], "--settle"),
    (["experiment", "payload", "--fd", "nan"], "--fd"),
    (["experiment", "perturbation", "--recovery-timeout", "inf"], "--recovery-timeout"),
    (["experiment", "frame-error", "--errors-deg", "inf", "0"], "--errors-deg"),
    (["sweep", "diagrams/sweeps/quick.yaml", "--workers", "0"], "--workers"),
    (["simulate", "--duration", "1e308"], "--duration"),  # finite, but a run that never ends
    (["hand-check", "--lcm-url", "memq://", "--wait", "1e308"], "--wait"),
    (["fake-hand", "--lcm-url", "memq://", "--duration", "1e7"], "--duration"),
    (["simulate", "--set", "duration=1e308"], "duration"),
    (["sweep", "diagrams/sweeps/quick.yaml", "--workers", "10000000000"], "--workers"),
    (["tactile", "tune", "--samples", "3", "--threads", "10000000000"], "--threads"),
    (["tactile", "tune", "--samples", "3", "--seed", "10000000000"], "--seed"),
    (["tactile", "collect", "--sensor", "1", "--samples", "3", "--seed", "-1", "--out", "x"],
     "--seed"),
])
def test_non_finite_or_negative_numbers_are_refused_before_any_work(argv, option):
    started = time.perf_counter()
    one_line(argv, EXIT_USER_ERROR, option)
    assert time.perf_counter() - started < 30  # refused, not run


def test_inf_in_a_scenario_field_is_refused():
    one_line(["simulate", "sim_cube", "--set", "duration=.inf"], EXIT_USER_ERROR, "duration")


# --- output paths, checked before the work --------------------------------------------------------

@pytest.mark.parametrize("option, name, message", [
    ("--json", "folder", "is a folder"),
    ("--json", "missing/m.json", "does not exist"),
    ("--json", "m.txt", "unknown file type"),
    ("--plot", "p.xyz", "unknown file type"),
    ("--html", "r.png", "unknown file type"),
])
def test_bad_output_paths_are_refused_before_the_run(tmp_path, option, name, message):
    (tmp_path / "folder").mkdir()
    started = time.perf_counter()
    one_line(["simulate", "sim_cube", option, str(tmp_path / name)], EXIT_USER_ERROR, option,
             message)
    assert time.perf_counter() - started < 30  # before the 30 s run
    assert sorted(p.name for p in tmp_path.iterdir()) == ["folder"]


def test_an_unwritable_output_folder_is_refused_before_the_run(tmp_path):
    """A file cannot be created in /proc, whatever the user's privileges (root included)."""
    one_line(["simulate", "sim_cube", "--json", "/proc/m.json"], EXIT_USER_ERROR, "--json",
             "cannot write")
    one_line(["reproduce", "--out", "/proc/pinch-drake-results", "--quick"], EXIT_USER_ERROR,
             "--out", "cannot write")


# --- sweeps -----------------------------------------------------------------------------------

def test_a_huge_sweep_is_refused_before_it_is_expanded(tmp_path):
    spec = tmp_path / "huge.yaml"
    spec.write_text("base: sim_cube\nmonte_carlo:\n  samples: 100000000\n  f_d: [1.0, 10.0]\n")
    started = time.perf_counter()
    one_line(["sweep", str(spec), "--out", str(tmp_path / "out")], EXIT_USER_ERROR, "huge.yaml",
             "100000000 runs", "--max-runs")
    assert time.perf_counter() - started < 10
    assert not (tmp_path / "out").exists()


def test_a_sweep_refused_by_the_lock_leaves_the_folder_as_it_was(tmp_path):
    from pinch_drake.sweep.runner import FolderLock

    out = tmp_path / "out"
    out.mkdir()
    (out / "spec.yaml").write_text("the running sweep's spec\n")
    spec = tmp_path / "other.yaml"
    spec.write_text("base: sim_cube\nmonte_carlo:\n  samples: 2\n")
    holder = subprocess.Popen([sys.executable, "-c", (
        "import sys, time; from pinch_drake.sweep.runner import FolderLock\n"
        f"with FolderLock({str(out)!r}):\n    print('locked', flush=True); time.sleep(60)\n")],
        stdout=subprocess.PIPE, text=True)
    try:
        assert holder.stdout.readline().strip() == "locked"
        one_line(["sweep", str(spec), "--out", str(out)], EXIT_USER_ERROR, "another sweep")
        assert (out / "spec.yaml").read_text() == "the running sweep's spec\n"
        assert not (out / "runs").exists()
    finally:
        holder.kill()
        holder.wait()
    with FolderLock(out), FolderLock(out):  # re-entrant in one process
        pass


@pytest.mark.slow
def test_workers_die_with_a_killed_coordinator(tmp_path):
    """SIGKILL of the sweep's process: its pool workers get SIGTERM from the kernel
    (PR_SET_PDEATHSIG) instead of waiting on their pipe forever."""
    spec = tmp_path / "spec.yaml"
    spec.write_text("base: sim_cube\nduration: 30.0\nmonte_carlo:\n  samples: 2\n")
    coordinator = subprocess.Popen([sys.executable, "-m", "pinch_drake.cli", "sweep", str(spec),
                                    "--workers", "1", "--out", str(tmp_path / "out")],
                                   stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    try:
        workers = []
        deadline = time.monotonic() + 60
        while not workers and time.monotonic() < deadline:
            time.sleep(0.5)
            workers = _children(coordinator.pid)
        assert workers, "no worker process started"
    finally:
        coordinator.kill()
        coordinator.wait()
    deadline = time.monotonic() + 20
    while any(_alive(pid) for pid in workers) and time.monotonic() < deadline:
        time.sleep(0.2)
    assert not any(_alive(pid) for pid in workers)


def _children(pid: int) -> list[int]:
    out = []
    for stat in Path("/proc").glob("[0-9]*/stat"):
        try:
            fields = stat.read_text().rsplit(")", 1)[1].split()
        except OSError:
            continue
        if int(fields[1]) == pid and "spawn_main" in (stat.parent / "cmdline").read_text():
            out.append(int(stat.parent.name))
    return out


def _alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


# --- Ctrl-C --------------------------------------------------------------------------------------

@pytest.mark.slow
def test_ctrl_c_during_simulate_ends_in_one_line_and_writes_nothing(tmp_path):
    out = tmp_path / "m.json"
    process = subprocess.Popen([sys.executable, "-m", "pinch_drake.cli", "simulate", "sim_cube",
                                "--json", str(out)], stdout=subprocess.PIPE,
                               stderr=subprocess.PIPE, text=True)
    time.sleep(8)  # inside the 30 s run
    process.send_signal(signal.SIGINT)
    stdout, stderr = process.communicate(timeout=60)
    lines = stderr.strip().splitlines()
    assert process.returncode == EXIT_INTERRUPTED, stderr
    assert "Traceback" not in stderr and lines[-1].startswith("pinch-drake: interrupted"), stderr
    assert not out.exists() and list(tmp_path.iterdir()) == []


def test_a_data_set_too_small_to_split_is_one_line(capfd):
    """One press cannot give a training and a validation split (was a ZeroDivisionError)."""
    code = main(["tactile", "tune", "--samples", "1", "--trials", "1"])
    err = capfd.readouterr().err
    assert code == 2 and len(err.strip().splitlines()) == 1 and "at least 2" in err, err


@pytest.mark.parametrize("argv, option", [
    (["tactile", "tune", "--samples", "3", "--trials", "1", "--json", "."], "--json"),
    (["tactile", "evaluate", "--sensor", "1", "--samples", "3", "--plot", "fig.xyz"], "--plot"),
    (["tactile", "train", "--sensor", "1", "--data", ".", "--out", "w.json"], "--out"),
    (["tactile", "finetune", "--sensor", "1", "--data", ".", "--out", "no/such/w.pt"], "--out"),
])
def test_tactile_outputs_are_checked_before_any_work(argv, option):
    """Fuzz finding: tune --json naming a folder failed after the trials (IsADirectoryError)."""
    started = time.perf_counter()
    one_line(argv, EXIT_USER_ERROR, option)
    assert time.perf_counter() - started < 30

