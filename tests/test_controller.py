"""PinchController against an independent numpy evaluation of eqs. (control) and (psiall).

The reference Jacobians are finite differences of the fingers' forward kinematics (tip-centre
position and rotation matrix), never the plant's own Jacobian, so a wrong Jacobian, frame, sign or
(-1)^i in the controller shows up here.
"""

import numpy as np
import pytest
from pydrake.systems.analysis import Simulator

from pydrake.multibody.tree import JacobianWrtVariable

from pinch_drake.control import PinchController, step_kernel
from pinch_drake.hand import make_finger_plant, make_hand, tip_frames
from pinch_drake.scenario import ControllerConfig

HAND = make_hand("sim_finger")
NUM_JOINTS, JOINTS_PER_FINGER = HAND.num_joints, HAND.joints_per_finger

CONFIG = ControllerConfig(f_d=3.7, K_v=[0.05, 0.06, 0.07, 0.08], r=0.015, control_period=0.002)
N_RANDOM = 20
H = 1e-6  # finite-difference step [rad]


class Kinematics:
    """Tip-centre positions and finite-difference Jacobians from a separate fingers-only plant."""

    def __init__(self):
        self.plant, instances = make_finger_plant(HAND)
        self.frames = tip_frames(self.plant, instances)
        self.context = self.plant.CreateDefaultContext()
        self.lower = self.plant.GetPositionLowerLimits()
        self.upper = self.plant.GetPositionUpperLimits()

    def _pose(self, q, i):
        self.plant.SetPositions(self.context, q)
        X = self.frames[i].CalcPoseInWorld(self.context)
        return X.translation().copy(), X.rotation().matrix().copy()

    def position(self, q, i):
        return self._pose(q, i)[0]

    def jacobians(self, q, i):
        """(J_v, J_w), each 3x4, of tip i with respect to finger i's own joints q_i."""
        _, R = self._pose(q, i)
        J_v, J_w = np.zeros((3, JOINTS_PER_FINGER)), np.zeros((3, JOINTS_PER_FINGER))
        for k in range(JOINTS_PER_FINGER):
            dq = np.zeros(NUM_JOINTS)
            dq[i * JOINTS_PER_FINGER + k] = H
            p_plus, R_plus = self._pose(q + dq, i)
            p_minus, R_minus = self._pose(q - dq, i)
            J_v[:, k] = (p_plus - p_minus) / (2 * H)
            W = (R_plus - R_minus) / (2 * H) @ R.T  # = [w_k]x
            J_w[:, k] = 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])
        return J_v, J_w

    def random_q(self, rng):
        return rng.uniform(self.lower, self.upper)


@pytest.fixture(scope="module")
def kin():
    return Kinematics()


@pytest.fixture(scope="module")
def controller():
    return PinchController(CONFIG, HAND)


def random_frames(rng):
    """[t_x1, t_y1, t_x2, t_y2] from two random rotations (right-handed, orthonormal)."""
    out = []
    for _ in range(2):
        Q, R = np.linalg.qr(rng.normal(size=(3, 3)))
        Q = Q @ np.diag(np.sign(np.diag(R)))
        if np.linalg.det(Q) < 0:
            Q[:, 2] *= -1
        out += [Q[:, 0], Q[:, 1]]
    return np.concatenate(out)


def fingers(frames):
    """[(t_x1, t_y1), (t_x2, t_y2)]."""
    return [(frames[0:3], frames[3:6]), (frames[6:9], frames[9:12])]


def expected_controller_frames(kin, q, frames):
    """The measured normals with tangents from +-u, u = H_y made orthogonal to t1t2 (the mirror
    convention), written out here independently of contact_frames.mirror_frames."""
    p_t1, p_t2 = kin.position(q, 0), kin.position(q, 1)
    t1t2 = (p_t2 - p_t1) / np.linalg.norm(p_t2 - p_t1)
    u = np.array([0.0, 1.0, 0.0]) - t1t2[1] * t1t2
    out = []
    for (t_x, t_y), sign in zip(fingers(frames), (1.0, -1.0)):
        n = np.cross(t_x, t_y)
        t_y_new = sign * (u - (u @ n) * n)
        t_y_new /= np.linalg.norm(t_y_new)
        out += [np.cross(t_y_new, n), t_y_new]
    return np.concatenate(out)


