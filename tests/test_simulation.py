"""Closed-loop runs on the sim station: short runs here, full runs in benchmarks/."""

import numpy as np
import pytest

from pinch_drake.analysis.equilibrium import equilibrium_series
from pinch_drake.analysis.metrics import compute_metrics
from pinch_drake.analysis.storage import (contact_elastic_energy, contact_energy_bound,
                                          joint_dissipation, storage_function)
from pinch_drake.scenario import load_scenario
from pinch_drake.simulation import simulate


@pytest.fixture
def cube_run(cube_3s):
    return cube_3s


@pytest.mark.parametrize("name", ["sim_cube",
                                  pytest.param("sim_trapezoid", marks=pytest.mark.slow),
                                  pytest.param("sim_sphere", marks=pytest.mark.slow)])
def test_each_object_heads_for_the_equilibrium_manifold(simulated, name):
    """In 3 s the grasp force approaches f_d, t1t2 turns towards c1c2 and motion dies out."""
    log = simulated(name, 3.0)
    f_d = log.scenario.controller.f_d
    eq = equilibrium_series(log.signals, f_d, log.rig.hand)
    m = compute_metrics(log)
    assert m["contact_lost_at_s"] is None
    assert m["force_error_rel"] < 0.03
    assert eq.parallel_angle_deg[-1] < 0.5 * max(eq.parallel_angle_deg[1], 1.0)
    assert m["final_joint_speed_max"] < 0.1
    assert m["final_object_speed"]["linear"] < 5e-3


def test_bundled_scenarios_start_away_from_parallel():
    """Fig. sys00-like starts: t1t2 at least 5 deg from c1c2 (a sphere keeps them parallel)."""
    for name in ("sim_cube", "sim_trapezoid"):
        m = compute_metrics(simulate(load_scenario(name), duration=0.01, progress=False))
        assert m["initial_parallel_angle_deg"] >= 5.0, name


def test_storage_function_decreases_up_to_contact_energy(cube_run):
    """V alone may rise by what the compliant contacts give back; V + their elastic energy E_c
    never rises, and V(t) <= V(s) + B(s) with the generic bound B >= E_c (from the first sample
    with contact results)."""
    V = storage_function(cube_run)
    E_c = contact_elastic_energy(cube_run)
    total = V + E_c
    assert np.max(total - np.minimum.accumulate(total)) <= 1e-9
    rise_of_V = np.max(V - np.minimum.accumulate(V))
    assert 0 < rise_of_V <= E_c.max() < 0.01 * V[0]  # the contact term is real but small
    B = contact_energy_bound(cube_run)[1:]
    assert np.max(V[1:] - np.minimum.accumulate(V[1:] + B)) <= 0
    assert V[-1] < V[0]  # and it does dissipate


def test_joint_damping_accounts_for_most_of_the_energy_lost(cube_run):
    """V(0) - V(T) is the joint damping integral plus contact/spin losses, never less."""
    V = storage_function(cube_run)
    W = joint_dissipation(cube_run)
    dissipated = np.trapezoid(W[1:], cube_run.t[1:])
    lost = V[1] - V[-1]
    assert lost > 0.5 * dissipated
    assert lost >= dissipated - contact_energy_bound(cube_run)[1] - 1e-6


def test_seed_jitters_the_initial_grasp_reproducibly():
    s = load_scenario("sim_cube")
    s.initial.tip_jitter, s.initial.object_jitter_deg, s.seed = 0.003, 3.0, 7
    a = simulate(s, duration=0.01, progress=False)
    b = simulate(s, duration=0.01, progress=False)
    s.seed = 8
    c = simulate(s, duration=0.01, progress=False)
    qa, qb, qc = (log.signals["finger_state"][:8, 0] for log in (a, b, c))
    assert np.array_equal(qa, qb)
    assert np.abs(qa - qc).max() > 1e-3
    assert c.signals["signed_distance"][:, 0].max() < 0  # still in contact
