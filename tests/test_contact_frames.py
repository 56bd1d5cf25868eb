"""The contact-frame conventions (pinch_drake/contact_frames.py): (t_x, t_y, n_z) right-handed, n_z
from the tip centre into the object. Measured frames: t_y_i finger i's base y axis projected, so
t_y1 ~ -t_y2 and t_x1 ~ t_x2; checked on tangents_from_normal and on the sim station's ground
truth. Controller frames (mirror_frames): the measured normals, tangents from +-(H_y orthogonal to
t1t2), which make condition 3 the same for both fingers wherever condition 1 holds."""

import dataclasses as dc

import numpy as np
import pytest

from pinch_drake import contact_frames
from pinch_drake.diagram import build_closed_loop
from pinch_drake.hand import make_hand
from pinch_drake.rig import resolve
from pinch_drake.scenario import load_scenario

HAND = make_hand("sim_finger")
FINGER_Y = HAND.finger_y  # each finger's base y axis in the hand frame
HAND_Y = HAND.tangent_reference


def random_unit_vectors(n, seed=0):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def assert_right_handed_orthonormal(t_x, t_y, n_z, atol=1e-12):
    np.testing.assert_allclose(np.linalg.norm(t_x), 1.0, atol=atol)
    np.testing.assert_allclose(np.linalg.norm(t_y), 1.0, atol=atol)
    assert abs(t_x @ t_y) < atol
    np.testing.assert_allclose(np.cross(t_x, t_y), n_z, atol=atol)


def test_tangents_complete_the_normal_to_a_right_handed_orthonormal_frame():
    """t_x, t_y unit and orthogonal with t_x x t_y = n_z, for random normals (any length)."""
    for n in random_unit_vectors(200):
        t_x, t_y = contact_frames.tangents_from_normal(3.0 * n, HAND_Y)
        assert_right_handed_orthonormal(t_x, t_y, n)
        np.testing.assert_allclose(contact_frames.normal(t_x, t_y), n, atol=1e-12)


@pytest.mark.parametrize("y_ref", FINGER_Y)
def test_t_y_is_the_reference_axis_projected_on_the_tangent_plane(y_ref):
    """t_y lies in the plane of n_z and the finger's y axis and points along it."""
    for n in random_unit_vectors(200, seed=1):
        if abs(n[1]) > 0.99:
            continue
        _, t_y = contact_frames.tangents_from_normal(n, y_ref)
        assert t_y @ y_ref > 0
        assert abs(np.cross(n, y_ref) @ t_y) < 1e-12


def test_finger_y_axes_are_the_mounted_fingers_y_axes():
    """The sim hand's finger_y are +H_y and -H_y (finger 2 is finger 1 turned by pi about z), and
    the tangent reference is H_y, as the measured frames' convention says."""
    np.testing.assert_allclose(np.array(FINGER_Y), [[0.0, 1.0, 0.0], [0.0, -1.0, 0.0]],
                               atol=1e-12)
    np.testing.assert_allclose(HAND_Y, [0.0, 1.0, 0.0], atol=1e-12)


def test_equilibrium_condition_3_is_consistent_on_a_wedge():
    """Condition 3 asks sin(beta_phi) = (-1)^(i+1) t_xi . t1t2 for both fingers at once.

    On the trapezoid's faces (30 and 15 deg from vertical) squeezed along x, that holds for a
    nearly horizontal t1t2 with these frames; with t_y1 ~ t_y2 it would need a vertical one."""
    n1 = np.array([np.cos(np.radians(30)), 0.0, -np.sin(np.radians(30))])
    n2 = np.array([-np.cos(np.radians(15)), 0.0, -np.sin(np.radians(15))])
    (t_x1, _), (t_x2, _) = (contact_frames.tangents_from_normal(n, y)
                            for n, y in zip((n1, n2), FINGER_Y))
    # (t_x1 + t_x2) . e = 0 with e in the x-z plane: e is perpendicular to t_x1 + t_x2.
    s = t_x1 + t_x2
    e = np.array([-s[2], 0.0, s[0]]) / np.hypot(s[0], s[2])
    assert abs(e[0]) > 0.99


