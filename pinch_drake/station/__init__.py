"""Stations: the world the controller acts on, behind one set of port names (DESIGN.md)."""

from __future__ import annotations

from pydrake.systems.framework import Diagram

from pinch_drake.scenario import Scenario
from pinch_drake.station.reference import make_reference_station
from pinch_drake.station.sim import make_sim_station

STATION_KINDS = ("sim", "reference")


def make_station(scenario: Scenario, kind: str = "sim") -> Diagram:
    """Builds the station of the given kind for the scenario."""
    if kind == "sim":
        return make_sim_station(scenario)
    if kind == "reference":
        return make_reference_station(scenario)
    raise ValueError(f"unknown station kind '{kind}' (available: {', '.join(STATION_KINDS)})")
