"""The dissipation W of the paper's appendix and the work done by the torques, integrated in the
simulation itself, so that their integrals resolve every torque step."""

from __future__ import annotations

import math

import numpy as np
from pydrake.systems.framework import BasicVector, LeafSystem

from pydrake.multibody.plant import MultibodyPlant

from pinch_drake.rig import Rig


class DissipationMeter(LeafSystem):
    """State [int u.q' dt, int W_spin dt, int W_joint dt] [J], output ``energy``.

    With ``period`` 0 the state is continuous (for a continuous station); with the period of a
    discrete station it is discrete, summing h W at each step, which is exact for that station's
    piecewise-constant signals (and far cheaper than integrating them with error control).

    W_joint = sum_j k_vj q_j'^2 and W_spin = sum_i K_s (c1c2 . w_rel_i)^2, the two terms of W in
    the appendix (w_rel_i = w_ti - w_o). Inputs: ``joint_torques`` u, ``finger_state``
    [q1; q2; v1; v2], ``contact_points`` [c_1; c_2] and the station's ``plant_state`` (for w_o,
    in the layout of ``station_plant``, Station.plant).
    """

    def __init__(self, rig: Rig, station_plant: MultibodyPlant, period: float):
        super().__init__()
        kinematics, scenario = rig.hand.kinematics, rig.scenario
        self._plant, self._tips = kinematics.plant, kinematics.tip_frames
        n = self._n = self._plant.num_positions()
        self._context = self._plant.CreateDefaultContext()
        self._K_s = scenario.contact.spin_friction
        self._K_v = np.tile(np.asarray(scenario.controller.K_v, dtype=float), 2)
        body = station_plant.GetBodyByName("object")
        w0 = station_plant.num_positions() + body.floating_velocities_start_in_v()
        self._w_o = slice(w0, w0 + 3)
        self._u = self.DeclareVectorInputPort("joint_torques", n)
        self._x = self.DeclareVectorInputPort("finger_state", 2 * n)
        self._c = self.DeclareVectorInputPort("contact_points", 6)
        self._plant_state = self.DeclareVectorInputPort(
            "plant_state", station_plant.num_positions() + station_plant.num_velocities())
        self._period = period
        if period > 0:
            self.DeclareDiscreteState(3)
            self.DeclarePeriodicDiscreteUpdateEvent(period, 0.0, self._accumulate)
            state = self.xd_ticket()
        else:
            self.DeclareContinuousState(3)
            state = self.xc_ticket()
        self.DeclareVectorOutputPort("energy", 3, self._copy_state, {state})

    def _rates(self, context) -> list[float]:
        """[u.q', W_spin, W_joint] now."""
        x, c = self._x.Eval(context), self._c.Eval(context)
        v = x[self._n:]
        line = c[3:] - c[:3]
        line = line / math.sqrt(line @ line)
        w_o = self._plant_state.Eval(context)[self._w_o]
        self._plant.SetPositionsAndVelocities(self._context, x)
        spin = sum(self._K_s * (line @ (frame.CalcSpatialVelocityInWorld(self._context)
                                         .rotational() - w_o))**2 for frame in self._tips)
        return [self._u.Eval(context) @ v, spin, self._K_v @ v**2]

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        if self._period == 0:  # Drake calls it for a system with no continuous state too
            derivatives.get_mutable_vector().SetFromVector(self._rates(context))

    def _accumulate(self, context, discrete_state) -> None:
        energy = context.get_discrete_state(0).value()
        discrete_state.set_value(0, energy + self._period * np.asarray(self._rates(context)))

    def _copy_state(self, context, output: BasicVector) -> None:
        if self._period > 0:
            output.SetFromVector(context.get_discrete_state(0).value())
        else:
            output.SetFromVector(context.get_continuous_state_vector().CopyToVector())
