"""Station 3: the hand over LCM (hardware/README.md), beside the wire protocol it speaks.

Same ``fingers.*`` ports as the sim station, no cheat ports: what it knows comes off the wire,
each message read once by the guards of pinch_drake/hardware/safety.py."""

from __future__ import annotations

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

from pinch_drake.hand import finger_joints
from pinch_drake.hardware.bus import Inbox, MonotonicClock
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import hand_command_t, tactile_image_t
from pinch_drake.hardware.safety import (CommandGuard, EstopLatch, PoseMonitor, StatusMonitor,
                                         joint_limits)
from pinch_drake.hardware.translators import HandCommandSender, TactileImageReceiver, shared
from pinch_drake.rig import Rig
from pinch_drake.station import Station

SENSOR_IDS = (1, 2)


def joint_names(plant, instances) -> list[str]:
    """The wire's joint order and names, ``<finger>/<joint>`` (hand.finger_joints order)."""
    return [f"{plant.GetModelInstanceName(j.model_instance())}/{j.name()}"
            for j in finger_joints(plant, instances)]


# Logged at the control period: logger name -> exported port.
LOGGED = {
    "reason": "safety.reason",
    "status_age": "fingers.status_age",
    "status_counts": "safety.status_counts",
    "finger_state": "fingers.state_measured",
}


def make_hardware_station(rig: Rig, lcm: DrakeLcm, config: HardwareConfig,
                          clock=None) -> Station:
    """The hardware station on ``lcm`` (a DrakeLcm on ``config.lcm_url``, or memq:// in tests),
    judging freshness on ``clock`` (None: bus.MonotonicClock at rate 1, wall time; the programs
    pass theirs at --real-time-rate, lock-step tests a bus.ManualClock).

    Inputs: ``fingers.torque_commanded`` [u1; u2], optional ``fingers.mode`` and
    ``fingers.position_commanded``. Outputs: ``fingers.state_measured`` [q1; q2; v1; v2],
    ``fingers.torque_measured``, ``fingers.status_age`` [s], ``tactile_<i>.image``,
    ``tactile_<i>.image_valid``, ``tactile_<i>.pose`` [usable, contact, e_ssim, z, roll, pitch]
    for i = 1, 2 (safety.PoseMonitor), ``safety.reason`` (protocol.Reason),
    ``safety.status_counts`` (StatusMonitor.COUNTS) and ``safety.estop``. A command is published
    every control period from t = 0 (MODE_NONE until a status has been read). No cheat ports;
    no initializer (its state comes off the wire).
    """
    clock = clock or MonotonicClock()
    period = rig.scenario.controller.control_period
    plant, instances = rig.hand.kinematics.plant, rig.hand.kinematics.instances
    names = joint_names(plant, instances)
    n = len(names)
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))

    monitor = builder.AddNamedSystem("status_monitor", StatusMonitor(
        names, period, Inbox(lcm, config.status_channel), clock, config.stale_status))
    estop = builder.AddNamedSystem("estop_latch", EstopLatch(
        lcm, config.estop_channel, Inbox(lcm, config.estop_channel), period,
        config.estop_repeat_period))
    limits = joint_limits(plant, instances, config, rig.scenario.controller.r)
    guard = builder.AddNamedSystem("command_guard", CommandGuard(
        limits, period, config.stale_status, config.torque_rate_limit,
        require_contact_frames=config.contact_frames_fallback == "hold"))
    for port in ("state_measured", "status_age", "status_seq", "overrun"):
        builder.Connect(monitor.GetOutputPort(port), guard.GetInputPort(port))
    builder.Connect(estop.GetOutputPort("estop"), guard.GetInputPort("estop"))
    sender = builder.AddNamedSystem("command_sender", HandCommandSender(
        n, period, clock, config.stale_status))
    builder.Connect(guard.GetOutputPort("command"), sender.GetInputPort("command"))
    for port in ("status_seq", "status_arrival"):
        builder.Connect(monitor.GetOutputPort(port), sender.GetInputPort(port))
    publisher = builder.AddNamedSystem("command_publisher", LcmPublisherSystem.Make(
        config.command_channel, hand_command_t, lcm, publish_period=period))
    builder.Connect(sender.get_output_port(), publisher.get_input_port())

    builder.ExportInput(guard.GetInputPort("torque_desired"), "fingers.torque_commanded")
    builder.ExportInput(guard.GetInputPort("mode_desired"), "fingers.mode")
    builder.ExportInput(guard.GetInputPort("position_desired"), "fingers.position_commanded")
    builder.ExportOutput(monitor.GetOutputPort("state_measured"), "fingers.state_measured")
    builder.ExportOutput(monitor.GetOutputPort("torque_measured"), "fingers.torque_measured")
    builder.ExportOutput(monitor.GetOutputPort("status_age"), "fingers.status_age")
    builder.ExportOutput(guard.GetOutputPort("reason"), "safety.reason")
    builder.ExportOutput(monitor.GetOutputPort("counts"), "safety.status_counts")
    builder.ExportOutput(estop.GetOutputPort("estop"), "safety.estop")
    for i in SENSOR_IDS:
        sub = builder.AddNamedSystem(f"tactile_{i}_image_subscriber", LcmSubscriberSystem.Make(
            f"{config.tactile_image_channel}{i}", shared(tactile_image_t), lcm))
        image = builder.AddNamedSystem(f"tactile_{i}_image_receiver", TactileImageReceiver(i))
        builder.Connect(sub.get_output_port(), image.get_input_port())
        builder.ExportOutput(image.GetOutputPort("image"), f"tactile_{i}.image")
        builder.ExportOutput(image.GetOutputPort("valid"), f"tactile_{i}.image_valid")
        channel = f"{config.tactile_pose_channel}{i}"
        pose = builder.AddNamedSystem(f"tactile_{i}_pose_monitor", PoseMonitor(
            i, period, Inbox(lcm, channel), clock, config.stale_pose))
        builder.Connect(pose.GetOutputPort("pose"), guard.GetInputPort(f"pose_{i}"))
        builder.ExportOutput(pose.GetOutputPort("pose"), f"tactile_{i}.pose")
    diagram = builder.Build()
    diagram.set_name("station")
    return Station("hardware", diagram, frozenset(), dict(LOGGED))
