"""Safety reasons and the clock shared by both ends of the wire (hardware/README.md); the modes
on the wire are control.modes'."""

from __future__ import annotations

import enum
import time

from pinch_drake.control.modes import MODE_NAMES
from pinch_drake.hardware.lcmtypes import hand_command_t

# The modes are the control layer's; the wire's constants must be the same numbers.
for _mode, _name in MODE_NAMES.items():
    if getattr(hand_command_t, f"MODE_{_name.upper()}") != _mode:
        raise ImportError(f"hand_command_t.MODE_{_name.upper()} is not control.modes' {_mode}")


class Reason(enum.IntEnum):
    """Why a side is not passing commands through (0: it is). Logged as a number, named in JSON;
    the hand's ``label`` is its status's ``fault`` ("" for OK; hardware/README.md, "Faults")."""

    OK = 0
    NO_STATUS = 1          # controller: no valid status yet, nothing is published
    STALE_STATUS = 2       # controller: newest status older than stale_status
    ESTOP = 3              # either side: e-stop latched
    NONFINITE_TORQUE = 4   # controller: the controller's torque is not finite
    NO_COMMAND = 5         # hand: no accepted command yet (or MODE_NONE)
    GUARD_TIME = 6         # hand: a command arrived within command_guard_time of its first status
    STALE_COMMAND = 7      # hand: newest accepted command older than stale_command
    INVALID_COMMAND = 8    # controller: the controller asked for no mode or an unknown one, or
    #                        a non-finite position target
    OVERRUN = 9            # controller: its decision came more than stale_status after the last
    NO_CONTACT_FRAMES = 10  # controller: TORQUE wished without a usable pose from both sensors

    @property
    def label(self) -> str:
        return self.name.lower()

    @property
    def fault(self) -> str:
        """The hand status's ``fault`` for this reason: "" for OK, else the label."""
        return "" if self == Reason.OK else self.label


# Each reason: (the side that logs it, when).
REASONS = {
    Reason.OK: ("both", "passing commands through / following them"),
    Reason.NO_STATUS: ("controller", "no valid status read yet: MODE_NONE commands"),
    Reason.STALE_STATUS: ("controller", "the newest status may be older than stale_status "
                                        "(or arrived before the first decision): HOLD"),
    Reason.ESTOP: ("both", "an e-stop is latched: HOLD"),
    Reason.NONFINITE_TORQUE: ("controller", "the control law gave a non-finite torque: HOLD"),
    Reason.NO_COMMAND: ("hand", "no command accepted yet, or the newest is MODE_NONE: HOLD"),
    Reason.GUARD_TIME: ("hand", "commands rejected within command_guard_time of its first "
                                "status: HOLD"),
    Reason.STALE_COMMAND: ("hand", "the newest accepted command is older than stale_command: "
                                   "HOLD"),
    Reason.INVALID_COMMAND: ("controller", "the controller side asked for MODE_NONE, an unknown "
                                           "mode or a non-finite target: HOLD"),
    Reason.OVERRUN: ("controller", "this decision came more than stale_status after the "
                                   "previous one (the loop stalled): HOLD, counted"),
    Reason.NO_CONTACT_FRAMES: ("controller", "TORQUE wished without a usable pose from both "
                                             "sensors (contact_frames_fallback hold): HOLD"),
}

# The reasons a hand reports as its status's fault (HandDriver's), and what each means.
HAND_FAULTS = {
    "": "following the newest accepted command",
    Reason.NO_COMMAND.label: "holding: no command accepted yet, or the newest is MODE_NONE",
    Reason.GUARD_TIME.label: "holding: commands arrived within command_guard_time of the hand's "
                             "first status and were rejected; none accepted yet",
    Reason.STALE_COMMAND.label: "holding: the newest accepted command is older than stale_command",
    Reason.ESTOP.label: "holding: an e-stop is latched",
}


def wall_utime() -> int:
    """The wall clock both sides stamp messages with [us since the Unix epoch]."""
    return time.time_ns() // 1000
