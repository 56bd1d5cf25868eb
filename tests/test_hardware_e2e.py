"""The deploy path end to end over udpm://...?ttl=0, in a network namespace this test creates
(pinch_drake.hardware.netns; needs root, skipped elsewhere).

`fake-hand` and `hardware` run as separate processes on two deployments: the cube grasp of the
default hand, while `lcm-logger` records the bus, and the Shadow Modular Grasper-like hand at the
paper's hardware gains (sim_smg_cube's hand side, hardware_smg's controller side, 10 N). The cube's
recording is then replayed with `lcm-logplayer` into a second `hardware` process, whose commands
are compared with the recorded ones (matched by status_seq); the SMG's equilibrium is compared
with the in-process simulation of the same scenario. The cube runs at --real-time-rate 0.5 and the SMG at 0.25: this
2-core machine is shared and cannot hold the two loops at 1 kHz of wall time
(benchmarks/bench_hardware_loop.py measures that).
"""

import dataclasses as dc
import json
import os
from pathlib import Path

import lcm
import numpy as np
import pytest

from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.hardware.lcmtypes import hand_command_t
from pinch_drake.hardware.netns import BIN, can_make_namespaces, deploy_commands, run_in_namespace
from pinch_drake.control.modes import MODE_HOLD, MODE_TORQUE
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate

LCM_BIN = Path(lcm.__file__).parent.parent / "bin"  # the binaries, not their Python wrappers
RATE = 0.5
LEAD_S = 1.0  # wall seconds the fake hand runs alone before the controller starts
RAMP_TICKS = 30  # after a hold the torques ramp up again at the rate limit (<= 27 ticks)
# Each process on a core of its own under SCHED_FIFO (root is needed for the namespace anyway):
# under CFS, with the machine shared, each loses up to 15 % of its ticks. (The rolling angles no
# longer depend on that: they integrate joint displacements, not v dt.)
CPUS = sorted(os.sched_getaffinity(0))
PINNED = {"fake_hand": CPUS[-1], "hardware": CPUS[0]}
OPTIONS = {side: f"--fifo-priority 10 --cpu {cpu}" for side, cpu in PINNED.items()}


@dc.dataclass(frozen=True)
class Deployment:
    hand: str  # the fake hand's scenario
    controller: str  # the controller side's scenario
    hand_seconds: float
    controller_seconds: float
    record: bool = False  # record the session, then replay it into a second controller
    rate: float = RATE  # --real-time-rate of both processes


DEPLOYMENTS = {"cube": Deployment("sim_cube", "sim_cube", 8.0, 6.5, record=True),
               # A quarter of real time: the SMG's fake hand (three fingers, 10 N) is the
               # slower to step.
               "smg": Deployment("sim_smg_cube", "hardware_smg", 8.0, 6.5, rate=0.25)}
SMG_IN_PROCESS_SECONDS = 4.0  # sim_smg_cube settles in 2.9 s in process

RECORD = """
{lcm_bin}/lcm-logger -q session.lcmlog & LOGGER=$!
{deploy}
kill -INT $LOGGER; wait $LOGGER || true
{lcm_bin}/lcm-logger -q replay.lcmlog & LOGGER=$!
{bin}/pinch-drake hardware {controller} --duration {controller_seconds} --real-time-rate {rate} \
    --json replay.json > replay.txt 2>&1 & REPLAY=$!
sleep 4
{lcm_bin}/lcm-logplayer -e 'HAND_STATUS|TACTILE_POSE_.*' session.lcmlog
wait $REPLAY
kill -INT $LOGGER; wait $LOGGER || true
"""

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module", autouse=True)
def network_namespaces():
    """These tests make their own network namespace: without the privilege they fail, saying so
    (a skipped end-to-end test would pass unseen)."""
    if not can_make_namespaces():
        pytest.fail("the end-to-end tests need root (or CAP_SYS_ADMIN) to create a network "
                    "namespace; .ci/run runs them as root")


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    """deployed(name) -> the folder of that deployment's outputs, run once per module."""
    done = {}

    def run(name: str) -> Path:
        if name not in done:
            d = DEPLOYMENTS[name]
            out = tmp_path_factory.mktemp(name)
            script = deploy_commands(d.hand, d.controller, d.hand_seconds, d.controller_seconds,
                                     d.rate, LEAD_S, OPTIONS["fake_hand"], OPTIONS["hardware"])
            if d.record:
                script = RECORD.format(lcm_bin=LCM_BIN, bin=BIN, deploy=script, **dc.asdict(d))
            run_in_namespace(script, out, timeout=120)
            done[name] = out
        return done[name]

    return run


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


FIGURES = ("converged", "settle_time_s", "grasp_force_N", "force_error_rel", "parallel_angle_deg",
           "beta_residual_deg", "final_joint_speed_max", "failed_criteria")


@pytest.mark.parametrize("name", DEPLOYMENTS)
def test_fake_hand_and_controller_processes_reach_the_equilibrium(deployed, name):
    out = deployed(name)
    hand = json.loads((out / "fake_hand.json").read_text())
    first_ok = next(e["t_s"] for e in hand["safety_events"] if e["reason"] == "ok")
    print(f"{name} fake hand:", {k: hand[k] for k in FIGURES + ("contact_lost_at_s",
                                                               "command_counts")},
          f"first command obeyed at {first_ok:.3f} s")
    assert hand["converged"], hand["failed_criteria"]
    # (contact_lost_at_s may be a few ms: before the first command the hand holds its initial
    # posture with zero torque and the pressed-in tips spring off; the controller closes them.)
    assert hand["command_counts"]["accepted"] > 1000
    controller = json.loads((out / "hardware.json").read_text())
    for key in ("rate_hz", "jitter_ms", "missed_deadlines", "safety_events"):
        assert key in controller
    assert controller["safety_events"][0]["reason"] == "ok"
    assert controller["status_counts"]["rejected"] == 0
    assert controller["scenario"] == DEPLOYMENTS[name].controller
    for side, loop in (("fake_hand", hand["loop"]), ("hardware", controller)):
        assert loop["scheduling"] == {"policy": "fifo", "priority": 10, "cpus": [PINNED[side]]}


def test_smg_deploy_meets_the_criteria_the_in_process_simulation_meets(deployed):
    """The same scenario simulated in this process (plant step 0.1 ms, no wire) and through the
    deploy path (1 ms, over LCM, starting later from a held posture): both converged by the same
    criteria, to the same grasp force (10 N, measured in each plant's contact results)."""
    hand = json.loads((deployed("smg") / "fake_hand.json").read_text())
    in_process = compute_metrics(simulate(load_scenario("sim_smg_cube"), SMG_IN_PROCESS_SECONDS,
                                          progress=False))
    print("smg in process:", {k: in_process[k] for k in FIGURES})
    assert in_process["converged"] and hand["converged"]
    assert in_process["failed_criteria"] == hand["failed_criteria"] == []
    f_d = load_scenario("hardware_smg").controller.f_d
    assert np.allclose(hand["grasp_force_N"], f_d, rtol=0.02)
    assert np.allclose(in_process["grasp_force_N"], hand["grasp_force_N"], rtol=0.01)


def test_replayed_session_reproduces_the_command_stream(deployed):
    session = deployed("cube")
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
          f"start and after a stale-status hold (whose timing is the machine's): "
          f"{difference['steady']:.2e} N m (largest torque {scale:.2f} N m)")
    assert len(steady) > 0.5 * len(common)
    assert difference["steady"] < 0.05 * scale