def test_controller_frames_keep_the_normals_and_mirror_the_tangents(controller, kin):
    """controller_frames: the input's normals, t_y from +-(H_y orthogonal to t1t2)."""
    rng = np.random.default_rng(5)
    for _ in range(N_RANDOM):
        q, v, frames, rolling = random_case(kin, rng)
        context = make_context(controller, q, v, frames, rolling)
        np.testing.assert_allclose(controller.GetOutputPort("controller_frames").Eval(context),
                                   expected_controller_frames(kin, q, frames), atol=1e-12)


def paper_torques(kin, q, v, frames, rolling, cfg=CONFIG):
    """Eq. (control) per finger i = 1, 2, exactly as printed, with eq. (psiall), on the
    controller's frames."""
    frames = expected_controller_frames(kin, q, frames)
    phi1, phi2, psi1, psi2 = rolling
    psi, phi = psi1 - psi2, phi2 - phi1  # eq. (psiall)
    p_t1, p_t2 = kin.position(q, 0), kin.position(q, 1)
    t1t2 = (p_t2 - p_t1) / np.linalg.norm(p_t2 - p_t1)
    K_v = np.diag(cfg.K_v)
    f_d, r = cfg.f_d, cfg.r
    u = []
    for i, (t_x, t_y) in zip((1, 2), fingers(frames)):
        J_v, J_w = kin.jacobians(q, i - 1)
        qdot_i = v[(i - 1) * JOINTS_PER_FINGER:i * JOINTS_PER_FINGER]
        u_i = (-K_v @ qdot_i
               - (-1) ** i * f_d * J_v.T @ t1t2
               - r * f_d * J_w.T @ ((-1) ** (i + 1) * t_x * np.sin(psi) - t_y * np.sin(phi)))
        u.append(u_i)
    return np.concatenate(u)


def make_context(controller, q, v, frames, rolling, previous_q=None):
    """The controller's context at state (q, v) with these rolling angles; ``previous_q``: the q
    of the previous step (None: no step yet)."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("finger_state").FixValue(context, np.concatenate([q, v]))
    controller.GetInputPort("contact_frames").FixValue(context, frames)
    stepped = np.r_[0.0, np.zeros(NUM_JOINTS)] if previous_q is None else np.r_[1.0, previous_q]
    context.SetDiscreteState(np.concatenate([rolling, stepped]))
    return context


def torques(controller, q, v, frames, rolling):
    context = make_context(controller, q, v, frames, rolling)
    return controller.GetOutputPort("joint_torques").Eval(context).copy()


def random_case(kin, rng):
    while True:
        q = kin.random_q(rng)
        if np.linalg.norm(kin.position(q, 1) - kin.position(q, 0)) > 0.01:
            break
    return q, rng.normal(scale=2.0, size=NUM_JOINTS), random_frames(rng), rng.uniform(-1.5, 1.5, 4)


def test_ports_and_attributes_have_the_documented_sizes(controller):
    """finger_state 16, contact_frames 12, enabled 1, rolling_setpoint 2, f_d 1, grasp_line 3
    (the last four optional) in; joint_torques 8, rolling_angles 4, controller_frames 12, command
    10 out;
    discrete state [4 rolling angles, stepped yet, q there]."""
    assert controller.GetInputPort("finger_state").size() == 2 * NUM_JOINTS == 16
    assert controller.GetInputPort("contact_frames").size() == 12
    assert controller.GetOutputPort("joint_torques").size() == NUM_JOINTS == 8
    assert controller.GetOutputPort("rolling_angles").size() == 4
    assert controller.GetInputPort("enabled").size() == 1
    assert controller.GetOutputPort("controller_frames").size() == 12
    assert controller.GetInputPort("rolling_setpoint").size() == 2
    assert controller.GetInputPort("f_d").size() == 1
    assert controller.GetOutputPort("command").size() == 10
    assert controller.GetInputPort("grasp_line").size() == 3
    assert controller.num_input_ports() == 6 and controller.num_output_ports() == 4
    context = controller.CreateDefaultContext()
    assert context.num_discrete_state_groups() == 1
    np.testing.assert_array_equal(context.get_discrete_state_vector().value(),
                                  np.zeros(5 + NUM_JOINTS))
    plant = controller.plant
    assert plant.is_finalized()
    assert plant.num_positions() == plant.num_velocities() == NUM_JOINTS
    assert len(controller.tip_frames) == 2
    assert all(f.name() == "tip_center" for f in controller.tip_frames)
    assert controller.tip_frames[0].model_instance() != controller.tip_frames[1].model_instance()


def test_rolling_angles_output_is_the_discrete_state(controller, kin):
    """rolling_angles reports [phi1, phi2, psi1, psi2] exactly as stored in the context."""
    rng = np.random.default_rng(1)
    q, v, frames, rolling = random_case(kin, rng)
    context = make_context(controller, q, v, frames, rolling)
    np.testing.assert_array_equal(controller.GetOutputPort("rolling_angles").Eval(context), rolling)


def test_joint_torques_match_eq_control_at_random_states(controller, kin):
    """u = eq. (control) per finger with finite-difference J_v, J_w, at 20 random states."""
    rng = np.random.default_rng(0)
    for _ in range(N_RANDOM):
        q, v, frames, rolling = random_case(kin, rng)
        expected = paper_torques(kin, q, v, frames, rolling)
        np.testing.assert_allclose(torques(controller, q, v, frames, rolling), expected,
                                   rtol=1e-6, atol=1e-7)


def test_tip_frames_sit_where_the_finger_model_puts_them(controller, kin):
    """The controller's plant and tip frames give the same tip positions as make_finger_plant(HAND)."""
    rng = np.random.default_rng(2)
    context = controller.plant.CreateDefaultContext()
    for _ in range(5):
        q = kin.random_q(rng)
        controller.plant.SetPositions(context, q)
        for i, frame in enumerate(controller.tip_frames):
            np.testing.assert_allclose(frame.CalcPoseInWorld(context).translation(),
                                       kin.position(q, i), atol=1e-12)


