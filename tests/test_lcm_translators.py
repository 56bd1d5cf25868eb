"""Message <-> vector translation (memq:// and fixed inputs), and the committed generated types."""

import filecmp
import subprocess
from pathlib import Path

import lcm
import numpy as np
from pydrake.lcm import DrakeLcm
from pydrake.systems.analysis import Simulator
from pydrake.systems.framework import DiagramBuilder
from pydrake.systems.lcm import LcmInterfaceSystem, LcmSubscriberSystem

from pinch_drake.contact_frames import tangents_from_normal
from pinch_drake.hand import make_finger_plant, make_hand, tip_frames
from pinch_drake.hardware.lcmtypes import hand_command_t, hand_status_t, tactile_image_t
from pinch_drake.control.modes import MODE_TORQUE
from pinch_drake.hardware.protocol import Reason
from pinch_drake.hardware.tactile_frames import TactileContactFrames, TactilePoseFromTruth
from pinch_drake.hardware.translators import (HandCommandReceiver, HandCommandSender,
                                              HandStatusReceiver, HandStatusSender,
                                              TactileImageReceiver, TactilePoseReceiver,
                                              TactilePoseSender, image_message, shared)
from pinch_drake.diagram import make_station
from pinch_drake.hardware.config import HardwareConfig
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario
from pinch_drake.hardware.station import joint_names

ROOT = Path(__file__).resolve().parents[1]
HAND = make_hand("sim_finger")
FINGER_Y = HAND.finger_y
PLANT, INSTANCES = make_finger_plant(HAND)
NAMES = joint_names(PLANT, INSTANCES)
RNG = np.random.default_rng(0)


def output(system, port, **inputs):
    context = system.CreateDefaultContext()
    for name, value in inputs.items():
        system.GetInputPort(name).FixValue(context, value)
    return system.GetOutputPort(port).Eval(context)


def test_generated_types_match_lcm_gen(tmp_path):
    # The wheel's binary, not a PATH lookup: CI runs .venv/bin/python without activating the venv.
    lcm_gen = Path(lcm.__file__).parent.parent / "bin" / "lcm-gen"
    sources = sorted((ROOT / "hardware" / "lcmtypes").glob("*.lcm"))
    subprocess.run([lcm_gen, "-p", "--ppath", str(tmp_path), *map(str, sources)], check=True)
    committed = ROOT / "pinch_drake" / "hardware" / "lcmtypes"
    generated = sorted(p.name for p in (tmp_path / "lcmtypes").glob("*.py"))
    assert generated == sorted(p.name for p in committed.glob("*.py"))
    _, mismatch, errors = filecmp.cmpfiles(tmp_path / "lcmtypes", committed, generated,
                                           shallow=False)
    assert not mismatch and not errors


def test_status_round_trip_keeps_units_signs_and_order():
    x, tau = RNG.normal(size=16), RNG.normal(size=8)
    sender = HandStatusSender(NAMES, 0.001, lambda r: Reason(r).label)
    context = sender.CreateDefaultContext()
    context.SetTime(0.042)
    for name, value in (("state", x), ("torque_measured", tau), ("driver", [MODE_TORQUE, 7, 0])):
        sender.GetInputPort(name).FixValue(context, value)
    wire = sender.get_output_port().Eval(context).encode()
    msg = hand_status_t.decode(wire)
    assert (msg.seq, msg.command_seq, msg.mode, msg.joint_name) == (42, 7, MODE_TORQUE, NAMES)
    receiver = HandStatusReceiver(NAMES)
    np.testing.assert_array_equal(output(receiver, "state", lcm_message=msg), x)
    np.testing.assert_array_equal(output(receiver, "torque_measured", lcm_message=msg), tau)
    np.testing.assert_array_equal(output(receiver, "header", lcm_message=msg),
                                  [1, 1, 42, MODE_TORQUE, 7])


def test_status_with_other_joint_order_is_invalid():
    msg = hand_status_t()
    msg.utime, msg.num_joints, msg.joint_name = 1, 8, NAMES[::-1]
    msg.position = msg.velocity = msg.torque_measured = [0.0] * 8
    header = output(HandStatusReceiver(NAMES), "header", lcm_message=msg)
    assert header[0] == 1 and header[1] == 0


def test_command_round_trip():
    q, u = RNG.normal(size=8), RNG.normal(size=8)
    sender = HandCommandSender(8, 0.001)
    context = sender.CreateDefaultContext()
    context.SetTime(0.005)
    sender.GetInputPort("command").FixValue(context, np.concatenate(([MODE_TORQUE], q, u)))
    sender.GetInputPort("status_seq").FixValue(context, [4])
    msg = hand_command_t.decode(sender.get_output_port().Eval(context).encode())
    assert (msg.seq, msg.status_seq, msg.mode) == (5, 4, MODE_TORQUE)
    receiver = HandCommandReceiver(8)
    np.testing.assert_array_equal(output(receiver, "position", lcm_message=msg), q)
    np.testing.assert_array_equal(output(receiver, "torque", lcm_message=msg), u)
    np.testing.assert_array_equal(output(receiver, "header", lcm_message=msg),
                                  [1, 1, 5, 4, MODE_TORQUE])


