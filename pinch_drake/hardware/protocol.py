"""Modes and safety reasons shared by both ends of the wire (hardware/README.md)."""

from __future__ import annotations

import enum
import time

from pinch_drake.hardware.lcmtypes import hand_command_t

MODE_NONE = hand_command_t.MODE_NONE
MODE_HOLD = hand_command_t.MODE_HOLD
MODE_POSITION = hand_command_t.MODE_POSITION
MODE_TORQUE = hand_command_t.MODE_TORQUE
MODES = (MODE_NONE, MODE_HOLD, MODE_POSITION, MODE_TORQUE)
MODE_NAMES = {MODE_NONE: "none", MODE_HOLD: "hold", MODE_POSITION: "position",
              MODE_TORQUE: "torque"}


class Reason(enum.IntEnum):
    """Why a side is not passing commands through (0: it is). Logged as a number, named in JSON."""

    OK = 0
    NO_STATUS = 1          # controller: no valid status yet, nothing is published
    STALE_STATUS = 2       # controller: newest status older than stale_status
    ESTOP = 3              # either side: e-stop latched
    NONFINITE_TORQUE = 4   # controller: the controller's torque is not finite
    NO_COMMAND = 5         # hand: no accepted command yet (or MODE_NONE)
    GUARD_TIME = 6         # hand: a command arrived within command_guard_time of its first status
    STALE_COMMAND = 7      # hand: newest accepted command older than stale_command
    INVALID_COMMAND = 8    # hand: the newest command was rejected (non-finite, size, mode, seq)

    @property
    def label(self) -> str:
        return self.name.lower()


def wall_utime() -> int:
    """The wall clock both sides stamp messages with [us since the Unix epoch]."""
    return time.time_ns() // 1000