def expected_rates(kin, q, v, frames):
    """[phi1', phi2', psi1', psi2'] = [t_y1.w_t1, -t_y2.w_t2, t_x1.w_t1, t_x2.w_t2] on the
    controller's frames."""
    (t_x1, t_y1), (t_x2, t_y2) = fingers(expected_controller_frames(kin, q, frames))
    w = [kin.jacobians(q, i)[1] @ v[i * JOINTS_PER_FINGER:(i + 1) * JOINTS_PER_FINGER]
         for i in range(2)]
    return np.array([t_y1 @ w[0], -t_y2 @ w[1], t_x1 @ w[0], t_x2 @ w[1]])


def turns(kin, q, dq, frames):
    """[t_y1.dw_1, -t_y2.dw_2, t_x1.dw_1, t_x2.dw_2] with dw_i = J_wi(q) dq_i: the rates'
    projections of a joint displacement dq at q."""
    return expected_rates(kin, q, dq, frames)


def test_continuous_rolling_rates_are_the_paper_rates(kin):
    """With control_period 0 the rolling angles' derivatives are [t_y1.w_t1, -t_y2.w_t2,
    t_x1.w_t1, t_x2.w_t2] on the controller's frames."""
    controller = PinchController(ControllerConfig(**{**CONFIG.__dict__, "control_period": 0.0}),
                                 HAND)
    rng = np.random.default_rng(3)
    for _ in range(N_RANDOM):
        q, v, frames, rolling = random_case(kin, rng)
        context = controller.CreateDefaultContext()
        controller.GetInputPort("finger_state").FixValue(context, np.concatenate([q, v]))
        controller.GetInputPort("contact_frames").FixValue(context, frames)
        context.SetContinuousState(rolling)
        np.testing.assert_allclose(controller.EvalTimeDerivatives(context).CopyToVector(),
                                   expected_rates(kin, q, v, frames), rtol=1e-6, atol=1e-10)


def test_rolling_update_adds_the_tips_rotations_since_the_previous_step(controller, kin):
    """One periodic update adds the rates' projections of the joint displacement since the
    previous step (none at the first step), records this step's q, and the torques already use
    the advanced angles."""
    rng = np.random.default_rng(3)
    for _ in range(N_RANDOM):
        q, v, frames, rolling = random_case(kin, rng)
        previous = q - rng.normal(scale=1e-3, size=NUM_JOINTS)
        context = make_context(controller, q, v, frames, rolling, previous)
        updated = controller.EvalUniquePeriodicDiscreteUpdate(context).get_vector().value()
        advanced = rolling + turns(kin, q, q - previous, frames)
        np.testing.assert_allclose(updated[:4], advanced, rtol=1e-6, atol=1e-10)
        np.testing.assert_array_equal(updated[4:], np.r_[1.0, q])
        np.testing.assert_allclose(controller.GetOutputPort("joint_torques").Eval(context),
                                   paper_torques(kin, q, v, frames, advanced), rtol=1e-6, atol=1e-7)
        first = make_context(controller, q, v, frames, rolling)
        np.testing.assert_array_equal(
            controller.EvalUniquePeriodicDiscreteUpdate(first).get_vector().value()[:4], rolling)


