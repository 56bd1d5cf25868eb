"""The deploy path end to end over udpm://...?ttl=0, in network namespaces this test creates
(pinch_drake.hardware.netns; needs root, skipped elsewhere). Slow: each session runs processes for
tens of seconds.

`fake-hand` and `hardware` run as separate processes on two deployments: the cube grasp of the
default hand, while `lcm-logger` records the bus, and the Shadow Modular Grasper-like hand at the
paper's hardware gains (sim_smg_cube's hand side, hardware_smg's controller side, 10 N). The cube's
recording is then replayed with `lcm-logplayer` into a second `hardware` process, whose commands
are compared with the recorded ones (matched by status_seq); the SMG's equilibrium is compared
with the in-process simulation of the same scenario. The cube runs at --real-time-rate 0.5 and
the SMG at 0.25: this 2-core machine is shared and cannot hold the two loops at 1 kHz of wall
time (benchmarks/bench_hardware_loop.py measures that).

The faults session stalls the controller's process for 20 ms (SIGSTOP, SIGCONT) in the middle of
the cube grasp, then publishes an e-stop with `pinch-drake estop` and starts a listener after it;
the counts session feeds the controller from a hand driver (tests/broken_hand.py) that adds
invalid, duplicated and replayed statuses; the hand-check sessions run `pinch-drake hand-check`
against `fake-hand` and against tests/broken_hand.py with defects.
"""

import dataclasses as dc
import json
import os
import sys
from pathlib import Path

import lcm
import numpy as np
import pytest

from broken_hand import DEFECTS
from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_command_t, hand_status_t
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
    lead_s: float = LEAD_S  # wall seconds the fake hand runs alone before the controller starts


DEPLOYMENTS = {"cube": Deployment("sim_cube", "sim_cube", 8.0, 6.5, record=True),
               # A quarter of real time: the SMG's fake hand (three fingers, 10 N) is the
               # slower to step.
               # Its guard time (0.2 hand s) is 0.8 wall s at that rate: a 1 s lead let the
               # controller start inside it on some runs (commands rejected, beta phi 0.92 deg
               # at the end instead of 0.01-0.14); 3 s starts it after.
               "smg": Deployment("sim_smg_cube", "hardware_smg", 8.0, 6.5, rate=0.25,
                                 lead_s=3.0)}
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
URL = "udpm://239.255.76.67:7667?ttl=0"
TESTS = Path(__file__).resolve().parent
CONFIG = HardwareConfig()


@pytest.fixture(scope="module")
def deployed(tmp_path_factory):
    """deployed(name) -> the folder of that deployment's outputs, run once per module."""
    done = {}

    def run(name: str) -> Path:
        if name not in done:
            d = DEPLOYMENTS[name]
            out = tmp_path_factory.mktemp(name)
            script = deploy_commands(d.hand, d.controller, d.hand_seconds, d.controller_seconds,
                                     d.rate, d.lead_s, OPTIONS["fake_hand"],
                                     OPTIONS["hardware"])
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
    # No command is obeyed from the statuses that waited for the controller: before its first
    # command there are only decisions that send nothing (no_status) or hold (the status that
    # waited is stale; contact frames not yet valid; an overrun of the controller's own start-up
    # on a loaded machine), then commands follow. Which of them appear is the machine's timing.
    events = [e["reason"] for e in controller["safety_events"]]
    assert "ok" in events, events[:5]
    first_ok = events.index("ok")
    assert 0 < first_ok < 10, events[:10]
    assert set(events[:first_ok]) <= {"no_status", "stale_status", "no_contact_frames",
                                      "overrun"}, events[:10]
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


# -- faults: a stalled controller, an e-stop, a process started after it ------------------------

FAULT_RATE = 0.5
STALL_S = 0.02
FAULTS = """
{lcm_bin}/lcm-logger -q session.lcmlog & LOGGER=$!
{bin}/pinch-drake fake-hand sim_cube --duration 16 --real-time-rate {rate} {hand_options} \
    --json fake_hand.json > fake_hand.txt 2>&1 & HAND=$!
sleep 1
{bin}/pinch-drake hardware sim_cube --duration 9 --real-time-rate {rate} {controller_options} \
    --json hardware.json > hardware.txt 2>&1 & CTRL=$!
until grep -q "waiting for the hand" hardware.txt; do sleep 0.1; done
sleep 5
echo $EPOCHREALTIME > stall.txt; kill -STOP $CTRL; sleep {stall}; kill -CONT $CTRL
echo $EPOCHREALTIME >> stall.txt
sleep 3
{bin}/pinch-drake estop --reason e2e > estop.txt
sleep 0.5
{python} {tests}/estop_listener.py --lcm-url {url} > listener.json
wait $CTRL
wait $HAND
kill -INT $LOGGER; wait $LOGGER || true
"""


