"""Running a sweep: each run in a worker process (a local pool or a Dask cluster), each finished
run's record saved at once by the coordinating process, so a stopped sweep resumes where it was.

A record is ``OUT/runs/<run_id>.json``, written atomically (output.write_json): a run either has
a complete record or none. Resuming skips every run that has one and repeats none of them; a lock
on ``OUT/.lock`` keeps two sweeps from writing the same folder at once. A process pool of its
own (concurrent.futures, or Dask's cluster for more than one machine) because a run holds a
Drake diagram that cannot be pickled: each worker builds its own from the run's scenario.
"""

from __future__ import annotations

import fcntl
import json
import multiprocessing
import os
import sys
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Iterable, Iterator

from pinch_drake.output import UserError, write_json
from pinch_drake.sweep.spec import RunTask, polytope_seed

STATUSES = ("converged", "not_converged", "contact_lost", "diverged", "error")
FAILED = ("contact_lost", "diverged", "error")  # the run itself broke down
TIMING_KEYS = ("wall_time_s", "real_time_factor")


class SweepError(RuntimeError):
    """The sweep could not go on (a worker died, the cluster failed); finished runs are saved."""


def run_one(task: RunTask) -> dict:
    """Simulates one run and returns its record: ``status`` (one of STATUSES), the figures of
    analysis.metrics.compute_metrics (``metrics``; None when the run broke down before
    the end) except the wall-clock ones, which are in ``timing``, and ``error`` (why, or None)."""
    from pydrake.common.yaml import yaml_load_typed

    from pinch_drake.analysis.metrics import compute_metrics
    from pinch_drake.scenario import Scenario
    from pinch_drake.simulation import SimulationError, simulate
    from pinch_drake.sweep.polytope import polytope_folder, write_polytope

    start = time.perf_counter()
    record = {"run_id": task.run_id, "params": task.params, "status": "error", "metrics": None,
              "error": None}
    try:
        scenario = yaml_load_typed(schema=Scenario, data=task.scenario_yaml)
        seed = polytope_seed(scenario.object.shape)
        if seed is not None:
            scenario.object.shape = str(write_polytope(seed, polytope_folder(task.objects_dir),
                                                       **task.polytope))
        metrics = compute_metrics(simulate(scenario, progress=False))
    except SimulationError as e:
        record.update(status="diverged", error=str(e))
    except Exception as e:  # recorded, never dropped: e.g. no IK solution for the start
        record.update(status="error", error=f"{type(e).__name__}: {str(e).strip()}")
    else:
        timing = {key: metrics.pop(key) for key in TIMING_KEYS}
        status = ("contact_lost" if metrics["contact_lost_at_s"] is not None else
                  "converged" if metrics["converged"] else "not_converged")
        record.update(status=status, metrics=metrics, timing=timing)
    record.setdefault("timing", {})["run_wall_time_s"] = time.perf_counter() - start
    return record


class RunStore:
    """The records of a sweep folder: one JSON file per finished run."""

    def __init__(self, out: Path):
        self.folder = Path(out) / "runs"
        self.folder.mkdir(parents=True, exist_ok=True)

    def finished(self) -> set[str]:
        return {p.stem for p in self.folder.glob("*.json") if not p.name.startswith(".")}

    def remove_partial_files(self) -> None:
        """Deletes what a writer killed mid-write left (write_atomically's hidden temp files)."""
        for p in self.folder.glob(".*"):
            p.unlink()

    def save(self, record: dict) -> None:
        write_json(str(self.folder / f"{record['run_id']}.json"), record)

    def load(self, run_ids: Iterable[str]) -> list[dict]:
        records = []
        for run_id in run_ids:
            path = self.folder / f"{run_id}.json"
            if path.is_file():
                try:
                    records.append(json.loads(path.read_text()))
                except json.JSONDecodeError as e:
                    raise UserError(f"{path}: not a run record ({e})") from None
        return records


