"""The hand's joint modes, as the grasp-phase logic commands them and a joint driver obeys them.

The numbers are the wire's (hardware/lcmtypes/hand_command_t.lcm): pinch_drake.hardware.protocol
checks that they agree, so simulation does not depend on the wire format and the wire cannot
drift from it.
"""

MODE_NONE = 0  # no command: zero torque
MODE_HOLD = 1  # hold the joints at the commanded position (joint PD)
MODE_POSITION = 2  # track the commanded position (joint PD)
MODE_TORQUE = 3  # apply the commanded torque
MODES = (MODE_NONE, MODE_HOLD, MODE_POSITION, MODE_TORQUE)
MODE_NAMES = {MODE_NONE: "none", MODE_HOLD: "hold", MODE_POSITION: "position",
              MODE_TORQUE: "torque"}