def decode_log(path: Path):
    """Commands and statuses of an LCM log, in log order: (commands, {status seq: status})."""
    commands, statuses = [], {}
    for event in lcm.EventLog(str(path), "r"):
        if event.channel == "HAND_COMMAND":
            commands.append(hand_command_t.decode(event.data))
        elif event.channel == "HAND_STATUS":
            msg = hand_status_t.decode(event.data)
            statuses.setdefault(msg.seq, msg)
    return commands, statuses


@pytest.fixture(scope="module")
def faults(tmp_path_factory):
    out = tmp_path_factory.mktemp("faults")
    run_in_namespace(FAULTS.format(lcm_bin=LCM_BIN, bin=BIN, python=sys.executable, tests=TESTS,
                                   url=URL, rate=FAULT_RATE, stall=STALL_S,
                                   hand_options=OPTIONS["fake_hand"],
                                   controller_options=OPTIONS["hardware"]), out, timeout=180)
    commands, statuses = decode_log(out / "session.lcmlog")
    stall = [float(x) for x in (out / "stall.txt").read_text().split()]
    estop_utime = int((out / "estop.txt").read_text().split("utime ")[1].split(";")[0])
    return {"out": out, "commands": commands, "statuses": statuses, "stall": stall,
            "estop_utime": estop_utime,
            "controller": json.loads((out / "hardware.json").read_text()),
            "listener": json.loads((out / "listener.json").read_text())}


def test_no_obeyed_command_is_computed_from_a_status_older_than_the_stale_limit(faults):
    """Over the wire, by the two processes' own stamps: every command that is not a HOLD went out
    at most stale_status (in hand time) after the status it names was stamped, the first ones
    included."""
    commands = [m for m in faults["commands"] if m.utime < faults["estop_utime"]]
    statuses = faults["statuses"]
    obeyed = [m for m in commands if m.mode not in (MODE_HOLD, hand_command_t.MODE_NONE)]
    # The logger is a third process on a UDP socket: under load it can miss a datagram that both
    # sides received (measured: 116 of 16001 statuses at load 4.5, while the hand lost no command).
    # Commands naming an unlogged status cannot be judged; they must stay a small minority.
    judged = [m for m in obeyed if m.status_seq in statuses]
    assert len(judged) >= 0.98 * len(obeyed), (len(judged), len(obeyed))
    ages = [(m.utime - statuses[m.status_seq].utime) * 1e-6 * FAULT_RATE for m in judged]
    first = next(k for k, m in enumerate(commands) if m.mode != hand_command_t.MODE_NONE)
    first_age = (commands[first].utime - faults["statuses"][commands[first].status_seq].utime) \
        * 1e-6 * FAULT_RATE
    print(f"{len(ages)} obeyed commands: status age max {max(ages) * 1e3:.2f} ms, p99 "
          f"{np.percentile(ages, 99) * 1e3:.2f} ms of hand time (limit "
          f"{CONFIG.stale_status * 1e3:g} ms); the first command (mode "
          f"{commands[first].mode}) named a status {first_age * 1e3:.1f} ms old")
    assert len(ages) > 1000
    assert commands[first].mode == MODE_HOLD
    assert max(ages) <= CONFIG.stale_status


def test_a_stalled_controller_holds_counts_the_overrun_and_resumes_from_the_held_torque(faults):
    stop, cont = faults["stall"]
    commands = faults["commands"]
    # The stall: the longest silence of the controller between SIGSTOP and SIGCONT.
    window = [k for k, m in enumerate(commands) if stop - 0.002 <= m.utime * 1e-6 <= cont + 0.002]
    k = max(window[1:], key=lambda k: commands[k].utime - commands[k - 1].utime)
    before, after = commands[:k], commands[k:]
    gap = (after[0].utime - before[-1].utime) * 1e-3
    print(f"stalled {1e3 * (cont - stop):.1f} ms (SIGSTOP to SIGCONT); commands {gap:.1f} ms "
          f"apart around it; first after: mode {after[0].mode}; overruns counted "
          f"{faults['controller']['status_counts']['overruns']}")
    assert before[-1].mode == MODE_TORQUE, "the stall came before the grasp started"
    assert gap >= STALL_S * 1e3
    assert after[0].mode == MODE_HOLD and not any(after[0].torque)
    assert faults["controller"]["status_counts"]["overruns"] >= 1
    assert "overrun" in [e["reason"] for e in faults["controller"]["safety_events"]]
    resumed = next(m for m in after if m.mode == MODE_TORQUE)
    step = CONFIG.torque_rate_limit * 0.001
    assert np.abs(np.asarray(resumed.torque) - np.asarray(before[-1].torque)).max() <= step + 1e-9