def condition_1_states(count, seed=3):
    """(t1t2, n_z1, n_z2) with n_z2 - n_z1 parallel to t1t2 (condition 1: t1t2 || c1c2)."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        v = np.array([1.0, 0.0, 0.0]) + 0.3 * rng.normal(size=3)
        v /= np.linalg.norm(v)
        n1 = v + 0.6 * rng.normal(size=3)
        n1 /= np.linalg.norm(n1)
        yield v, n1, n1 - 2.0 * (n1 @ v) * v


def condition_3_mismatch(frames, v):
    """|sin(beta_psi) of finger 1 - finger 2|, |sin(beta_phi) of finger 1 - finger 2|."""
    t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(frames)
    return abs(t_y1 @ v - t_y2 @ v), abs(t_x1 @ v + t_x2 @ v)


def test_mirror_frames_make_condition_3_the_same_for_both_fingers():
    """At 50 random states meeting condition 1 the two fingers' beta_psi and beta_phi agree with
    the controller frames; with the measured (per-finger) frames they do not."""
    worst_measured = 0.0
    for v, n1, n2 in condition_1_states(50):
        measured = contact_frames.pack(*contact_frames.tangents_from_normal(n1, FINGER_Y[0]),
                                       *contact_frames.tangents_from_normal(n2, FINGER_Y[1]))
        mirrored = contact_frames.mirror_frames(measured, v, HAND_Y)
        assert max(condition_3_mismatch(mirrored, v)) < 1e-12
        worst_measured = max(worst_measured, *condition_3_mismatch(measured, v))
        t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(mirrored)
        assert_right_handed_orthonormal(t_x1, t_y1, n1)
        assert_right_handed_orthonormal(t_x2, t_y2, n2)
        assert abs(t_y1 @ v) < 1.0 and t_y1 @ HAND_Y > 0 > t_y2 @ HAND_Y
    assert worst_measured > 0.05


def test_mirror_frames_use_only_the_normals():
    """Turning a measured frame about its normal does not change the controller frames."""
    for v, n1, n2 in condition_1_states(10, seed=4):
        frames = contact_frames.pack(*contact_frames.tangents_from_normal(n1, FINGER_Y[0]),
                                     *contact_frames.tangents_from_normal(n2, FINGER_Y[1]))
        t_x1, t_y1 = frames[0:3], frames[3:6]
        turned = frames.copy()
        turned[0:3], turned[3:6] = 0.6 * t_x1 + 0.8 * t_y1, -0.8 * t_x1 + 0.6 * t_y1
        np.testing.assert_allclose(contact_frames.mirror_frames(turned, v, HAND_Y),
                                   contact_frames.mirror_frames(frames, v, HAND_Y), atol=1e-12)


def test_normal_along_hand_y_is_rejected():
    """A normal parallel to the hand's y axis has no t_y: ValueError, not a NaN frame."""
    with pytest.raises(ValueError, match="parallel"):
        contact_frames.tangents_from_normal(np.array([0.0, -2.0, 0.0]), HAND_Y)


@pytest.mark.parametrize("n_z", [[0.0, 0.0, 0.0], [np.nan, 0.0, 1.0], [1e200, 0.0, 1e200]])
def test_zero_or_non_finite_normal_is_rejected(n_z):
    """A zero, NaN or overflowing normal is a ValueError naming it, not a division error."""
    with pytest.raises(ValueError, match="zero or not finite"):
        contact_frames.tangents_from_normal(np.array(n_z), HAND_Y)


def test_pack_and_unpack_are_inverse():
    """The 12-vector layout is [t_x1, t_y1, t_x2, t_y2]."""
    parts = [np.arange(3.0) + 3 * k for k in range(4)]
    packed = contact_frames.pack(*parts)
    np.testing.assert_array_equal(packed, np.arange(12.0))
    for a, b in zip(contact_frames.unpack(packed), parts):
        np.testing.assert_array_equal(a, b)


def station_at_initial_grasp(scenario):
    """(station, station context, plant, plant context) at the scenario's initial grasp."""
    loop = build_closed_loop(resolve(scenario))
    context = loop.diagram.CreateDefaultContext()
    loop.set_initial_conditions(context)
    station, plant = loop.station.diagram, loop.station.plant
    return station, station.GetMyContextFromRoot(context), plant, plant.GetMyContextFromRoot(context)


class Grasp:
    """The ground-truth contact frames and the geometry they should agree with."""

    def __init__(self, scenario):
        station, context, plant, plant_context = station_at_initial_grasp(scenario)
        self.frames = station.GetOutputPort("contact_truth.contact_frames").Eval(context).copy()
        self.distance = station.GetOutputPort("contact_truth.signed_distance").Eval(context).copy()
        t_x1, t_y1, t_x2, t_y2 = contact_frames.unpack(self.frames)
        self.t_x, self.t_y = (t_x1, t_x2), (t_y1, t_y2)
        self.n_z = (np.cross(t_x1, t_y1), np.cross(t_x2, t_y2))
        self.p_tip = tuple(
            plant.GetFrameByName("tip_center", plant.GetModelInstanceByName(name))
            .CalcPoseInWorld(plant_context).translation().copy() for name in HAND.pinching)
        body = plant.GetBodyByName("object")
        self.p_object = body.EvalPoseInWorld(plant_context).translation().copy()
        query = station.GetOutputPort("query_object").Eval(context)
        (geometry,) = plant.GetCollisionGeometriesForBody(body)

        def object_distance(p):
            (d,) = [d for d in query.ComputeSignedDistanceToPoint(p) if d.id_G == geometry]
            return d.distance

        self.object_distance = object_distance


