"""A mock peer between the fake hand and the controller side (in the manner of libfranka's mock
server tests): both diagrams run in this process on their own ``memq://`` buses, stepped in lock
step one control period at a time, and every message crosses through Python, where a test can
drop, reorder, delay, corrupt or stop it."""

from __future__ import annotations

import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator

from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.controller import build_hardware_controller, start_from_status
from pinch_drake.hardware.fake_hand import build_fake_hand, fake_hand_scenario
from pinch_drake.hardware.lcmtypes import hand_command_t, hand_status_t
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import make_simulator


class LockstepPeer:
    """``step()`` advances the hand, relays its messages through ``to_controller``, advances the
    controller (once it is started, i.e. after the first status it received, from which it
    starts as `pinch-drake hardware` does), and relays its commands through ``to_hand``. Each
    filter maps (channel, bytes) -> list of (channel, bytes)."""

    def __init__(self, scenario_name: str = "sim_cube", config: HardwareConfig | None = None):
        self.config = config or HardwareConfig()
        self.scenario = load_scenario(scenario_name)
        self.period = self.scenario.controller.control_period
        self.hand_lcm, self.controller_lcm = DrakeLcm("memq://"), DrakeLcm("memq://")
        self.hand_loop = build_fake_hand(resolve(fake_hand_scenario(self.scenario, self.config)),
                                         self.hand_lcm, self.config)
        self.hand = self.hand_loop.diagram
        self.hand_sim = make_simulator(self.hand_loop)
        self.hand_sim.Initialize()
        self.controller_loop = build_hardware_controller(resolve(self.scenario),
                                                         self.controller_lcm, self.config)
        self.controller = self.controller_loop.diagram
        self.controller_sim = Simulator(self.controller)
        self.to_controller = lambda channel, data: [(channel, data)]
        self.to_hand = lambda channel, data: [(channel, data)]
        self.hand_alive = True
        self.first_status: hand_status_t | None = None  # the first the controller received
        self.commands: list[hand_command_t] = []   # everything the controller published
        self.delivered_status_ticks: list[int] = []  # the controller tick that first sees each
        self._outbox_hand, self._outbox_controller = [], []
        c = self.config
        for channel in (c.status_channel, f"{c.tactile_pose_channel}1",
                        f"{c.tactile_pose_channel}2"):
            self.hand_lcm.Subscribe(channel, lambda data, ch=channel:
                                    self._outbox_hand.append((ch, data)))
        self.controller_lcm.Subscribe(c.command_channel, lambda data:
                                      self._outbox_controller.append((c.command_channel, data)))
        self.hand_ticks = 0
        self.controller_ticks = -1  # not started

    def step(self) -> None:
        if self.hand_alive:
            self.hand_ticks += 1
            self.hand_sim.AdvanceTo(self.hand_ticks * self.period)
            self.hand_lcm.HandleSubscriptions(0)
        for channel, data in self._drain(self._outbox_hand):
            for ch, d in self.to_controller(channel, data):
                self.controller_lcm.Publish(ch, d)
                if ch == self.config.status_channel:
                    self.delivered_status_ticks.append(self.controller_ticks + 1)
                    if self.first_status is None:
                        self.first_status = hand_status_t.decode(d)
        if self.controller_ticks < 0 and self.delivered_status_ticks:
            start_from_status(self.controller_loop, self.controller_sim.get_mutable_context(),
                              self.first_status)
            self.controller_sim.Initialize()
            self.controller_ticks = 0
        if self.controller_ticks >= 0:
            self.controller_ticks += 1
            self.controller_sim.AdvanceTo(self.controller_ticks * self.period)
            self.controller_lcm.HandleSubscriptions(0)
        for channel, data in self._drain(self._outbox_controller):
            msg = hand_command_t.decode(data)
            if msg.mode != hand_command_t.MODE_NONE:
                self.commands.append(msg)
            for ch, d in self.to_hand(channel, data):
                self.hand_lcm.Publish(ch, d)

    def run(self, seconds: float) -> None:
        for _ in range(int(round(seconds / self.period))):
            self.step()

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