def test_the_estop_reaches_a_process_started_after_it_within_100_ms(faults):
    heard = faults["listener"]
    print(f"listener started after the e-stop heard it {heard.get('after_s', float('nan')) * 1e3:.1f}"
          f" ms after subscribing")
    assert heard["heard"] and heard["stop"] and heard["utime"] == faults["estop_utime"]
    assert heard["after_s"] < 0.1


def test_both_sides_hold_on_the_estop(faults):
    utime = faults["estop_utime"]
    after = [m for m in faults["commands"] if m.utime > utime]
    statuses = sorted((s for s in faults["statuses"].values() if s.utime > utime),
                      key=lambda s: s.seq)
    first_hold = next(m for m in after if m.mode == MODE_HOLD)
    first_fault = next(s for s in statuses if s.fault == "estop")
    print(f"e-stop latency: controller's first HOLD {1e-3 * (first_hold.utime - utime):.2f} ms, "
          f"hand's first status with fault estop {1e-3 * (first_fault.utime - utime):.2f} ms "
          f"(wall)")
    assert all(m.mode == MODE_HOLD for m in after[after.index(first_hold):])
    assert (first_hold.utime - utime) * 1e-6 < 0.1 and (first_fault.utime - utime) * 1e-6 < 0.1


# -- counts: every status counted once, as what it was -------------------------------------------

COUNTS = """
{bin}/pinch-drake hardware sim_cube --duration 4 --real-time-rate 0.5 --json hardware.json \
    > hardware.txt 2>&1 & CTRL=$!
until grep -q "waiting for the hand" hardware.txt; do sleep 0.1; done
{python} {tests}/broken_hand.py --lcm-url {url} --real-time-rate 0.5 --duration 1.5 \
    --invalid 82 --duplicate 1000 --replay 21 --json sent.json
wait $CTRL
"""


def test_the_controllers_counts_equal_the_messages_sent(tmp_path):
    run_in_namespace(COUNTS.format(bin=BIN, python=sys.executable, tests=TESTS, url=URL), tmp_path,
                     timeout=120)
    sent = json.loads((tmp_path / "sent.json").read_text())
    counts = json.loads((tmp_path / "hardware.json").read_text())["status_counts"]
    print("sent:", sent, "counted:", counts)
    assert sent["invalid"] == 82 and sent["duplicate"] == 1000 and sent["replay"] == 21
    assert counts["accepted"] == sent["valid"]
    assert (counts["rejected"], counts["duplicate"], counts["out_of_order"], counts["lost"]) == \
        (82, 1000, 21, 0)


# -- hand-check over the wire ------------------------------------------------------------------

CHECK_RATE = 0.1
HAND_CHECK = """
{bin}/pinch-drake hand-check --lcm-url {url} --real-time-rate {rate} --json hand_check.json \
    > hand_check.txt 2>&1 & CHECK=$!
until grep -q "waiting for the hand" hand_check.txt; do sleep 0.1; done
{hand} > hand.txt 2>&1
rc=0; wait $CHECK || rc=$?; echo $rc > hand_check.rc
"""


def hand_check(tmp_path, hand: str) -> tuple[int, dict, str]:
    run_in_namespace(HAND_CHECK.format(bin=BIN, url=URL, rate=CHECK_RATE, hand=hand), tmp_path,
                     timeout=120)
    text = (tmp_path / "hand_check.txt").read_text()
    print(text)
    return (int((tmp_path / "hand_check.rc").read_text()),
            json.loads((tmp_path / "hand_check.json").read_text()), text)


def test_hand_check_passes_the_fake_hand(tmp_path):
    code, report, _ = hand_check(tmp_path, f"{BIN}/pinch-drake fake-hand sim_cube --duration 1.5 "
                                           f"--real-time-rate {CHECK_RATE} "
                                           f"{OPTIONS['fake_hand']}")
    assert [c["name"] for c in report["checks"] if not c["passed"]] == []
    assert code == 0 and report["passed"]


BROKEN = ("seq_skips", "no_guard", "hold_drops_torque", "none_obeyed", "accepts_invalid",
          "never_stale", "no_estop_repeat", "utime_offset")


def test_hand_check_names_each_failure_of_a_broken_hand(tmp_path):
    code, report, text = hand_check(
        tmp_path, f"{sys.executable} {TESTS}/broken_hand.py --lcm-url {URL} --duration 1.5 "
                  f"--real-time-rate {CHECK_RATE} --defects {','.join(BROKEN)}")
    failed = {c["name"] for c in report["checks"] if not c["passed"]}
    expected = set().union(*(DEFECTS[d] for d in BROKEN))
    assert code == 1 and not report["passed"]
    assert failed == expected
    for name in expected:
        assert f"FAIL {name}" in text