def integrate_along(controller, samples, frames):
    """The rolling angles after periodic updates fed the joint positions ``samples`` in turn (the
    velocity input is left at zero: only the displacements between updates integrate)."""
    context = controller.CreateDefaultContext()
    controller.GetInputPort("contact_frames").FixValue(context, frames)
    state = controller.GetInputPort("finger_state")
    for q in samples:
        state.FixValue(context, np.concatenate([q, np.zeros(NUM_JOINTS)]))
        context.SetDiscreteState(controller.EvalUniquePeriodicDiscreteUpdate(context))
    return controller.GetOutputPort("rolling_angles").Eval(context).copy()


def test_rolling_angles_integrate_the_rates_along_a_path_however_it_is_sampled(controller, kin):
    """Along q(s) = q0 + s dq, s in [0, 1], the angles match the integral of the paper's rates
    (Simpson's rule on the independent rates): sampled evenly, and sampled with states repeated
    (a late hand status read twice) or missing (a dropped one), which v dt would count twice or
    lose."""
    rng = np.random.default_rng(4)
    q0, _, frames, _ = random_case(kin, rng)
    dq = rng.uniform(-0.05, 0.05, NUM_JOINTS)
    s = np.linspace(0.0, 1.0, 201)
    rates = np.array([turns(kin, q0 + sk * dq, dq, frames) for sk in s])
    expected = (s[1] - s[0]) / 3 * (rates[0] + rates[-1] + 4 * rates[1:-1:2].sum(axis=0)
                                   + 2 * rates[2:-1:2].sum(axis=0))
    assert np.max(np.abs(expected)) > 1e-3  # the path does roll the tips
    even = np.linspace(0.0, 1.0, 101)
    irregular = [sk for sk in even if rng.random() > 0.3 or sk in (0.0, 1.0)
                 for _ in range(rng.integers(1, 4))]
    for path in (even, irregular):
        np.testing.assert_allclose(integrate_along(controller, [q0 + sk * dq for sk in path],
                                                   frames), expected, rtol=1e-3, atol=1e-6)


def test_rolling_update_runs_at_the_control_period(controller, kin):
    """The update is periodic at control_period from t = 0: by t = 2.5 periods three updates,
    the first one recording q, the next two adding nothing at a fixed q."""
    attribute = controller.GetUniquePeriodicDiscreteUpdateAttribute()
    assert attribute.period_sec() == CONFIG.control_period and attribute.offset_sec() == 0.0
    rng = np.random.default_rng(4)
    q, v, frames, rolling = random_case(kin, rng)
    context = make_context(controller, q, v, frames, rolling)
    simulator = Simulator(controller, context)
    simulator.AdvanceTo(2.5 * CONFIG.control_period)
    np.testing.assert_allclose(context.get_discrete_state_vector().value(), np.r_[rolling, 1.0, q],
                               atol=1e-12)


# Eq. (psiall) with one rolling angle a nonzero: the tip moments m_i = -r f_d [(-1)^(i+1) t_xi sin psi
# - t_yi sin phi] as (coefficient of t_x1 or t_y1 in m_1, of t_x2 or t_y2 in m_2) / (r f_d sin a).
PSIALL_CASES = {
    "psi1": (2, "t_x", -1.0, +1.0),  # psi = +a: m1 = -s t_x1, m2 = +s t_x2
    "psi2": (3, "t_x", +1.0, -1.0),  # psi = -a: m1 = +s t_x1, m2 = -s t_x2
    "phi1": (0, "t_y", -1.0, -1.0),  # phi = -a: m_i = -s t_yi
    "phi2": (1, "t_y", +1.0, +1.0),  # phi = +a: m_i = +s t_yi
}


@pytest.mark.parametrize("angle", PSIALL_CASES)
def test_single_rolling_angle_gives_the_psiall_moment_directions(controller, kin, angle):
    """With only one of phi1, phi2, psi1, psi2 nonzero, the rolling term is J_wi^T (+-s t_xi / t_yi)."""
    slot, axis, sign1, sign2 = PSIALL_CASES[angle]
    rng = np.random.default_rng(5)
    q, _, frames, _ = random_case(kin, rng)
    v = np.zeros(NUM_JOINTS)
    a = 0.4
    rolling = np.zeros(4)
    rolling[slot] = a
    delta = torques(controller, q, v, frames, rolling) - torques(controller, q, v, frames, np.zeros(4))
    s = CONFIG.r * CONFIG.f_d * np.sin(a)
    mirrored = expected_controller_frames(kin, q, frames)
    for i, ((t_x, t_y), sign) in enumerate(zip(fingers(mirrored), (sign1, sign2))):
        direction = t_x if axis == "t_x" else t_y
        J_w = kin.jacobians(q, i)[1]
        np.testing.assert_allclose(delta[i * 4:(i + 1) * 4], J_w.T @ (sign * s * direction),
                                   atol=1e-9)


