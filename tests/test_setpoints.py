"""PinchController's inputs beyond the paper (docs/beyond_the_paper.md): rolling set-points, a
run-time f_d, finger gravity compensation and a carried load, each against an independent oracle;
and the torques with none of them, bit for bit those the controller gave before they existed."""

import copy
from pathlib import Path

import numpy as np
import pytest

from test_controller import (CONFIG, HAND, NUM_JOINTS, Kinematics, make_context, paper_torques,
                             random_case, torques)

from pinch_drake.control import PinchController
from pinch_drake.hand import make_finger_plant

BEFORE = Path(__file__).parent / "data" / "controller_torques_before_setpoints.npz"


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


@pytest.fixture(scope="module")
def controller():
    return PinchController(CONFIG, HAND)


def _config(**fields):
    config = copy.deepcopy(CONFIG)
    for name, value in fields.items():
        setattr(config, name, value)
    return config


@pytest.mark.parametrize("connect_zeros", [False, True], ids=["unconnected", "zero_inputs"])
def test_zero_setpoints_give_the_torques_of_before_bit_for_bit(controller, connect_zeros):
    """40 states (half with a previous step) recorded with the controller as it was before the
    set-points (tests/data/controller_torques_before_setpoints.npz): the same torques exactly,
    the set-point and f_d inputs unconnected or fixed at [0, 0] and CONFIG.f_d."""
    data = np.load(BEFORE)
    for k in range(len(data["q"])):
        previous = data["previous_q"][k]
        context = make_context(controller, data["q"][k], data["v"][k], data["frames"][k],
                               data["rolling"][k], None if np.isnan(previous[0]) else previous)
        if connect_zeros:
            controller.GetInputPort("rolling_setpoint").FixValue(context, np.zeros(2))
            controller.GetInputPort("f_d").FixValue(context, [CONFIG.f_d])
        np.testing.assert_array_equal(controller.GetOutputPort("joint_torques").Eval(context),
                                      data["torques"][k])


def test_setpoints_move_the_zero_of_the_rolling_terms(controller, kin):
    """With set-points [phi*, psi*] the torques are eq. (control) at phi - phi*, psi - psi*
    (the oracle: paper_torques with phi2 and psi1 lowered by the set-points)."""
    rng = np.random.default_rng(21)
    for _ in range(10):
        q, v, frames, rolling = random_case(kin, rng)
        setpoint = rng.uniform(-0.6, 0.6, 2)
        context = make_context(controller, q, v, frames, rolling)
        controller.GetInputPort("rolling_setpoint").FixValue(context, setpoint)
        shifted = rolling - np.array([0.0, setpoint[0], setpoint[1], 0.0])
        np.testing.assert_allclose(controller.GetOutputPort("joint_torques").Eval(context),
                                   paper_torques(kin, q, v, frames, shifted), rtol=1e-6, atol=1e-7)
        np.testing.assert_array_equal(controller.GetOutputPort("command").Eval(context)[1:3],
                                      setpoint)


def test_config_setpoints_are_used_when_the_input_is_unconnected(kin):
    config = _config(rolling_setpoint=[0.2, -0.3])
    rng = np.random.default_rng(22)
    q, v, frames, rolling = random_case(kin, rng)
    shifted = rolling - np.array([0.0, 0.2, -0.3, 0.0])
    np.testing.assert_allclose(torques(PinchController(config, HAND), q, v, frames, rolling),
                               paper_torques(kin, q, v, frames, shifted), rtol=1e-6, atol=1e-7)


def test_f_d_input_replaces_the_configured_grasp_force(controller, kin):
    """u with the f_d input at 6.5 N = eq. (control) with f_d = 6.5 N (force and rolling terms)."""
    rng = np.random.default_rng(23)
    q, v, frames, rolling = random_case(kin, rng)
    context = make_context(controller, q, v, frames, rolling)
    controller.GetInputPort("f_d").FixValue(context, [6.5])
    np.testing.assert_allclose(controller.GetOutputPort("joint_torques").Eval(context),
                               paper_torques(kin, q, v, frames, rolling, _config(f_d=6.5)),
                               rtol=1e-6, atol=1e-7)


def test_gravity_compensation_cancels_the_fingers_potential_gradient(kin):
    """The added torque is +dU/dq, U the fingers' gravitational potential energy, differenced
    on a separate plant (not CalcGravityGeneralizedForces)."""
    plant, _ = make_finger_plant(HAND)
    pc = plant.CreateDefaultContext()

    def potential(q):
        plant.SetPositions(pc, q)
        return plant.CalcPotentialEnergy(pc)

    compensated = PinchController(_config(gravity_compensation=True), HAND)
    plain = PinchController(CONFIG, HAND)
    rng = np.random.default_rng(24)
    h = 1e-6
    for _ in range(5):
        q, v, frames, rolling = random_case(kin, rng)
        delta = (torques(compensated, q, v, frames, rolling)
                 - torques(plain, q, v, frames, rolling))
        grad = np.array([(potential(q + h * e) - potential(q - h * e)) / (2 * h)
                         for e in np.eye(NUM_JOINTS)])
        assert np.abs(grad).max() > 1e-3  # the fingers weigh something here
        np.testing.assert_allclose(delta, grad, atol=1e-7)


