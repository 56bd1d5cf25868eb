"""The fake hand: the sim station behind the hand's LCM channels, for the deploy path without a hand.

A HandDriver obeys the commands on the wire as the hand's firmware would (each read once, judged
on the wall clock), an EstopLatch latches and repeats e-stops; statuses and the tactile
poses (from the station's ground truth, tactile_frames.TactilePoseFromTruth) go out every control
period. The plant steps at ``fake_hand_time_step`` (1 ms by default, so that it keeps up with the
wall clock; hardware/README.md, "Real time"). The loop does only what a hand does; the rolling
angles that the equilibrium's beta residuals need are integrated from its log after the run
(observed_rolling_angles).
"""

from __future__ import annotations

import copy
import dataclasses as dc

import numpy as np

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem

from pinch_drake.control import PinchController
from pinch_drake.diagram import ClosedLoop, add_loggers, make_station
from pinch_drake.control.modes import MODE_HOLD, MODE_TORQUE
from pinch_drake.hardware.bus import Inbox, MonotonicClock
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_status_t, tactile_pose_t
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hardware.safety import EstopLatch, HandDriver, joint_limits
from pinch_drake.hardware.tactile_frames import TactilePoseFromTruth
from pinch_drake.hardware.translators import HandStatusSender, TactilePoseSender
from pinch_drake.hardware.station import SENSOR_IDS, joint_names
from pinch_drake.rig import Rig
from pinch_drake.scenario import Scenario


def fake_hand_scenario(scenario: Scenario, config: HardwareConfig) -> Scenario:
    """The scenario with the fake hand's plant step."""
    out = copy.deepcopy(scenario)
    out.plant.time_step = config.fake_hand_time_step
    return out


def build_fake_hand(rig: Rig, lcm: DrakeLcm, config: HardwareConfig,
                    log_period: float = 0.002, clock=None) -> ClosedLoop:
    """Sim station + HandDriver + EstopLatch + translators on ``lcm``, the driver judging
    freshness on ``clock`` (None: bus.MonotonicClock at rate 1; the program passes its
    --real-time-rate's, lock-step tests a bus.ManualClock), logged every ``log_period`` s as
    ``log.<name>``: the station's signals (Station.logged), so that analysis.metrics works on the
    fake hand's log as on a simulation's, with the torques the driver applied
    (``joint_torques``), its own state (``driver``, ``driver_counts``) and the commands it
    received (``command_header``; rolling_angles: observed_rolling_angles, after the run)."""
    scenario, hand = rig.scenario, rig.hand
    period = scenario.controller.control_period
    builder = DiagramBuilder()
    station = make_station(rig, "sim")
    builder.AddSystem(station.diagram)
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))
    plant, instances = hand.kinematics.plant, hand.kinematics.instances
    limits = joint_limits(plant, instances, config, scenario.controller.r)
    clock = clock or MonotonicClock()
    driver = builder.AddNamedSystem("driver", HandDriver(
        limits, period, config, Inbox(lcm, config.command_channel), clock))
    estop = builder.AddNamedSystem("estop_latch", EstopLatch(
        lcm, config.estop_channel, Inbox(lcm, config.estop_channel), period,
        config.estop_repeat_period))
    builder.Connect(estop.GetOutputPort("estop"), driver.GetInputPort("estop"))
    state = station.port("fingers.state_measured")
    builder.Connect(state, driver.GetInputPort("state_measured"))
    builder.Connect(driver.GetOutputPort("torque"),
                    station.diagram.GetInputPort("fingers.torque_commanded"))

    status = builder.AddNamedSystem("status_sender", HandStatusSender(
        joint_names(plant, instances), period, lambda r: Reason(r).fault))
    builder.Connect(state, status.GetInputPort("state"))
    builder.Connect(station.port("fingers.torque_measured"),
                    status.GetInputPort("torque_measured"))
    builder.Connect(driver.GetOutputPort("driver"), status.GetInputPort("driver"))
    publish = [(status, config.status_channel, hand_status_t, period, 0.0)]

    truth = builder.AddNamedSystem("tactile_truth", TactilePoseFromTruth(hand))
    builder.Connect(state, truth.GetInputPort("finger_state"))
    for name in ("contact_frames", "signed_distance"):
        builder.Connect(station.port(f"contact_truth.{name}"), truth.GetInputPort(name))
    for i in SENSOR_IDS:
        sender = builder.AddNamedSystem(f"tactile_{i}_pose_sender", TactilePoseSender(i))
        builder.Connect(truth.GetOutputPort(f"pose_{i}"), sender.get_input_port())
        # Sensor i on the ticks (2 i - 1) periods after the logs' (every other tick from 0): no
        # tick computes both poses or a pose and the log samples (the sensors are not
        # synchronised with each other on a hand either).
        publish.append((sender, f"{config.tactile_pose_channel}{i}", tactile_pose_t,
                        config.tactile_pose_period, (2 * i - 1) * period))
    for system, channel, lcm_type, every, offset in publish:
        publisher = builder.AddNamedSystem(f"{system.get_name()}_publisher", LcmPublisherSystem.Make(
            channel, lcm_type, lcm, publish_period=every, publish_offset=offset))
        builder.Connect(system.get_output_port(), publisher.get_input_port())

    logged = {name: station.port(port) for name, port in station.logged.items()}
    logged.update({"joint_torques": driver.GetOutputPort("torque"),
                   "command_header": driver.GetOutputPort("command_header"),
                   "driver": driver.GetOutputPort("driver"),
                   "driver_counts": driver.GetOutputPort("counts")})
    add_loggers(builder, logged, log_period)
    diagram = builder.Build()
    diagram.set_name("fake_hand")
    return ClosedLoop(diagram, station, rig)


