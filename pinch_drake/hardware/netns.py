"""The deploy path end to end on this machine: `fake-hand` and `hardware` processes over
udpm://...?ttl=0 inside a network namespace of their own (loopback up, multicast routed to it), so
nothing reaches or comes from the host's network. Needs root (``unshare -n``); used by
tests/test_hardware_e2e.py and benchmarks/bench_hardware_loop.py."""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
from pathlib import Path

BIN = Path(sys.executable).parent  # the venv's scripts, found without a PATH lookup

PREAMBLE = """set -e
trap 'kill $(jobs -p) 2> /dev/null || true' EXIT
ip link set lo up
ip route add 224.0.0.0/4 dev lo
"""


def can_make_namespaces() -> bool:
    """Root, ``unshare`` and ``ip`` available, and a namespace can be made."""
    return bool(os.geteuid() == 0 and shutil.which("unshare") and shutil.which("ip")
                and subprocess.run(["unshare", "-n", "true"]).returncode == 0)


def deploy_commands(hand: str, controller: str, hand_seconds: float, controller_seconds: float,
                    rate: float, lead_s: float, hand_options: str = "",
                    controller_options: str = "", wrap=lambda side: "") -> str:
    """Shell lines that start ``fake-hand HAND``, then after ``lead_s`` wall seconds run
    ``hardware CONTROLLER`` to its end and wait for the hand; both at ``rate``, each with its
    extra options (e.g. ``--fifo-priority 10 --cpu 1``) and behind ``wrap(side)`` (a command
    prefix, e.g. a profiler; side ``fake_hand`` or ``hardware``). They write ``fake_hand.json``
    and ``hardware.json``, and their printed summaries as ``.txt``, in the working directory."""
    run = f"{BIN}/pinch-drake"
    return (f"{wrap('fake_hand')}{run} fake-hand {hand} --duration {hand_seconds} "
            f"--real-time-rate {rate} {hand_options} --json fake_hand.json > fake_hand.txt 2>&1 "
            "& HAND=$!\n"
            f"sleep {lead_s}\n"
            f"{wrap('hardware')}{run} hardware {controller} --duration {controller_seconds} "
            f"--real-time-rate {rate} {controller_options} --json hardware.json > hardware.txt "
            "2>&1\n"
            "wait $HAND\n")


def run_in_namespace(script: str, cwd: Path, timeout: float | None = None) -> None:
    """Runs ``PREAMBLE + script`` with bash in a new network namespace, in ``cwd``, with one
    OpenMP thread per process; raises CalledProcessError (naming the script's outputs) on
    failure."""
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run(["unshare", "-n", "bash", "-c", PREAMBLE + script], cwd=cwd, check=True,
                   timeout=timeout, env=env)
