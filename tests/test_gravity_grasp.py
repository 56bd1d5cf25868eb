"""The grasp that carries its load (docs/beyond_the_paper.md): sim_cube_gravity, a 50 g cube with
gravity on the fingers and the object, judged from the contact results and the plant's state."""

import numpy as np
import pytest


@pytest.mark.slow
def test_sim_cube_gravity_squeezes_at_f_d_and_carries_the_weight(simulated):
    """After 3 s: the squeeze |f_1 - f_2| / 2 within 1 % of f_d, f_1 + f_2 = m g within 1 %,
    and the cube still (about 30 s)."""
    log = simulated("sim_cube_gravity", 3.0)
    f = log.signals["contact_forces"][:, -1]
    assert np.linalg.norm(f[:3] - f[3:]) / 2 == pytest.approx(4.0, rel=0.01)
    assert np.linalg.norm(f[:3] + f[3:]) == pytest.approx(0.05 * 9.81, rel=0.01)
    plant = log.plant
    z = log.signals["plant_state"][plant.GetBodyByName("object").floating_positions_start() + 6]
    k = np.searchsorted(log.t, 2.0)
    assert abs(z[-1] - z[k]) < 2e-4  # m, over the last second
