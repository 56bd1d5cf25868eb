"""The sim station's joint driver: the hand's modes (control.modes MODE_*) in simulation."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake.control.modes import MODE_HOLD, MODE_NONE, MODE_POSITION, MODE_TORQUE


class JointModeDriver(LeafSystem):
    """Joint torques from the commanded mode, as the hand's driver computes them.

    Inputs ``torque_commanded`` (n), optional ``mode`` (default MODE_TORQUE) and
    ``position_commanded`` (n), and ``state`` [q; v]. Output ``torque``: the commanded torque in
    MODE_TORQUE; a joint PD kp (q_c - q) - kd v in MODE_POSITION and MODE_HOLD; zero in MODE_NONE.
    Direct feedthrough, evaluated at every plant step.
    """

    def __init__(self, n: int, kp: float, kd: float):
        super().__init__()
        self._kp, self._kd, self._n = kp, kd, n
        self._torque = self.DeclareVectorInputPort("torque_commanded", n)
        self._mode = self.DeclareVectorInputPort("mode", 1)
        self._position = self.DeclareVectorInputPort("position_commanded", n)
        self._state = self.DeclareVectorInputPort("state", 2 * n)
        self.DeclareVectorOutputPort("torque", n, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        mode = int(self._mode.Eval(context)[0]) if self._mode.HasValue(context) else MODE_TORQUE
        if mode == MODE_TORQUE:
            output.SetFromVector(self._torque.Eval(context))
        elif mode in (MODE_POSITION, MODE_HOLD):
            x = self._state.Eval(context)
            output.SetFromVector(self._kp * (self._position.Eval(context) - x[:self._n])
                                 - self._kd * x[self._n:])
        elif mode == MODE_NONE:
            output.SetFromVector(np.zeros(self._n))
        else:
            raise RuntimeError(f"JointModeDriver: unknown mode {mode}")
