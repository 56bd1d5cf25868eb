"""Shared, session-wide fixtures: each simulation the tests look at runs once per session.

Tests receive logs through ``simulated(name, duration, station_kind="sim", *overrides)``: the
first call runs `simulate`, later calls with the same arguments get the same SimulationLog
(which tests read and never change).
"""

import pytest


@pytest.fixture(scope="session")
def simulated():
    from pinch_drake.scenario import load_scenario
    from pinch_drake.simulation import simulate

    runs = {}

    def run(name: str, duration: float, station_kind: str = "sim", *overrides: str):
        key = (name, duration, station_kind, overrides)
        if key not in runs:
            runs[key] = simulate(load_scenario(name, overrides), duration=duration,
                                 progress=False, station_kind=station_kind)
        return runs[key]

    return run


@pytest.fixture(scope="session")
def cube_3s(simulated):
    """sim_cube on the sim station for 3 s: the run most fast tests read."""
    return simulated("sim_cube", 3.0)
