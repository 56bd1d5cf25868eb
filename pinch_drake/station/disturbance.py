"""External forces on the sim station's bodies: the pushes of the paper's Fig. perturbation.

Sim only: the station's ``disturbance.applied_spatial_force`` input (ExternallyAppliedSpatialForce
list) reaches the plant beside the spin friction; nothing that runs on hardware connects it.
"""

from __future__ import annotations

import numpy as np
from pydrake.common.value import AbstractValue
from pydrake.multibody.math import SpatialForce
from pydrake.multibody.plant import ExternallyAppliedSpatialForce
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake.rig import Rig
from pinch_drake.scenario import PulseConfig, ScenarioError
from pinch_drake.station import Station

PULSE_PERIOD = 0.001  # s: pulses switch on and off at the first multiple of it at or after an edge
_EDGE_TOLERANCE = 1e-9  # s, so that an edge on the grid is not missed by round-off

_FORCE_LIST = AbstractValue.Make([ExternallyAppliedSpatialForce()])


class ForcePulses(LeafSystem):
    """Rectangular force pulses (scenario.PulseConfig) on bodies of a plant.

    Each pulse's force is discrete state, switched every PULSE_PERIOD: on from the first tick at
    or after ``start`` until the first tick at or after ``start + duration``. Outputs
    ``spatial_forces`` (for the plant's applied-spatial-force input) and ``force`` [N], the sum of
    the forces applied now in the hand frame (for logs and plots).
    """

    def __init__(self, pulses: list[PulseConfig], body_indices: list):
        super().__init__()
        self._pulses = list(pulses)
        self._bodies = list(body_indices)
        self._forces = np.array([p.magnitude * np.asarray(p.direction, dtype=float)
                                 / np.linalg.norm(p.direction) for p in pulses]).reshape(-1, 3)
        self._xd = self.DeclareDiscreteState(3 * len(pulses))
        self.DeclarePeriodicDiscreteUpdateEvent(PULSE_PERIOD, 0.0, self._update)
        ticket = {self.xd_ticket()}
        self.DeclareAbstractOutputPort("spatial_forces", _FORCE_LIST.Clone, self._calc_spatial,
                                       prerequisites_of_calc=ticket)
        self.DeclareVectorOutputPort("force", 3, self._calc_force, ticket)

    def _update(self, context, discrete_state) -> None:
        t = context.get_time() + _EDGE_TOLERANCE
        on = np.array([p.start <= t < p.start + p.duration for p in self._pulses], dtype=float)
        discrete_state.set_value(self._xd, (on[:, None] * self._forces).ravel())

    def _active(self, context) -> np.ndarray:
        return context.get_discrete_state(self._xd).value().reshape(-1, 3)

    def _calc_spatial(self, context, output) -> None:
        forces = []
        for body, f in zip(self._bodies, self._active(context)):
            if f.any():
                applied = ExternallyAppliedSpatialForce()
                applied.body_index = body
                applied.p_BoBq_B = np.zeros(3)
                applied.F_Bq_W = SpatialForce(np.zeros(3), f)
                forces.append(applied)
        output.set_value(forces)

    def _calc_force(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._active(context).sum(axis=0))


def add_force_pulses(builder, station: Station, rig: Rig) -> ForcePulses:
    """ForcePulses of the scenario's ``perturbation`` on the sim ``station``'s fingers, connected
    to its ``disturbance.applied_spatial_force`` input. Raises ScenarioError naming the field for
    a station without that input or a link the finger does not have."""
    if not station.diagram.HasInputPort("disturbance.applied_spatial_force"):
        raise ScenarioError("perturbation: external force pulses need the sim station")
    plant, hand, pulses = station.plant, rig.hand, rig.scenario.perturbation.pulses
    bodies = []
    for k, pulse in enumerate(pulses):
        finger = plant.GetModelInstanceByName(hand.pinching[pulse.finger - 1])
        name = pulse.body or hand.tip_body
        if not plant.HasBodyNamed(name, finger):
            raise ScenarioError(f"perturbation.pulses[{k}].body: finger {pulse.finger} of hand "
                                f"{hand.name} has no link '{name}'")
        bodies.append(plant.GetBodyByName(name, finger).index())
    system = builder.AddNamedSystem("force_pulses", ForcePulses(pulses, bodies))
    builder.Connect(system.GetOutputPort("spatial_forces"),
                    station.diagram.GetInputPort("disturbance.applied_spatial_force"))
    return system