def reserve_logs(loop: ClosedLoop, context, seconds: float, log_period: float = 0.002) -> None:
    """Preallocates ``seconds`` of every log, so that none grows in the loop (a growing log is
    copied whole: a pause of milliseconds once the log is long)."""
    for system in loop.diagram.GetSystems():
        if system.get_name().startswith("log."):
            system.FindMutableLog(context).Reserve(int(seconds / log_period) + 2)


def observed_rolling_angles(rig: Rig, t: np.ndarray, finger_state: np.ndarray,
                            contact_frames: np.ndarray, command_header: np.ndarray) -> np.ndarray:
    """The rolling angles [phi1, phi2, psi1, psi2] x samples (eq. psiall) of the hand's own motion,
    as the deployed controller integrates them from its measurements: a PinchController's
    discrete update at the log period, fed the logged finger state and true contact frames.

    Like the controller's, they are zero before its first command and while its commands are
    position commands (a grasp's closing, when GraspPhaseLogic disables the controller), and they
    integrate from the state its torque or hold commands were computed from: each logged command
    (``command_header`` [present, valid, seq, status_seq, mode], received by the hand whether or
    not it obeyed) names that state's status, sent at t = status_seq x period.
    """
    scenario = rig.scenario
    period = float(np.median(np.diff(t)))
    controller = PinchController(dc.replace(scenario.controller, control_period=period),
                                 rig.hand)
    context = controller.CreateDefaultContext()
    ports = [controller.GetInputPort(name)
             for name in ("finger_state", "contact_frames", "enabled")]
    present, valid, _, status_seq, mode = command_header
    received = (present > 0) & (valid > 0)
    computed_at = status_seq[received] * scenario.controller.control_period
    order = np.argsort(computed_at, kind="stable")
    newest = np.searchsorted(computed_at[order], t, side="right") - 1  # -1: none yet
    commanded = np.isin(mode[received][order], (MODE_TORQUE, MODE_HOLD))
    integrating = np.append(commanded, False)[newest].astype(float)
    rolling = controller.GetOutputPort("rolling_angles")
    angles = np.empty((4, t.size))
    for k in range(t.size):
        for port, value in zip(ports, (finger_state[:, k], contact_frames[:, k],
                                       integrating[k:k + 1])):
            port.FixValue(context, value)
        context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
        angles[:, k] = rolling.Eval(context)
    return angles
