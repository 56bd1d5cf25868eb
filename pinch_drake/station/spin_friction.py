"""The paper's spin friction about the interaction line, the K_s Q_s w_rel terms of eqs. (sys1)-(sys2)."""

from __future__ import annotations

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
        self._tips = tuple(b.index() for b in tip_bodies)
        self._object = object_body.index()
        self._K_s = K_s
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
        if np.any(self._distance.Eval(context) > 0):
            output.set_value([])
            return
        V = self._velocities.Eval(context)
        c = self._points.Eval(context)
        line = c[3:] - c[:3]
        u = line / np.linalg.norm(line)
        w_object = V[int(self._object)].rotational()
        forces = []
        on_object = np.zeros(3)
        for tip in self._tips:
            tau = -self._K_s * u * (u @ (V[int(tip)].rotational() - w_object))
            forces.append(_torque_on(tip, tau))
            on_object -= tau
        forces.append(_torque_on(self._object, on_object))
        output.set_value(forces)


def _torque_on(body_index, tau) -> ExternallyAppliedSpatialForce:
    force = ExternallyAppliedSpatialForce()
    force.body_index = body_index
    force.p_BoBq_B = np.zeros(3)
    force.F_Bq_W = SpatialForce(tau=tau, f=np.zeros(3))
    return force