@pytest.fixture(scope="module")
def sim_cube():
    return Grasp(load_scenario("sim_cube"))


def cube_grasp(rpy_deg, tip1, tip2):
    scenario = load_scenario("sim_cube")
    return Grasp(dc.replace(
        scenario,
        object=dc.replace(scenario.object, shape="cube", position=[0.0, 0.0, 0.0],
                          rpy_deg=rpy_deg),
        initial=dc.replace(scenario.initial, tip1=tip1, tip2=tip2, q=None)))


@pytest.fixture(scope="module")
def antipodal():
    return cube_grasp([0.0, 0.0, 0.0], [-0.04, 0.0, 0.0], [0.04, 0.0, 0.0])


TILT_RPY_DEG = [6.0, -8.0, 12.0]


@pytest.fixture(scope="module")
def tilted():
    return cube_grasp(TILT_RPY_DEG, [-0.04, 0.004, 0.005], [0.04, -0.003, -0.004])


def test_ground_truth_frames_are_right_handed_orthonormal(sim_cube):
    """Each tip's (t_x, t_y, t_x x t_y) from contact_truth is a rotation."""
    for t_x, t_y, n_z in zip(sim_cube.t_x, sim_cube.t_y, sim_cube.n_z):
        assert_right_handed_orthonormal(t_x, t_y, n_z, atol=1e-9)


@pytest.mark.parametrize("grasp", ["sim_cube", "tilted"])
def test_ground_truth_normal_points_from_tip_centre_into_object(grasp, request):
    """n_z . (p_object - p_tip) > 0 for both tips (bundled sim_cube and a tilted cube)."""
    g = request.getfixturevalue(grasp)
    for n_z, p_tip in zip(g.n_z, g.p_tip):
        assert n_z @ (g.p_object - p_tip) > 0


@pytest.mark.parametrize("grasp", ["sim_cube", "tilted"])
def test_contact_point_p_tip_plus_r_n_z_lies_on_the_object_surface(grasp, request):
    """p_tip + r n_z is within 1 mm of the object's surface (the contact point of eq. cons)."""
    g = request.getfixturevalue(grasp)
    for n_z, p_tip in zip(g.n_z, g.p_tip):
        assert abs(g.object_distance(p_tip + HAND.tip_radius * n_z)) < 1e-3


def test_ground_truth_normal_is_the_inward_face_normal_of_a_tilted_cube(tilted):
    """On a cube rotated by rpy (6, -8, 12) deg, n_z1 = +x_object and n_z2 = -x_object."""
    from pydrake.math import RollPitchYaw

    x_object = RollPitchYaw(np.radians(TILT_RPY_DEG)).ToRotationMatrix().matrix()[:, 0]
    np.testing.assert_allclose(tilted.n_z[0], x_object, atol=1e-6)
    np.testing.assert_allclose(tilted.n_z[1], -x_object, atol=1e-6)
    assert tilted.t_y[0] @ tilted.t_y[1] < -0.9


def test_t_y_point_opposite_ways(sim_cube):
    """t_y1 . t_y2 < -0.9 at the sim_cube initial grasp (each finger's own y axis)."""
    assert sim_cube.t_y[0] @ sim_cube.t_y[1] < -0.9


def test_initial_grasp_is_in_contact(sim_cube):
    """contact_truth.signed_distance is negative for both tips at the start."""
    assert np.all(sim_cube.distance < 0)


def test_antipodal_grasp_has_equal_t_x(antipodal):
    """Unrotated cube, tips at (-+0.04, 0, 0): n_z1 ~ +x, n_z2 ~ -x, t_x1 ~ t_x2, t_y1 ~ -t_y2."""
    assert antipodal.n_z[0] @ [1.0, 0.0, 0.0] > 0.99
    assert antipodal.n_z[1] @ [-1.0, 0.0, 0.0] > 0.99
    assert antipodal.t_x[0] @ antipodal.t_x[1] > 0.99
    assert antipodal.t_y[0] @ antipodal.t_y[1] < -0.99
    assert np.all(antipodal.distance < 0)
