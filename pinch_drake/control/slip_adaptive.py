"""Slip-adaptive grasp force (docs/beyond_the_paper.md; the paper's conclusion: "increasing the
grasping force in case of slippage"): a slip signal raises f_d within limits, a quiet grasp
lowers it back to the nominal one."""

from __future__ import annotations

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake.control import step_kernel
from pinch_drake.hand import Hand
from pinch_drake.scenario import SlipAdaptiveConfig


class TipDriftSlipDetector(LeafSystem):
    """``slip_speed`` [m/s]: the speed of the tips' midpoint, |J_v1 v1 + J_v2 v2| / 2, from the
    ``finger_state`` alone, so every station has it (sim, reference, hardware). A pinch that
    holds still, or turns its object about the grasp's centre, keeps the midpoint still; an object
    sliding out of the grasp drags both tips along with it."""

    def __init__(self, hand: Hand):
        super().__init__()
        self._chains = step_kernel.tip_chains(hand.kinematics.plant, hand.kinematics.tip_frames)
        n = hand.num_joints
        self._J, self._p = np.zeros((12, n)), np.empty((2, 3))
        self._state = self.DeclareVectorInputPort("finger_state", 2 * n)
        self.DeclareVectorOutputPort("slip_speed", 1, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        x, c = self._state.Eval(context), self._chains
        n = x.size // 2
        self._J[:] = 0.0
        step_kernel.tip_kinematics(x, c.joints, c.index, c.tip, self._J, self._p)
        v = x[n:]
        midpoint = 0.5 * (self._J[3:6] @ v + self._J[9:12] @ v)
        output.SetAtIndex(0, float(np.linalg.norm(midpoint)))


class SlipAdaptiveForce(LeafSystem):
    """Output ``f_d`` [N] for PinchController's ``f_d`` input, from input ``slip_speed`` [m/s].

    Every ``config.period`` s: while slip_speed > ``config.threshold``, f_d rises at
    ``config.rise_rate`` N/s up to ``config.max_ratio`` f_nominal; once it has stayed below for
    ``config.hold`` s, f_d falls at ``config.fall_rate`` N/s back to f_nominal. Discrete state
    [f_d, time of the last slip sample]."""

    def __init__(self, config: SlipAdaptiveConfig, f_nominal: float):
        super().__init__()
        self._config, self._nominal = config, f_nominal
        self._slip = self.DeclareVectorInputPort("slip_speed", 1)
        self._x = self.DeclareDiscreteState(np.array([f_nominal, -np.inf]))
        self.DeclarePeriodicDiscreteUpdateEvent(config.period, 0.0, self._update)
        self.DeclareVectorOutputPort(
            "f_d", 1, lambda context, output: output.SetAtIndex(
                0, context.get_discrete_state(self._x).value()[0]),
            prerequisites_of_calc={self.xd_ticket()})

    def _update(self, context, discrete_state) -> None:
        c = self._config
        f_d, last = context.get_discrete_state(self._x).value()
        t = context.get_time()
        if self._slip.Eval(context)[0] > c.threshold:
            f_d, last = min(c.max_ratio * self._nominal, f_d + c.rise_rate * c.period), t
        elif t - last >= c.hold:
            f_d = max(self._nominal, f_d - c.fall_rate * c.period)
        discrete_state.set_value(self._x, [f_d, last])
