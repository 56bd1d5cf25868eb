"""The tables of hardware/README.md that come from the models and the code, so that they cannot
drift: the wire's joints per bundled hand (from the SDFs, through the same plant both programs
build), the hand's fault strings and both sides' reasons (protocol.py), hand-check's checks
(hand_check.CHECKS) and the HardwareConfig fields with their defaults.

    python -m pinch_drake.hardware.wire_doc            # exit 1 and name each table that differs
    python -m pinch_drake.hardware.wire_doc --write    # rewrite them in hardware/README.md

Each table sits in the README between ``<!-- generated: NAME -->`` and ``<!-- end -->``;
tests/test_hardware_readme.py fails when one differs from what this module makes.
"""

from __future__ import annotations

import argparse
import dataclasses as dc
import re
import sys
from pathlib import Path

import numpy as np

README = Path(__file__).resolve().parents[2] / "hardware" / "README.md"

# HardwareConfig: field -> (unit, what it is); a field without an entry fails the README test.
CONFIG_FIELDS = {
    "lcm_url": ("", "the bus (`--lcm-url` overrides it); loopback only in the tests"),
    "status_channel": ("", "hand_status_t, hand -> controller"),
    "command_channel": ("", "hand_command_t, controller -> hand"),
    "estop_channel": ("", "estop_t, anyone -> everyone"),
    "tactile_image_channel": ("", "prefix of the tactile image channels (+ sensor id 1, 2)"),
    "tactile_pose_channel": ("", "prefix of the tactile pose channels (+ sensor id 1, 2)"),
    "stale_status": ("s", "the controller holds when the newest status may be older; also "
                          "its overrun limit"),
    "stale_command": ("s", "the hand holds when the newest accepted command is older"),
    "command_guard_time": ("s", "the hand rejects every command for this long after its first "
                                "status"),
    "tip_force_limit": ("N", "continuous fingertip force the default torque limits are derived "
                             "from"),
    "torque_limits": ("N m", "per joint of one finger, both fingers; empty: derived (table "
                             "above)"),
    "torque_rate_limit": ("N m/s", "both sides rate limit every joint torque"),
    "hold_kp": ("N m/rad", "the hand's joint stiffness in HOLD and POSITION"),
    "hold_kd": ("N m s/rad", "the hand's joint damping in HOLD and POSITION"),
    "stale_pose": ("s", "the controller grasps (TORQUE) only while both sensors' newest poses "
                        "are younger"),
    "contact_frames_fallback": ("", "`hold`, or `antipodal`: grasp on guessed normals without "
                                    "poses (see Contact frames)"),
    "estop_repeat_period": ("s", "a latched e-stop is re-published this often by each side"),
    "fake_hand_time_step": ("s", "the fake hand's plant step"),
    "tactile_pose_period": ("s", "the fake hand's tactile pose period"),
}


def _vector(v) -> str:
    v = np.round(np.asarray(v, dtype=float), 3) + 0.0  # no -0
    return "(" + ", ".join(f"{x:g}" for x in v) + ")"