def _at_contact(kin, q, frames, forces):
    """Torques of force F_i applied at tip i's contact point p_ti + r n_zi (n_zi the measured
    normal): J_vi^T F_i + J_wi^T (r n_zi x F_i), with finite-difference Jacobians."""
    out = []
    for i, F in enumerate(forces):
        J_v, J_w = kin.jacobians(q, i)
        n = np.cross(frames[6 * i:6 * i + 3], frames[6 * i + 3:6 * i + 6])
        out.append(J_v.T @ F + J_w.T @ (CONFIG.r * np.cross(n, F)))
    return np.concatenate(out)


def test_load_mass_adds_half_the_weight_to_each_tip_force(kin):
    """load_mass m: each finger adds -m g / 2 (g = [0, 0, -9.81], the tips pushing up) at its
    contact point, so that the rolling term need not react its moment about the tip centre."""
    m = 0.05
    loaded = PinchController(_config(load_mass=m), HAND)
    plain = PinchController(CONFIG, HAND)
    rng = np.random.default_rng(25)
    q, v, frames, rolling = random_case(kin, rng)
    delta = torques(loaded, q, v, frames, rolling) - torques(plain, q, v, frames, rolling)
    lift = np.array([0.0, 0.0, 0.5 * m * 9.81])
    np.testing.assert_allclose(delta, _at_contact(kin, q, frames, [lift, lift]), atol=1e-8)


def test_grasp_line_term_turns_the_grasp_line_towards_e_star(controller, kin):
    """With grasp_line e*: the forces -F, +F on tips 1, 2 at their contact points, F = k (I -
    t1t2 t1t2^T) e* / |d|, k = orientation_stiffness, d = p_t2 - p_t1: the negative gradient of
    k (1 - t1t2 . e*) with respect to p_t2 (checked by finite differences), so its power on a
    motion of the tip centres alone is -d/dt of that potential."""
    rng = np.random.default_rng(26)
    k = CONFIG.orientation_stiffness
    h = 1e-7
    for _ in range(10):
        q, v, frames, rolling = random_case(kin, rng)
        e = rng.normal(size=3)
        e /= np.linalg.norm(e)
        rest = np.zeros(NUM_JOINTS)
        context = make_context(controller, q, rest, frames, rolling)
        controller.GetInputPort("grasp_line").FixValue(context, e)
        delta = (controller.GetOutputPort("joint_torques").Eval(context)
                 - torques(controller, q, rest, frames, rolling))
        d = kin.position(q, 1) - kin.position(q, 0)

        def potential(d):
            return k * (1.0 - d @ e / np.linalg.norm(d))

        F = -np.array([(potential(d + h * u) - potential(d - h * u)) / (2 * h)
                       for u in np.eye(3)])
        np.testing.assert_allclose(delta, _at_contact(kin, q, frames, [-F, F]), atol=1e-7)
        assert controller.GetOutputPort("command").Eval(context)[6] == k


@pytest.mark.slow
def test_verify_passivity_passes_with_setpoints_on_the_reference_station():
    """The appendix's check with phi* = 0.1, psi* = 0.05 rad: energy balance, dV/dt <= 0 and
    condition 3 as psi - psi* = beta_psi, phi - phi* = beta_phi (about 60 s)."""
    from pinch_drake.analysis.passivity import verify_passivity
    from pinch_drake.scenario import load_scenario

    scenario = load_scenario("sim_cube", ["controller.rolling_setpoint=[0.1, 0.05]"])
    result = verify_passivity(scenario, "reference", 10.0, progress=False)
    assert result.passed, result.reasons
    assert result.report["rolling_setpoint"] == [0.1, 0.05]
    phi1, phi2, psi1, psi2 = result.log.signals["rolling_angles"][:, -1]
    # the cube's beta are 0: the grasp settled at the set-points, not at the paper's zero
    assert phi2 - phi1 == pytest.approx(0.1, abs=2e-3)
    assert psi1 - psi2 == pytest.approx(0.05, abs=2e-3)


@pytest.mark.parametrize("port, value", [("f_d", [np.nan]), ("f_d", [0.0]),
                                         ("rolling_setpoint", [np.inf, 0.0]),
                                         ("grasp_line", [np.nan, 0.0, 1.0])])
def test_a_bad_run_time_input_is_an_error_not_a_torque(controller, kin, port, value):
    rng = np.random.default_rng(27)
    q, v, frames, rolling = random_case(kin, rng)
    context = make_context(controller, q, v, frames, rolling)
    controller.GetInputPort(port).FixValue(context, value)
    with pytest.raises(RuntimeError, match="non-finite set-point or f_d"):
        controller.GetOutputPort("joint_torques").Eval(context)
