"""Stations: the world the controller acts on, behind one set of port names (DESIGN.md)."""

from __future__ import annotations

from pydrake.systems.framework import Diagram

from pinch_drake.scenario import Scenario
from pinch_drake.station.reference import make_reference_station
from pinch_drake.station.sim import make_sim_station

STATION_KINDS = ("sim", "reference", "hardware")


def make_station(scenario: Scenario, kind: str = "sim", **hardware) -> Diagram:
    """Builds the station of the given kind for the scenario.

    ``hardware`` holds the hardware station's ``lcm`` (a DrakeLcm) and ``config``
    (hardware.config.HardwareConfig), both optional.
    """
    if kind == "sim":
        return make_sim_station(scenario)
    if kind == "reference":
        return make_reference_station(scenario)
    if kind == "hardware":
        from pinch_drake.station.hardware import make_hardware_station

        return make_hardware_station(scenario, **hardware)
    raise ValueError(f"unknown station kind '{kind}' (available: {', '.join(STATION_KINDS)})")
