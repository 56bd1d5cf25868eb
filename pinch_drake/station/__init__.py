"""Stations: the world the controller acts on, behind one set of port names (docs/DESIGN.md).

Every ``make_*_station`` returns a ``Station``: the sub-diagram (named ``station``) plus what a
caller would otherwise have to guess about it. The registry that picks a station by kind is
``pinch_drake.diagram.make_station`` (the hardware station lives with the wire protocol, above
this package).
"""

from __future__ import annotations

import dataclasses as dc
from typing import Callable

import numpy as np
from pydrake.multibody.plant import MultibodyPlant
from pydrake.systems.framework import Context, Diagram

STATION_KINDS = ("sim", "reference", "hardware")

# The ports every station exports (docs/DESIGN.md, "One diagram, three stations").
FINGER_PORTS = ("fingers.state_measured", "fingers.torque_measured", "fingers.torque_commanded")


@dc.dataclass(frozen=True)
class Station:
    """A station sub-diagram and its contract.

    ``kind``: one of STATION_KINDS. ``diagram``: the sub-diagram, named ``station``, with the
    ``fingers.*`` ports. ``cheats``: its cheat output ports (ground truth no hardware has, e.g.
    ``contact_truth.contact_frames``; empty on hardware). ``logged``: the output ports worth
    recording in a run, logger name -> port name. ``plant``: the MultibodyPlant whose state
    layout ``plant_state`` has (the sim station's own plant; None on hardware).
    ``initializer(station_context)`` puts the station in the scenario's initial grasp and
    returns q = [q1; q2] (None on hardware, whose state comes off the wire).
    """

    kind: str
    diagram: Diagram
    cheats: frozenset
    logged: dict
    plant: MultibodyPlant | None = None
    initializer: Callable[[Context], np.ndarray] | None = None

    def has_cheat(self, port: str) -> bool:
        return port in self.cheats

    def port(self, name: str):
        """The exported output port ``name``."""
        return self.diagram.GetOutputPort(name)

    def set_initial_state(self, root_context: Context) -> np.ndarray:
        """Puts the station (inside the diagram whose root context this is) in the scenario's
        initial grasp; returns q = [q1; q2]."""
        if self.initializer is None:
            raise RuntimeError(f"the {self.kind} station's state comes from the hand, it cannot "
                               f"be set")
        return self.initializer(self.diagram.GetMyMutableContextFromRoot(root_context))


def cheat_ports(diagram: Diagram, shared=FINGER_PORTS) -> frozenset:
    """Every output port of ``diagram`` that is not one of the ``shared`` ports."""
    names = {diagram.get_output_port(i).get_name() for i in range(diagram.num_output_ports())}
    return frozenset(names - set(shared))
