"""A mock peer between the fake hand and the controller side (in the manner of libfranka's mock
server tests): both diagrams run in this process on their own ``memq://`` buses, stepped in lock
step one control period at a time, each judging freshness on a clock of its own
(bus.ManualClock) that the peer sets, and every message crosses through Python, where a test can
drop, reorder, delay, duplicate or corrupt it, stall the controller, or restart the hand."""

from __future__ import annotations

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from pinch_drake.hardware.bus import ManualClock
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.controller import build_hardware_controller, start_from_status
from pinch_drake.hardware.fake_hand import build_fake_hand, fake_hand_scenario
from pinch_drake.hardware.lcmtypes import hand_command_t, hand_status_t
from pinch_drake.hardware.translators import decoded
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import make_simulator


class LockstepPeer:
    """``step()`` advances the hand by a period, relays its messages through ``to_controller``,
    advances the controller (once started: ``controller_start_delay`` s after the first status
    it received, which it starts from as `pinch-drake hardware` does; the statuses of the delay
    wait on its bus), and relays its commands through ``to_hand``. Each filter maps (channel,
    bytes) -> list of (channel, bytes).

    Both clocks read the peer's time (the hand's ticks x period); ``stall_controller(s)`` stops
    the controller for ``s`` (it neither reads nor publishes, as a process under SIGSTOP) while
    its clock and the hand go on; ``restart_hand()`` replaces the hand by a new one (its diagram,
    status seq and guard time from zero) on the same bus. ``commands`` holds every command the
    controller published except MODE_NONE, ``command_clock`` the controller's clock when each
    was published, ``status_clock[seq]`` the hand's clock when status ``seq`` was published and
    ``status_delivered[seq]`` when it was first relayed to the controller.
    """

    def __init__(self, scenario_name: str = "sim_cube", config: HardwareConfig | None = None,
                 controller_start_delay: float = 0.0):
        self.config = config or HardwareConfig()
        self.scenario = load_scenario(scenario_name)
        self.period = self.scenario.controller.control_period
        self.clock_time, self._steps = 0.0, 0
        self.hand_lcm, self.controller_lcm = DrakeLcm("memq://"), DrakeLcm("memq://")
        self.hand_clock, self.controller_clock = ManualClock(), ManualClock()
        c = self.config
        self._outbox_hand, self._outbox_controller = [], []
        # What the peer itself publishes on a bus comes back to its own subscriptions there
        # (e-stops go both ways): those echoes are not relayed again.
        self._echoes = {id(self.hand_lcm): [], id(self.controller_lcm): []}
        for lcm, box, channels in (
                (self.hand_lcm, self._outbox_hand,
                 (c.status_channel, f"{c.tactile_pose_channel}1", f"{c.tactile_pose_channel}2",
                  c.estop_channel)),
                (self.controller_lcm, self._outbox_controller,
                 (c.command_channel, c.estop_channel))):
            for channel in channels:
                lcm.Subscribe(channel, lambda data, ch=channel, lcm=lcm, box=box:
                              self._receive(lcm, box, ch, data))
        self._start_hand()
        self.controller_loop = build_hardware_controller(
            resolve(self.scenario), self.controller_lcm, self.config, clock=self.controller_clock)
        self.controller = self.controller_loop.diagram
        self.controller_sim = Simulator(self.controller)
        self.to_controller = lambda channel, data: [(channel, data)]
        self.to_hand = lambda channel, data: [(channel, data)]
        self.hand_alive = True
        self.first_status: hand_status_t | None = None  # the first the controller received
        self.commands: list[hand_command_t] = []
        self.command_clock: list[float] = []
        self.status_clock: dict[int, float] = {}
        self.status_delivered: dict[int, float] = {}  # seq -> clock when first relayed
        self.delivered_status_ticks: list[int] = []  # the controller tick that first sees each
        # (controller clock, bytes) of each e-stop the controller published
        self.estops_from_controller: list[tuple[float, bytes]] = []
        self.controller_ticks = -1  # not started
        self._start_delay = int(round(controller_start_delay / self.period))
        self._start_at = None
        self._stalled = 0  # controller periods of a stall still to go

    def _receive(self, lcm, box, channel, data) -> None:
        echoes = self._echoes[id(lcm)]
        if (channel, data) in echoes:
            echoes.remove((channel, data))
        else:
            box.append((channel, data))

    def _publish(self, lcm, channel: str, data: bytes) -> None:
        self._echoes[id(lcm)].append((channel, data))
        lcm.Publish(channel, data)

    def _start_hand(self) -> None:
        self.hand_loop = build_fake_hand(resolve(fake_hand_scenario(self.scenario, self.config)),
                                         self.hand_lcm, self.config, clock=self.hand_clock)
        self.hand = self.hand_loop.diagram
        self.hand_sim = make_simulator(self.hand_loop)
        self.hand_clock.t = self.clock_time
        self.hand_sim.Initialize()
        self.hand_ticks = 0

    def restart_hand(self) -> None:
        """A new hand driver process on the same bus: what the old one published and had not
        yet been relayed is lost with it."""
        self._outbox_hand.clear()
        self.hand_lcm.HandleSubscriptions(0)
        self._outbox_hand.clear()
        self._start_hand()

    def stall_controller(self, seconds: float) -> None:
        self._stalled = int(round(seconds / self.period))

    def step(self) -> None:
        self._steps += 1
        self.clock_time = self._steps * self.period
        c = self.config
        if self.hand_alive:
            self.hand_ticks += 1
            self.hand_clock.t = self.clock_time
            self.hand_sim.AdvanceTo(self.hand_ticks * self.period)
            self.hand_lcm.HandleSubscriptions(0)
        for channel, data in self._drain(self._outbox_hand):
            if channel == c.status_channel:
                self.status_clock.setdefault(hand_status_t.decode(data).seq, self.clock_time)
            for ch, d in self.to_controller(channel, data):
                self._publish(self.controller_lcm, ch, d)
                if ch == c.status_channel:
                    msg = decoded(hand_status_t, d)
                    if msg is not None:
                        self.status_delivered.setdefault(msg.seq, self.clock_time)
                    self.delivered_status_ticks.append(self.controller_ticks + 1)
                    if self.first_status is None and msg is not None:
                        self.first_status = msg
                        self._start_at = self.clock_time + self._start_delay * self.period
        if (self.controller_ticks < 0 and self._start_at is not None
                and self.clock_time >= self._start_at - 1e-12):
            start_from_status(self.controller_loop, self.controller_sim.get_mutable_context(),
                              self.first_status)
            self.controller_clock.t = self.clock_time
            self.controller_sim.Initialize()
            self.controller_ticks = 0
        elif self.controller_ticks >= 0 and self._stalled > 0:
            self._stalled -= 1
        elif self.controller_ticks >= 0:
            self.controller_ticks += 1
            self.controller_clock.t = self.clock_time
            self.controller_sim.AdvanceTo(self.controller_ticks * self.period)
        if self.controller_ticks >= 0:
            self.controller_lcm.HandleSubscriptions(0)
        for channel, data in self._drain(self._outbox_controller):
            if channel == c.command_channel:
                msg = hand_command_t.decode(data)
                if msg.mode != hand_command_t.MODE_NONE:
                    self.commands.append(msg)
                    self.command_clock.append(self.controller_clock.t)
            else:
                self.estops_from_controller.append((self.controller_clock.t, data))
            for ch, d in self.to_hand(channel, data):
                self._publish(self.hand_lcm, ch, d)

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.period))):
            self.step()

    def publish_estop(self, data: bytes) -> None:
        """An e-stop message from a third process, on both buses."""
        for lcm in (self.hand_lcm, self.controller_lcm):
            self._publish(lcm, self.config.estop_channel, data)

    @staticmethod
    def _drain(box: list) -> list:
        out = box[:]
        box.clear()
        return out

    def controller_log(self, name: str) -> np.ndarray:
        context = self.controller_sim.get_context()
        return self.controller.GetSubsystemByName(f"log.{name}").FindLog(context).data()

    def hand_log(self, name: str) -> np.ndarray:
        context = self.hand_sim.get_context()
        return self.hand.GetSubsystemByName(f"log.{name}").FindLog(context).data()

    def status_counts(self) -> dict:
        """The controller's StatusMonitor counts now."""
        from pinch_drake.hardware.safety import StatusMonitor

        station = self.controller.GetSubsystemByName("station")
        context = station.GetMyContextFromRoot(self.controller_sim.get_context())
        values = station.GetOutputPort("safety.status_counts").Eval(context)
        return dict(zip(StatusMonitor.COUNTS, values.astype(int).tolist()))

    def command_counts(self) -> dict:
        """The hand's HandDriver counts now."""
        from pinch_drake.hardware.safety import HandDriver

        driver = self.hand.GetSubsystemByName("driver")
        context = driver.GetMyContextFromRoot(self.hand_sim.get_context())
        values = driver.GetOutputPort("counts").Eval(context)
        return dict(zip(HandDriver.COUNTS, values.astype(int).tolist()))

    def hand_reason(self) -> int:
        driver = self.hand.GetSubsystemByName("driver")
        return int(driver.GetOutputPort("driver").Eval(
            driver.GetMyContextFromRoot(self.hand_sim.get_context()))[2])

    def status_age_of(self, k: int, since: str = "sent") -> float:
        """How old the status of command ``k`` was when the controller published it [s]: since
        the hand published it (``sent``) or since it was relayed to the controller
        (``delivered``)."""
        times = self.status_clock if since == "sent" else self.status_delivered
        return self.command_clock[k] - times[self.commands[k].status_seq]


def corrupt_status(data: bytes, **fields) -> bytes:
    msg = hand_status_t.decode(data)
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg.encode()


def corrupt_command(data: bytes, **fields) -> bytes:
    msg = hand_command_t.decode(data)
    for name, value in fields.items():
        setattr(msg, name, value)
    return msg.encode()
