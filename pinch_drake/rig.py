"""A scenario resolved, once, into the objects the systems are built from.

The scenario file says *what* to run; the ``Rig`` holds what that resolves to: the hand (its
kinematics built once, ``Hand.kinematics``) and the object's model (mass, inertia, surface). The
stations, the controller side and the analyses receive the rig instead of re-deriving these from
the scenario.
"""

from __future__ import annotations

import dataclasses as dc
import functools

from pinch_drake.hand import Hand, HandError, scenario_hand
from pinch_drake.object_model import ObjectModel, scenario_object_model
from pinch_drake.scenario import Scenario, ScenarioError


@dc.dataclass(frozen=True)
class Rig:
    """``scenario`` (as run: jittered by its seed if it asks for it, see ``scenario.perturbed``),
    its ``hand`` (fingers 1 and 2 the scenario's ``hand_fingers``) and, built on first use, its
    ``object_model``."""

    scenario: Scenario
    hand: Hand

    @functools.cached_property
    def object_model(self) -> ObjectModel:
        return scenario_object_model(self.scenario)


def resolve(scenario: Scenario) -> Rig:
    """The rig of ``scenario``; ScenarioError naming ``hand``/``hand_fingers`` if they do not
    name a bundled hand."""
    try:
        return Rig(scenario, scenario_hand(scenario))
    except HandError as e:
        raise ScenarioError(str(e)) from None
