"""The deploy path end to end over udpm://...?ttl=0, in a network namespace this test creates
(needs root: `unshare -n`, then loopback up and the multicast route on it; skipped elsewhere).

`fake-hand` and `hardware` run as separate processes on the cube grasp while `lcm-logger` records
the bus; then the hand's side of the recording is replayed with `lcm-logplayer` into a second
`hardware` process, whose commands are compared with the recorded ones (matched by status_seq).
Both run at --real-time-rate 0.5: this 2-core machine is shared and cannot hold the two loops at
1 kHz of wall time (benchmarks/bench_hardware_loop.py measures that).
"""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import lcm
import numpy as np
import pytest

from pinch_drake.hardware.lcmtypes import hand_command_t
from pinch_drake.hardware.protocol import MODE_HOLD, MODE_TORQUE

BIN = Path(sys.executable).parent
LCM_BIN = Path(lcm.__file__).parent.parent / "bin"  # the binaries, not their Python wrappers
RATE = 0.5
HAND_SECONDS, CONTROLLER_SECONDS = 8.0, 6.5
RAMP_TICKS = 30  # after a hold the torques ramp up again at the rate limit (<= 27 ticks)

SCRIPT = """
set -e
trap 'kill $(jobs -p) 2> /dev/null || true' EXIT
ip link set lo up
ip route add 224.0.0.0/4 dev lo
cd {out}
{lcm_bin}/lcm-logger -q session.lcmlog & LOGGER=$!
{bin}/pinch-drake fake-hand sim_cube --duration {hand} --real-time-rate {rate} \
    --json fake_hand.json > fake_hand.txt 2>&1 & HAND=$!
sleep 1
{bin}/pinch-drake hardware sim_cube --duration {controller} --real-time-rate {rate} \
    --json hardware.json > hardware.txt 2>&1
wait $HAND
kill -INT $LOGGER; wait $LOGGER || true
{lcm_bin}/lcm-logger -q replay.lcmlog & LOGGER=$!
{bin}/pinch-drake hardware sim_cube --duration {controller} --real-time-rate {rate} \
    --json replay.json > replay.txt 2>&1 & REPLAY=$!
sleep 4
{lcm_bin}/lcm-logplayer -e 'HAND_STATUS|TACTILE_POSE_.*' session.lcmlog
wait $REPLAY
kill -INT $LOGGER; wait $LOGGER || true
"""


def _can_make_namespaces() -> bool:
    return (os.geteuid() == 0 and shutil.which("unshare") and shutil.which("ip")
            and subprocess.run(["unshare", "-n", "true"]).returncode == 0)


pytestmark = pytest.mark.skipif(not _can_make_namespaces(),
                                reason="needs root to create a network namespace")


@pytest.fixture(scope="module")
def session(tmp_path_factory):
    out = tmp_path_factory.mktemp("deploy")
    script = SCRIPT.format(out=out, bin=BIN, lcm_bin=LCM_BIN, rate=RATE, hand=HAND_SECONDS,
                           controller=CONTROLLER_SECONDS)
    env = dict(os.environ, OMP_NUM_THREADS="1")
    subprocess.run(["unshare", "-n", "bash", "-c", script], check=True, timeout=120, env=env)
    return out


def commands(path: Path) -> tuple[dict[int, np.ndarray], set[int]]:
    """Torque-mode commands of a log by the status they were computed from (first of each), and
    the status seqs of those sent while ramping up from zero torque: at the start and after a
    hold."""
    out, ramping, last_hold = {}, set(), None
    for event in lcm.EventLog(str(path), "r"):
        if event.channel != "HAND_COMMAND":
            continue
        msg = hand_command_t.decode(event.data)
        if last_hold is None:
            last_hold = msg.seq  # the first command starts from zero torque
        if msg.mode == MODE_HOLD:
            last_hold = msg.seq
        elif msg.mode == MODE_TORQUE and msg.status_seq not in out:
            out[msg.status_seq] = np.asarray(msg.torque)
            if msg.seq - last_hold <= RAMP_TICKS:
                ramping.add(msg.status_seq)
    return out, ramping


def test_fake_hand_and_controller_processes_reach_the_equilibrium(session):
    hand = json.loads((session / "fake_hand.json").read_text())
    print("fake hand:", {k: hand[k] for k in ("converged", "settle_time_s", "force_error_rel",
                                              "parallel_angle_deg", "beta_residual_deg",
                                              "contact_lost_at_s", "failed_criteria",
                                              "command_counts")})
    assert hand["converged"], hand["failed_criteria"]
    # (contact_lost_at_s may be a few ms: before the first command the hand holds its initial
    # posture with zero torque and the pressed-in tips spring off; the controller closes them.)
    assert hand["command_counts"]["accepted"] > 1000
    controller = json.loads((session / "hardware.json").read_text())
    for key in ("rate_hz", "jitter_ms", "missed_deadlines", "safety_events"):
        assert key in controller
    assert controller["safety_events"][0]["reason"] == "ok"
    assert controller["status_counts"]["rejected"] == 0


def test_replayed_session_reproduces_the_command_stream(session):
    (recorded, ramp_1), (replayed, ramp_2) = (commands(session / "session.lcmlog"),
                                              commands(session / "replay.lcmlog"))
    common = sorted(set(recorded) & set(replayed))
    assert len(common) > 0.5 * len(recorded)
    steady = [s for s in common if s not in ramp_1 | ramp_2]
    difference = {name: max(np.max(np.abs(recorded[s] - replayed[s])) for s in seqs)
                  for name, seqs in (("all", common), ("steady", steady))}
    scale = max(np.max(np.abs(recorded[s])) for s in common)
    print(f"replay: {len(common)} commands matched by status_seq, max |torque difference| "
          f"{difference['all']:.2e} N m; {len(steady)} outside the ramps from zero torque at the "
          f"start and after a stale-status hold (whose timing is the machine's): {difference['steady']:.2e} N m (largest torque "
          f"{scale:.2f} N m)")
    assert len(steady) > 0.5 * len(common)
    assert difference["steady"] < 0.05 * scale
