"""Errors in the measured contact frames: the systematic one of Fig. sysfp090err's robustness run,
and seeded random tilts standing in for the tactile estimator's error in sweeps."""

from __future__ import annotations

import numpy as np
from pydrake.math import RotationMatrix
from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake import contact_frames


class ContactFrameError(LeafSystem):
    """Turns each measured contact frame i by ``errors_deg[i]`` about its own t_y axis and, with
    ``noise_deg`` > 0 (standard deviations [deg] about t_x1, t_y1, t_x2, t_y2), by random tilts
    about its own t_x and t_y axes.

    Input and output ``contact_frames`` [t_x1, t_y1, t_x2, t_y2]. Frame i, F = [t_x t_y n_z]
    (n_z = t_x x t_y), becomes F R_y(e_i) R_x(a_i) R_y(b_i). Without noise t_y stays and t_x
    becomes t_x cos e - n_z sin e, so the surface the controller believes in is tilted by e
    against the true one. The tilts [a_1, b_1, a_2, b_2] are discrete state, drawn from
    N(0, noise_deg) at initialisation and every ``noise_period`` seconds by a generator seeded
    with (seed, update number), and held in between: reruns are identical.
    """

    def __init__(self, errors_deg, noise_deg=(0.0, 0.0, 0.0, 0.0), noise_period: float = 0.1,
                 seed: int = 0):
        super().__init__()
        self._turn = [RotationMatrix.MakeYRotation(np.radians(e)) for e in errors_deg]
        self._sigma = np.radians(np.asarray(noise_deg, dtype=float))
        self._period, self._seed = noise_period, seed
        self._input = self.DeclareVectorInputPort("contact_frames", 12)
        prerequisites = {self._input.ticket()}
        self._tilts = None
        if np.any(self._sigma > 0):
            self._tilts = self.DeclareDiscreteState(4)
            self.DeclareInitializationDiscreteUpdateEvent(self._draw)
            self.DeclarePeriodicDiscreteUpdateEvent(noise_period, 0.0, self._draw)
            prerequisites.add(self.discrete_state_ticket(self._tilts))
        self.DeclareVectorOutputPort("contact_frames", 12, self._calc,
                                     prerequisites_of_calc=prerequisites)

    def _draw(self, context, discrete_state) -> None:
        k = int(round(context.get_time() / self._period))
        tilts = np.random.default_rng([self._seed, k]).standard_normal(4) * self._sigma
        discrete_state.get_mutable_vector(self._tilts).SetFromVector(tilts)

    def _calc(self, context, output: BasicVector) -> None:
        frames = contact_frames.unpack(self._input.Eval(context))
        tilts = (np.zeros(4) if self._tilts is None
                 else context.get_discrete_state(self._tilts).value())
        turned = []
        for i in range(2):
            t_x, t_y = frames[2 * i], frames[2 * i + 1]
            F = np.column_stack([t_x, t_y, contact_frames.normal(t_x, t_y)])
            R = (self._turn[i] @ RotationMatrix.MakeXRotation(tilts[2 * i])
                 @ RotationMatrix.MakeYRotation(tilts[2 * i + 1])).matrix()
            turned += [F @ R[:, 0], F @ R[:, 1]]
        output.SetFromVector(contact_frames.pack(*turned))
