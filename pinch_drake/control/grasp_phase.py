"""The grasp's two phases (paper, section "System Integration"): closing in position mode until
both sensors detect contact, then grasping in torque mode under eq. (control)."""

from __future__ import annotations

import enum

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake.control.modes import MODE_HOLD, MODE_POSITION, MODE_TORQUE
from pinch_drake.scenario import PhasesConfig


class Phase(enum.IntEnum):
    CLOSING = 0       # position mode to the closing targets
    GRASPING = 1      # torque mode, PinchController enabled
    TIMED_OUT = 2     # closing found no contact on both tips in time: HOLD where the joints were

    @property
    def label(self) -> str:
        return self.name.lower()


# Discrete state: [phase, t_contact1, t_contact2, t_switch, t_both (both flags up since),
#                  t_lost (a flag down since, while grasping), losses, t_closing (this closing's
#                  start), q_c (n): the position command]
_PHASE, _C1, _C2, _SWITCH, _BOTH, _LOST, _LOSSES, _CLOSING, _HEAD = range(9)
_NEVER = np.nan


class GraspPhaseLogic(LeafSystem):
    """Closing -> grasping on both contact flags; back to closing when a contact is lost.

    Inputs ``contact`` [c1, c2] (1: touching; TactileEstimator ``contact`` outputs or
    TruthContactFlags) and ``finger_state`` [q; v]. Outputs ``mode`` (control.modes MODE_*:
    POSITION while closing, TORQUE while grasping, HOLD where the joints were when a closing
    found no contact on both tips within ``config.closing_timeout`` s), ``position_commanded``
    (while closing: from ``start_q``, or from where the joints were when a closing restarts,
    towards ``config.closing_q`` at ``config.closing_speed`` rad/s per joint), ``grasping`` (1 while
    PinchController must run; 0 holds its rolling angles at zero, so they restart at zero when
    grasping begins) and ``phase`` [phase, t_contact1, t_contact2, t_switch, losses] (times of
    the latest first detection and switch, NaN before).

    Both flags must stay up for ``config.contact_debounce`` s to switch (a chattering flag does
    not). While grasping, a flag down for longer than ``config.contact_loss_timeout`` s counts as
    a lost contact: the logic re-closes (position mode to the closing targets, controller off),
    because the object is still between the fingers and squeezed by the other one, so closing
    again re-establishes the pinch; releasing would drop it. Updated every ``period`` s.
    """

    def __init__(self, config: PhasesConfig, period: float, start_q):
        super().__init__()
        self._config = config
        self._period = period
        self._target = np.asarray(config.closing_q, dtype=float)
        n = self._n = self._target.size
        self._contact = self.DeclareVectorInputPort("contact", 2)
        self._state = self.DeclareVectorInputPort("finger_state", 2 * n)
        initial = np.concatenate(([Phase.CLOSING, _NEVER, _NEVER, _NEVER, _NEVER, _NEVER, 0.0, 0.0],
                                  start_q))
        self._xd = self.DeclareDiscreteState(initial)
        self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareVectorOutputPort("mode", 1, self._calc_mode, ticket)
        self.DeclareVectorOutputPort("position_commanded", n, self._calc_position, ticket)
        self.DeclareVectorOutputPort("grasping", 1, self._calc_grasping, ticket)
        self.DeclareVectorOutputPort("phase", 5, self._calc_phase, ticket)

    def _update(self, context, discrete_state) -> None:
        s = context.get_discrete_state(self._xd).value().copy()
        t = context.get_time()
        c = self._config
        touching = self._contact.Eval(context) > 0.5
        phase = Phase(int(s[_PHASE]))
        if phase == Phase.CLOSING:
            step = self._target - s[_HEAD:]
            s[_HEAD:] += np.clip(step, -c.closing_speed * self._period, c.closing_speed * self._period)
            for i in range(2):
                if touching[i] and np.isnan(s[_C1 + i]):
                    s[_C1 + i] = t
                elif not touching[i]:
                    s[_C1 + i] = _NEVER  # first detection of the current closing, debounced below
            if touching.all():
                s[_BOTH] = t if np.isnan(s[_BOTH]) else s[_BOTH]
                if t - s[_BOTH] >= c.contact_debounce:
                    s[_PHASE], s[_SWITCH], s[_LOST] = Phase.GRASPING, t, _NEVER
            else:
                s[_BOTH] = _NEVER
                if t - s[_CLOSING] >= c.closing_timeout:
                    s[_PHASE] = Phase.TIMED_OUT
                    s[_HEAD:] = self._q(context)
        elif phase == Phase.GRASPING:
            if touching.all():
                s[_LOST] = _NEVER
            else:
                s[_LOST] = t if np.isnan(s[_LOST]) else s[_LOST]
                if t - s[_LOST] > c.contact_loss_timeout:
                    s[_PHASE], s[_BOTH], s[_CLOSING] = Phase.CLOSING, _NEVER, t
                    s[_HEAD:] = self._q(context)
                    s[_LOSSES] += 1
        discrete_state.set_value(self._xd, s)

    def set_start_position(self, context, q) -> None:
        """The closing's position command starts from ``q`` instead of ``start_q`` (on hardware,
        where the hand's first status says the joints are)."""
        context.get_mutable_discrete_state(self._xd).get_mutable_value()[_HEAD:] = q

    def _q(self, context) -> np.ndarray:
        return self._state.Eval(context)[:self._n]

    def _s(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).value()

    def _calc_mode(self, context, output: BasicVector) -> None:
        phase = Phase(int(self._s(context)[_PHASE]))
        output.SetAtIndex(0, {Phase.CLOSING: MODE_POSITION, Phase.GRASPING: MODE_TORQUE,
                              Phase.TIMED_OUT: MODE_HOLD}[phase])

    def _calc_position(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._s(context)[_HEAD:])

    def _calc_grasping(self, context, output: BasicVector) -> None:
        output.SetAtIndex(0, float(self._s(context)[_PHASE] == Phase.GRASPING))

    def _calc_phase(self, context, output: BasicVector) -> None:
        s = self._s(context)
        output.SetFromVector(s[[_PHASE, _C1, _C2, _SWITCH, _LOSSES]])


class TruthContactFlags(LeafSystem):
    """The sim station's ground truth as contact flags: tip i touches when its signed distance is
    <= 0 or it applies a force. Inputs ``signed_distance`` (2), ``contact_forces`` [f1; f2] (6);
    output ``contact`` [c1, c2]."""

    def __init__(self):
        super().__init__()
        self._distance = self.DeclareVectorInputPort("signed_distance", 2)
        self._forces = self.DeclareVectorInputPort("contact_forces", 6)
        self.DeclareVectorOutputPort("contact", 2, self._calc)

    def _calc(self, context, output: BasicVector) -> None:
        d = self._distance.Eval(context)
        f = self._forces.Eval(context).reshape(2, 3)
        output.SetFromVector(((d <= 0) | (np.linalg.norm(f, axis=1) > 0)).astype(float))
