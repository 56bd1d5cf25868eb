"""Station 3: the hand over LCM (hardware/README.md), beside the wire protocol it speaks.

Same ``fingers.*`` ports as the sim station, no cheat ports: what it knows comes off the wire."""

from __future__ import annotations

from pydrake.lcm import DrakeLcm
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmPublisherSystem, LcmSubscriberSystem

from pinch_drake.hand import finger_joints
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.hardware.lcmtypes import (estop_t, hand_command_t, hand_status_t,
                                           tactile_image_t, tactile_pose_t)
from pinch_drake.hardware.safety import CommandGuard, StatusMonitor, joint_limits
from pinch_drake.hardware.translators import (EstopReceiver, HandCommandSender, HandStatusReceiver,
                                              TactileImageReceiver, TactilePoseReceiver, shared)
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


def make_hardware_station(rig: Rig, lcm: DrakeLcm, config: HardwareConfig) -> Station:
    """The hardware station on ``lcm`` (a DrakeLcm on ``config.lcm_url``, or memq:// in tests).

    Inputs: ``fingers.torque_commanded`` [u1; u2], optional ``fingers.mode`` and
    ``fingers.position_commanded``. Outputs: ``fingers.state_measured`` [q1; q2; v1; v2],
    ``fingers.torque_measured``, ``fingers.status_age`` [s], ``tactile_<i>.image``,
    ``tactile_<i>.image_valid``, ``tactile_<i>.pose`` [valid, contact, e_ssim, z, roll, pitch] for
    i = 1, 2, ``safety.reason`` (protocol.Reason) and ``safety.status_counts`` [accepted, rejected,
    out of order]. Commands are published every control period once a status has arrived.
    No cheat ports; no initializer (its state comes off the wire).
    """
    period = rig.scenario.controller.control_period
    plant, instances = rig.hand.kinematics.plant, rig.hand.kinematics.instances
    names = joint_names(plant, instances)
    n = len(names)
    builder = DiagramBuilder()
    builder.AddNamedSystem("lcm", LcmInterfaceSystem(lcm))

    def subscribe(channel, lcm_type, receiver, name):
        sub = builder.AddNamedSystem(f"{name}_subscriber",
                                     LcmSubscriberSystem.Make(channel, shared(lcm_type), lcm))
        rx = builder.AddNamedSystem(name, receiver)
        builder.Connect(sub.get_output_port(), rx.get_input_port())
        return rx

    status = subscribe(config.status_channel, hand_status_t, HandStatusReceiver(names),
                       "status_receiver")
    monitor = builder.AddNamedSystem("status_monitor", StatusMonitor(n, period))
    for port in ("header", "state", "torque_measured"):
        builder.Connect(status.GetOutputPort(port), monitor.GetInputPort(port))
    estop = subscribe(config.estop_channel, estop_t, EstopReceiver(), "estop_receiver")

    limits = joint_limits(plant, instances, config, rig.scenario.controller.r)
    guard = builder.AddNamedSystem("command_guard", CommandGuard(
        limits, period, config.stale_status, config.torque_rate_limit))
    builder.Connect(monitor.GetOutputPort("state_measured"), guard.GetInputPort("state_measured"))
    builder.Connect(monitor.GetOutputPort("status_age"), guard.GetInputPort("status_age"))
    builder.Connect(estop.get_output_port(), guard.GetInputPort("estop"))
    sender = builder.AddNamedSystem("command_sender", HandCommandSender(n, period))
    builder.Connect(guard.GetOutputPort("command"), sender.GetInputPort("command"))
    builder.Connect(monitor.GetOutputPort("status_seq"), sender.GetInputPort("status_seq"))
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
    for i in SENSOR_IDS:
        image = subscribe(f"{config.tactile_image_channel}{i}", tactile_image_t,
                          TactileImageReceiver(i), f"tactile_{i}_image_receiver")
        builder.ExportOutput(image.GetOutputPort("image"), f"tactile_{i}.image")
        builder.ExportOutput(image.GetOutputPort("valid"), f"tactile_{i}.image_valid")
        pose = subscribe(f"{config.tactile_pose_channel}{i}", tactile_pose_t,
                         TactilePoseReceiver(i), f"tactile_{i}_pose_receiver")
        builder.ExportOutput(pose.get_output_port(), f"tactile_{i}.pose")
    diagram = builder.Build()
    diagram.set_name("station")
    return Station("hardware", diagram, frozenset(), dict(LOGGED))