class FolderLock:
    """An exclusive lock on ``OUT/.lock`` for the life of the sweep, taken before anything in the
    folder is written. Re-entrant within a process: a ``with`` inside one on the same folder
    (``run_sweep`` under ``cmd_sweep``'s) holds the same lock."""

    _held: dict = {}  # resolved lock path -> [open file, depth]

    def __init__(self, out: Path):
        self.path = (Path(out) / ".lock").resolve()

    def __enter__(self):
        held = FolderLock._held.get(self.path)
        if held is not None:
            held[1] += 1
            return self
        file = open(self.path, "w")
        try:
            fcntl.flock(file, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            file.close()
            raise UserError(f"--out {self.path.parent}: another sweep is writing to this "
                            f"folder") from None
        FolderLock._held[self.path] = [file, 1]
        return self

    def __exit__(self, *exc):
        held = FolderLock._held[self.path]
        held[1] -= 1
        if held[1] == 0:
            del FolderLock._held[self.path]
            fcntl.flock(held[0], fcntl.LOCK_UN)
            held[0].close()


def _die_with_parent(parent: int) -> None:
    """A pool worker's initializer: the kernel sends it SIGTERM when the coordinating process
    dies (prctl PR_SET_PDEATHSIG), so a killed sweep leaves no worker blocked on its pipe."""
    import ctypes
    import signal

    PR_SET_PDEATHSIG = 1
    libc = ctypes.CDLL(None, use_errno=True)
    libc.prctl(PR_SET_PDEATHSIG, signal.SIGTERM, 0, 0, 0)
    if os.getppid() != parent:  # the coordinator died before the call took effect
        os._exit(1)


def execute(tasks: list[RunTask], workers: int = 1,
            scheduler: str | None = None) -> Iterator[dict]:
    """The records of ``tasks`` in the order they finish: on a local process pool of
    ``workers`` processes, or on the Dask cluster whose scheduler is at ``scheduler``."""
    if not tasks:
        return
    if scheduler is not None:
        yield from _execute_dask(tasks, scheduler)
        return
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")  # inherited by the workers: one core each
    pool = ProcessPoolExecutor(max_workers=workers,
                               mp_context=multiprocessing.get_context("spawn"),
                               initializer=_die_with_parent, initargs=(os.getpid(),))
    try:
        futures = [pool.submit(run_one, task) for task in tasks]
        for future in as_completed(futures):
            try:
                yield future.result()
            except BrokenProcessPool:
                raise SweepError("a worker process died (killed, or crashed in a simulation); "
                                 "rerun the same command to resume") from None
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


def _execute_dask(tasks: list[RunTask], scheduler: str) -> Iterator[dict]:
    from distributed import Client, as_completed as dask_completed

    try:
        client = Client(scheduler, timeout=10)
    except (OSError, TimeoutError, ValueError) as e:
        raise UserError(f"--scheduler {scheduler}: cannot connect ({e})") from None
    try:
        futures = [client.submit(run_one, task, key=f"pinch-drake-run-{task.run_id}")
                   for task in tasks]
        for future in dask_completed(futures):
            try:
                yield future.result()
            except Exception as e:  # a worker lost, or the run's task failed on the cluster
                raise SweepError(f"Dask: {type(e).__name__}: {e}; rerun the same command to "
                                 f"resume") from None
            finally:
                future.release()
    finally:
        client.close()


def run_sweep(tasks: list[RunTask], out: Path, workers: int = 1, scheduler: str | None = None,
              progress: bool | None = None) -> dict:
    """Runs the tasks that have no record in ``out`` yet, saving each record as it arrives.

    Returns what this invocation did: ``skipped`` (already finished), ``ran`` (their ids, in
    the order they finished), ``wall_time_s`` and ``runs_per_s``.
    """
    from tqdm import tqdm

    store = RunStore(out)
    with FolderLock(out):
        store.remove_partial_files()
        done = store.finished()
        todo = [t for t in tasks if t.run_id not in done]
        show = sys.stderr.isatty() if progress is None else progress
        ran = []
        start = time.perf_counter()
        with tqdm(total=len(todo), unit="run", disable=not show) as bar:
            for record in execute(todo, workers, scheduler):
                store.save(record)
                ran.append(record["run_id"])
                bar.update(1)
        wall = time.perf_counter() - start
    return {"skipped": len(tasks) - len(todo), "ran": ran, "wall_time_s": wall,
            "runs_per_s": len(ran) / wall if ran else None}
