"""The paper's spin friction about the interaction line, the K_s Q_s w_rel terms of eqs. (sys1)-(sys2)."""

from __future__ import annotations

import math

import numpy as np
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import LeafSystem


class SpinFriction(LeafSystem):
    """Viscous friction K_s Q_s (w_t - w_o) between each tip and the object, Q_s = c1c2 c1c2^T.

    Each tip gets the torque -K_s Q_s w_rel_i and the object +K_s Q_s w_rel_i, so the pair does
    negative work only; nothing acts unless both tips touch the object. Input ports:
    ``body_spatial_velocities`` (the plant's), ``contact_points`` [c1; c2] and ``signed_distance``
    [d1, d2]. Output port: ``spatial_forces`` for the plant's applied spatial force input.
    """

    def __init__(self, plant, tip_bodies, object_body, K_s: float):
        super().__init__()
        self._tips = tuple(int(b.index()) for b in tip_bodies)
        self._object = int(object_body.index())
        self._K_s = K_s
        # The forces' bodies and points never change, only their torques: built once.
        self._forces = [_torque_on(body.index()) for body in (*tip_bodies, object_body)]
        self._velocities = self.DeclareAbstractInputPort(
            "body_spatial_velocities",
            plant.get_body_spatial_velocities_output_port().Allocate())
        self._points = self.DeclareVectorInputPort("contact_points", 6)
        self._distance = self.DeclareVectorInputPort("signed_distance", 2)
        self.DeclareAbstractOutputPort(
            "spatial_forces", plant.get_applied_spatial_force_input_port().Allocate,
            self._calc_forces,
            prerequisites_of_calc={self._velocities.ticket(), self._points.ticket(),
                                   self._distance.ticket()})

    def _calc_forces(self, context, output) -> None:
        d1, d2 = self._distance.Eval(context)
        if d1 > 0 or d2 > 0:
            output.set_value([])
            return
        V = self._velocities.Eval(context)
        c = self._points.Eval(context)
        line = c[3:] - c[:3]
        u = line / math.sqrt(line @ line)
        w_object = V[self._object].rotational()
        on_object = np.zeros(3)
        for force, tip in zip(self._forces, self._tips):
            tau = -self._K_s * u * (u @ (V[tip].rotational() - w_object))
            force.F_Bq_W = SpatialForce(tau=tau, f=_ZERO)
            on_object -= tau
        self._forces[-1].F_Bq_W = SpatialForce(tau=on_object, f=_ZERO)
        output.set_value(self._forces)  # copied into the port's std::vector


_ZERO = np.zeros(3)


def _torque_on(body_index) -> ExternallyAppliedSpatialForce:
    force = ExternallyAppliedSpatialForce()
    force.body_index = body_index
    force.p_BoBq_B = _ZERO
    return force