def joint_table(hand) -> str:
    """The wire's joints of ``hand`` in order, with the model's axes, ranges and limits."""
    from pydrake.multibody.tree import JacobianWrtVariable

    from pinch_drake.hand import finger_joints, tip_frames
    from pinch_drake.hardware.config import HardwareConfig
    from pinch_drake.hardware.safety import joint_limits
    from pinch_drake.hardware.station import joint_names

    plant, instances = hand.kinematics.plant, hand.kinematics.instances
    names = joint_names(plant, instances)
    limits = joint_limits(plant, instances, HardwareConfig(), hand.tip_radius)
    joints = finger_joints(plant, instances)
    efforts = {plant.get_joint_actuator(i).joint().index(): plant.get_joint_actuator(i)
               .effort_limit() for i in plant.GetJointActuatorIndices()}
    zero = plant.CreateDefaultContext()
    nominal = plant.CreateDefaultContext()
    plant.SetPositions(nominal, hand.nominal_q)
    tips = tip_frames(plant, instances)
    per_finger = len(joints) // 2
    rows = ["| # | name | axis in H at q = 0 | axis through [mm, H] | range [rad] | "
            "SDF effort [N m] | torque limit [N m] | positive rate moves the tip along (H, at "
            "the nominal posture) |",
            "|---|---|---|---|---|---|---|---|"]
    for k, (name, joint) in enumerate(zip(names, joints)):
        F = joint.frame_on_parent().CalcPoseInWorld(zero)
        tip = tips[k // per_finger]
        J = plant.CalcJacobianTranslationalVelocity(nominal, JacobianWrtVariable.kV, tip,
                                                    np.zeros(3), plant.world_frame(),
                                                    plant.world_frame())
        moves = J[:, joint.velocity_start()]
        direction = moves / np.linalg.norm(moves) if np.linalg.norm(moves) > 1e-9 else moves
        rows.append(f"| {k} | `{name}` | {_vector(F.rotation() @ joint.revolute_axis())} | "
                    f"{_vector(F.translation() * 1e3)} | {limits.lower[k]:g} .. "
                    f"{limits.upper[k]:g} | {efforts[joint.index()]:g} | {limits.torque[k]:.2f} | "
                    f"{_vector(direction)} |")
    tip_zero = [_vector(t.CalcPoseInWorld(zero).translation() * 1e3) for t in tips]
    return "\n".join(rows + [
        "",
        f"q = 0 is each finger stretched straight along its base's z axis (tip centres at "
        f"{tip_zero[0]} and {tip_zero[1]} mm in H); the nominal posture the grasps start near "
        f"is q = {_vector(hand.nominal_q)} rad. Tip radius {hand.tip_radius * 1e3:g} mm."])


def faults_table() -> str:
    from pinch_drake.hardware.protocol import HAND_FAULTS

    rows = ["| `fault` | the hand is |", "|---|---|"]
    rows += [f"| `\"{fault}\"` | {meaning} |" for fault, meaning in HAND_FAULTS.items()]
    return "\n".join(rows)


def reasons_table() -> str:
    from pinch_drake.hardware.protocol import REASONS, Reason

    rows = ["| reason (JSON `safety_events`) | side | when |", "|---|---|---|"]
    for reason in Reason:
        side, when = REASONS[reason]
        rows.append(f"| {int(reason)} `{reason.label}` | {side} | {when} |")
    return "\n".join(rows)


def checks_table() -> str:
    from pinch_drake.hardware.hand_check import CHECKS

    rows = ["| check | passes when the hand ... |", "|---|---|"]
    rows += [f"| `{name}` | {text} |" for name, text in CHECKS.items()]
    return "\n".join(rows)


def config_table() -> str:
    from pinch_drake.hardware.config import HardwareConfig

    rows = ["| field | default | unit | what |", "|---|---|---|---|"]
    for field in dc.fields(HardwareConfig):
        unit, what = CONFIG_FIELDS[field.name]
        default = getattr(HardwareConfig(), field.name)
        shown = "`[]`" if default == [] else f"`{default}`"
        rows.append(f"| `{field.name}` | {shown} | {unit} | {what} |")
    return "\n".join(rows)


def tables() -> dict[str, str]:
    from pinch_drake.hand import HANDS

    out = {f"joints {name}": joint_table(hand) for name, hand in HANDS.items()}
    out.update({"faults": faults_table(), "reasons": reasons_table(), "checks": checks_table(),
                "config": config_table()})
    return out


_BLOCK = re.compile(r"(<!-- generated: (?P<name>[^>]+?) -->\n)"
                    r"(?P<body>(?:(?!<!-- generated: ).)*?)\n?<!-- end -->", re.DOTALL)


def readme_tables(text: str) -> dict[str, str]:
    return {m.group("name"): m.group("body") for m in _BLOCK.finditer(text)}


def rewritten(text: str, made: dict[str, str]) -> str:
    return _BLOCK.sub(lambda m: m.group(1) + made.get(m.group("name"), m.group("body"))
                      + "\n<!-- end -->", text)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--write", action="store_true", help="rewrite the README's tables")
    args = parser.parse_args(argv)
    text = README.read_text()
    made, found = tables(), readme_tables(text)
    if args.write:
        README.write_text(rewritten(text, made))
        print(f"{README}: {len(made)} tables written")
        return 0
    differ = [name for name in made if found.get(name) != made[name]]
    for name in differ:
        print(f"{README}: table '{name}' differs from the models (run with --write)")
    return 1 if differ else 0


if __name__ == "__main__":
    sys.exit(main())
