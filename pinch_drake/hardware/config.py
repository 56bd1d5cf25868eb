"""Typed configuration of the LCM deploy path: bus, channels and safety limits (hardware/README.md).

Loaded from YAML with Drake's ``yaml_load_typed`` (``--hardware-config FILE``), so a misspelt key is
an error naming the key. SI units: seconds, newtons, newton metres. (No ``from __future__ import
annotations`` here: yaml_load_typed reads the field types, which it would get as strings.)
"""

import dataclasses as dc
import typing
from pathlib import Path

from pinch_drake.validation import (ScenarioError, finite_nonnegative, finite_positive, load_typed,
                                    require)

DEFAULT_LCM_URL = "udpm://239.255.76.67:7667?ttl=0"
CONTACT_FRAMES_FALLBACKS = ("hold", "antipodal")


@dc.dataclass
class HardwareConfig:
    """Both sides of the wire read the same values.

    ``stale_status`` [s]: the controller holds when the newest status is older (5 control periods);
    ``stale_command`` [s]: the hand holds when the newest accepted command is older;
    ``command_guard_time`` [s]: the hand rejects every command for this long after its first status
    (a controller left running from before is not obeyed); ``tip_force_limit`` [N]: the continuous
    fingertip force the per-joint torque limits are derived from (hand.torque_limits), unless
    ``torque_limits`` [N m, per joint of one finger] gives them; ``torque_rate_limit`` [N m/s];
    ``hold_kp`` [N m/rad], ``hold_kd`` [N m s/rad]: the hand's joint PD for HOLD and POSITION;
    ``stale_pose`` [s]: the controller grasps (MODE_TORQUE) only while both sensors' newest
    valid poses are younger; ``contact_frames_fallback``: ``hold`` (the default: without them it
    holds) or ``antipodal`` (it grasps on the antipodal guess of the normals instead; the risk is
    in hardware/README.md, "Contact frames"); ``estop_repeat_period`` [s]: how often a latched
    e-stop is re-published by each side; ``fake_hand_time_step`` [s]: the fake hand's plant step
    and ``tactile_pose_period`` [s] the period of its tactile poses (see hardware/README.md, "Real
    time"). Every duration is in hand seconds (wall seconds x --real-time-rate).
    """

    lcm_url: str = DEFAULT_LCM_URL
    status_channel: str = "HAND_STATUS"
    command_channel: str = "HAND_COMMAND"
    estop_channel: str = "HAND_ESTOP"
    tactile_image_channel: str = "TACTILE_IMAGE_"
    tactile_pose_channel: str = "TACTILE_POSE_"
    stale_status: float = 0.005
    stale_command: float = 0.05
    command_guard_time: float = 0.2
    tip_force_limit: float = 10.0
    torque_limits: typing.List[float] = dc.field(default_factory=list)
    torque_rate_limit: float = 50.0
    hold_kp: float = 2.0
    hold_kd: float = 0.05
    stale_pose: float = 0.1
    contact_frames_fallback: str = "hold"
    estop_repeat_period: float = 0.02
    fake_hand_time_step: float = 0.001
    tactile_pose_period: float = 0.01

    def validate(self) -> None:
        """ScenarioError ``<field>: <what is valid>`` for the first field that cannot be used."""
        for name in ("stale_status", "stale_command", "tip_force_limit", "torque_rate_limit",
                     "stale_pose", "estop_repeat_period", "fake_hand_time_step",
                     "tactile_pose_period"):
            value = getattr(self, name)
            require(finite_positive(value), name, f"must be > 0, got {value}")
        for name in ("command_guard_time", "hold_kp", "hold_kd"):
            value = getattr(self, name)
            require(finite_nonnegative(value), name, f"must be >= 0, got {value}")
        require(self.contact_frames_fallback in CONTACT_FRAMES_FALLBACKS,
                "contact_frames_fallback", f"must be one of {', '.join(CONTACT_FRAMES_FALLBACKS)}, "
                f"got '{self.contact_frames_fallback}'")
        require(all(finite_positive(x) for x in self.torque_limits), "torque_limits",
                f"must all be > 0 N m, got {self.torque_limits}")


def load_hardware_config(path: str | None) -> HardwareConfig:
    """The defaults, or the file's values over them (the strict YAML reader of
    ``pinch_drake.validation``); raises ScenarioError naming the file and the field."""
    if path is None:
        return HardwareConfig()
    config = load_typed(HardwareConfig, Path(path), defaults=HardwareConfig())
    try:
        config.validate()
    except ScenarioError as e:
        raise ScenarioError(f"{path}: {e}") from None
    return config