def test_tactile_image_crosses_memq_unchanged():
    lcm = DrakeLcm("memq://")
    builder = DiagramBuilder()
    builder.AddSystem(LcmInterfaceSystem(lcm))
    sub = builder.AddSystem(LcmSubscriberSystem.Make("TACTILE_IMAGE_2", shared(tactile_image_t),
                                                     lcm))
    receiver = builder.AddSystem(TactileImageReceiver(2))
    builder.Connect(sub.get_output_port(), receiver.get_input_port())
    diagram = builder.Build()
    simulator = Simulator(diagram)
    image = RNG.integers(0, 256, size=(135, 240), dtype=np.uint8)
    lcm.Publish("TACTILE_IMAGE_2", image_message(2, image).encode())
    simulator.AdvanceTo(0.01)
    context = receiver.GetMyContextFromRoot(simulator.get_context())
    received = receiver.GetOutputPort("image").Eval(context)
    np.testing.assert_array_equal(received, image)
    assert receiver.GetOutputPort("valid").Eval(context)[0] == 1
    wrong = image_message(1, image)  # another sensor's frame on this channel
    assert output(TactileImageReceiver(2), "valid", lcm_message=wrong)[0] == 0


def test_tactile_pose_round_trip_reproduces_the_contact_frames():
    q = np.array([0.1, 0.2, 0.9, 0.6, -0.1, 0.3, 0.8, 0.7])
    context = PLANT.CreateDefaultContext()
    PLANT.SetPositions(context, q)
    d = np.diff([f.CalcPoseInWorld(context).translation() for f in tip_frames(PLANT, INSTANCES)],
                axis=0)[0]
    normals = (d / np.linalg.norm(d) + [0, 0.1, 0.2], -d / np.linalg.norm(d) + [0.05, 0, -0.1])
    frames = np.concatenate([v for i, n in enumerate(normals)
                             for v in tangents_from_normal(n, FINGER_Y[i])])
    state = np.concatenate((q, np.zeros(8)))
    truth = TactilePoseFromTruth(HAND)
    poses = []
    for i in (1, 2):
        pose = output(truth, f"pose_{i}", finger_state=state, contact_frames=frames,
                      signed_distance=[-1e-4, -2e-4])
        msg = output(TactilePoseSender(i), "lcm_message", pose=pose)
        poses.append(output(TactilePoseReceiver(i), "pose", lcm_message=msg))
    assert poses[0][0] == 1 and poses[0][1] == 1 and np.isclose(poses[1][3], 2e-4)
    estimated = output(TactileContactFrames(HAND), "contact_frames", finger_state=state,
                       pose_1=poses[0], pose_2=poses[1])
    np.testing.assert_allclose(estimated, frames, atol=1e-12)


def test_hardware_station_has_the_sim_stations_finger_ports_and_no_cheats():
    scenario = load_scenario("sim_cube")
    rig = resolve(scenario)
    hardware = make_station(rig, "hardware", lcm=DrakeLcm("memq://"), config=HardwareConfig())
    sim = make_station(rig, "sim")
    assert hardware.cheats == frozenset() and "contact_truth.contact_frames" in sim.cheats
    hardware, sim = hardware.diagram, sim.diagram

    def names(system, kind):
        ports = (system.get_output_port(i) for i in range(system.num_output_ports())) \
            if kind == "out" else (system.get_input_port(i) for i in range(system.num_input_ports()))
        return {p.get_name() for p in ports}

    finger_ports = {n for n in names(sim, "out") if n.startswith("fingers.")}
    assert finger_ports <= names(hardware, "out")
    assert "fingers.torque_commanded" in names(hardware, "in")
    assert not any(n.startswith(("contact_truth", "plant_state", "contact_results", "query"))
                   for n in names(hardware, "out"))


def test_tactile_node_publishes_processed_frames_of_a_video(tmp_path):
    import cv2

    from pinch_drake.hardware.tactile_node import open_camera, publish_frames
    from pinch_drake.tactile.process import process_frame

    frames = [RNG.integers(0, 256, size=(270, 480), dtype=np.uint8) for _ in range(3)]
    path = tmp_path / "camera.avi"
    writer = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"FFV1"), 30, (480, 270), False)
    for f in frames:
        writer.write(f)
    writer.release()
    sent = []
    assert publish_frames(open_camera(str(path)), 1, sent.append) == 3
    first = tactile_image_t.decode(sent[0].encode())
    assert (first.sensor_id, first.width, first.height) == (1, 240, 135)
    expected = process_frame(frames[0])  # FFV1 is lossless
    received = output(TactileImageReceiver(1), "image", lcm_message=first)
    np.testing.assert_array_equal(received, expected)