def test_rolling_term_is_the_gradient_of_the_rolling_storage(controller, kin):
    """The rolling term restores psi and phi: its power on any joint motion is
    -d/dt [r f_d (2 - cos psi - cos phi)], with psi', phi' from the paper's rolling rates."""
    rng = np.random.default_rng(6)
    for _ in range(N_RANDOM):
        q, v, frames, rolling = random_case(kin, rng)
        phi1, phi2, psi1, psi2 = rolling
        rest = np.zeros(NUM_JOINTS)
        delta = (torques(controller, q, rest, frames, rolling)
                 - torques(controller, q, rest, frames, np.zeros(4)))
        dphi1, dphi2, dpsi1, dpsi2 = expected_rates(kin, q, v, frames)
        storage_rate = CONFIG.r * CONFIG.f_d * (np.sin(psi1 - psi2) * (dpsi1 - dpsi2)
                                                + np.sin(phi2 - phi1) * (dphi2 - dphi1))
        assert delta @ v == pytest.approx(-storage_rate, rel=1e-6, abs=1e-10)


def test_grasp_force_term_pulls_the_tips_together(controller, kin):
    """With v = 0 and no rolling, u is -grad f_d |p_t2 - p_t1| (finger 1 pushes along +t1t2,
    finger 2 along -t1t2): its power on any joint motion is -f_d d|p_t2 - p_t1|/dt."""
    rng = np.random.default_rng(7)
    step = 1e-6
    for _ in range(N_RANDOM):
        q, v, frames, _ = random_case(kin, rng)
        u = torques(controller, q, np.zeros(NUM_JOINTS), frames, np.zeros(4))
        distance = [np.linalg.norm(kin.position(q + s * v, 1) - kin.position(q + s * v, 0))
                    for s in (step, -step)]
        distance_rate = (distance[0] - distance[1]) / (2 * step)
        assert u @ v == pytest.approx(-CONFIG.f_d * distance_rate, rel=1e-6, abs=1e-9)


def test_torques_depend_only_on_the_relative_rolling_angles(controller, kin):
    """Eq. (psiall): adding the same offset to psi1 and psi2, or to phi1 and phi2, changes nothing."""
    rng = np.random.default_rng(8)
    q, v, frames, rolling = random_case(kin, rng)
    shifted = rolling + np.array([0.3, 0.3, -0.7, -0.7])
    np.testing.assert_allclose(torques(controller, q, v, frames, shifted),
                               torques(controller, q, v, frames, rolling), atol=1e-12)


def test_damping_term_is_minus_K_v_per_joint(controller, kin):
    """The joint-velocity dependence of u is exactly -K_v qdot, with K_v applied to both fingers."""
    rng = np.random.default_rng(9)
    q, v, frames, rolling = random_case(kin, rng)
    delta = (torques(controller, q, v, frames, rolling)
             - torques(controller, q, np.zeros(NUM_JOINTS), frames, rolling))
    np.testing.assert_allclose(delta, -np.tile(CONFIG.K_v, 2) * v, atol=1e-12)


@pytest.mark.parametrize("hand", [HAND, make_hand("smg", ("F2", "F3"))], ids=lambda h: h.name)
def test_compiled_tip_kinematics_match_the_plant(hand):
    """step_kernel's Jacobians and tip positions, from the chains it reads off the plant, against
    the plant's own CalcJacobianSpatialVelocity and tip poses at random joint angles."""
    plant, instances = make_finger_plant(hand)
    frames = tip_frames(plant, instances)
    chains = step_kernel.tip_chains(plant, frames)
    context = plant.CreateDefaultContext()
    world = plant.world_frame()
    rng = np.random.default_rng(11)
    for _ in range(N_RANDOM):
        q = rng.uniform(plant.GetPositionLowerLimits(), plant.GetPositionUpperLimits())
        plant.SetPositions(context, q)
        J, p = np.zeros((12, plant.num_velocities())), np.empty((2, 3))
        step_kernel.tip_kinematics(q, chains.joints, chains.index, chains.tip, J, p)
        for i, frame in enumerate(frames):
            np.testing.assert_allclose(J[6 * i:6 * i + 6], plant.CalcJacobianSpatialVelocity(
                context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world), atol=1e-12)
            np.testing.assert_allclose(p[i], frame.CalcPoseInWorld(context).translation(),
                                       atol=1e-12)
