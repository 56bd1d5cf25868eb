"""A systematic error in the measured contact frames, for the robustness run of Fig. sysfp090err."""

from __future__ import annotations

import math

from pydrake.systems.framework import BasicVector, LeafSystem

from pinch_drake import contact_frames


class ContactFrameError(LeafSystem):
    """Turns each measured contact frame i by ``errors_deg[i]`` about its own t_y axis.

    Input and output ``contact_frames`` [t_x1, t_y1, t_x2, t_y2]: t_y stays, and t_x becomes
    t_x cos e - n_z sin e (the frame turned by e about t_y, n_z = t_x x t_y), so the surface the
    controller believes in is tilted by e against the true one.
    """

    def __init__(self, errors_deg):
        super().__init__()
        self._cos_sin = [(math.cos(math.radians(e)), math.sin(math.radians(e))) for e in errors_deg]
        self._input = self.DeclareVectorInputPort("contact_frames", 12)
        self.DeclareVectorOutputPort("contact_frames", 12, self._calc,
                                     prerequisites_of_calc={self._input.ticket()})

    def _calc(self, context, output: BasicVector) -> None:
        t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(self._input.Eval(context))
        turned = [c * t_x - s * contact_frames.normal(t_x, t_y)
                  for t_x, t_y, (c, s) in ((t_x1, t_y1, self._cos_sin[0]),
                                           (t_x2, t_y2, self._cos_sin[1]))]
        output.SetFromVector(contact_frames.pack(turned[0], t_y1, turned[1], t_y2))
