"""The gel model (tactile/gel.py) against known answers, and the renderer's marker field."""

import math

import numpy as np
import pytest

from pinch_drake.tactile import gel
from pinch_drake.tactile.geometry import ContactGeometry
from pinch_drake.tactile.render import KINEMATIC, RenderConfig, TacTipRenderer

E_STAR = 2.5e5
HALF_SPACE = gel.GelLayer(E_STAR, math.inf)


def test_layer_factors_reach_the_half_space_and_the_thin_layer_limits():
    k_n, k_l, k_t, k_c = gel.layer_factors(np.array([40.0]))
    assert np.allclose([k_n[0], k_l[0], k_t[0], k_c[0]], [1, 1, 1, 0], atol=1e-12)
    t = 1e-2
    k_n, k_l, k_t, k_c = gel.layer_factors(np.array([t]))
    assert k_n[0] == pytest.approx(2 * t ** 3 / 3, rel=1e-3)  # squeeze film: h^3 k^2 p / 3G
    assert k_l[0] == pytest.approx(2 * t, rel=1e-3)  # simple shear: u = q h / G
    assert k_t[0] == pytest.approx(t, rel=1e-3)
    assert k_c[0] == pytest.approx(t ** 2, rel=1e-3)


def test_point_loads_give_boussinesq_and_cerruti_on_a_half_space():
    G = HALF_SPACE.shear_modulus
    r = np.array([1e-3, 3e-3])
    points = np.stack([r, np.zeros(2)], axis=1)
    normal = gel.surface_field(points, HALF_SPACE, np.zeros((1, 2)), np.array([1.0]))
    assert np.allclose(normal[:, 0], 1.0 / (math.pi * E_STAR * r), rtol=1e-9)  # Johnson 3.19
    assert np.allclose(normal[:, 1:3], 0.0)  # nu = 1/2: no tangential surface motion
    along = gel.surface_field(points, HALF_SPACE, np.zeros((1, 2)), np.zeros(1),
                              np.array([[1.0, 0.0]]))
    across = gel.surface_field(points[:, ::-1], HALF_SPACE, np.zeros((1, 2)), np.zeros(1),
                               np.array([[1.0, 0.0]]))
    # Cerruti, nu = 1/2: u_x = Q / (2 pi G r) (1 - nu + nu x^2 / r^2)
    assert np.allclose(along[:, 1], 1.0 / (2 * math.pi * G * r), rtol=1e-9)
    assert np.allclose(across[:, 1], 0.5 / (2 * math.pi * G * r), rtol=1e-9)
    assert np.allclose(along[:, 0], 0.0)  # and no normal motion on a half-space


def _sphere_contact(layer, radius=0.015, depth=0.5e-3, n=48):
    half = 1.6 * math.sqrt(radius * depth)
    cell = 2 * half / n
    axis = (np.arange(n) - (n - 1) / 2) * cell
    X, Y = np.meshgrid(axis, axis, indexing="ij")
    return gel.solve_contact((X ** 2 + Y ** 2) / (2 * radius), cell, depth, layer)


def test_hertz_indentation_of_a_half_space_is_the_known_answer():
    """A sphere R = 15 mm pressed 0.5 mm into a half-space: Hertz's force, contact radius
    a = (3 F R / 4 E*)^(1/3) and surface profile (Johnson eqs. 3.42, 4.22, 4.23)."""
    R, depth = 0.015, 0.5e-3
    solution = _sphere_contact(HALF_SPACE, R, depth)
    assert solution.force == pytest.approx(gel.hertz_force(depth, R, E_STAR), rel=0.10)
    a = gel.hertz_radius(solution.force, R, E_STAR)
    assert solution.contact_radius() == pytest.approx(a, rel=0.10)
    assert a == pytest.approx(math.sqrt(R * depth), rel=0.10)  # approach a^2 / R
    # The profile inside (the grid's own convolution) and outside (the point sum).
    centre = (solution.pressure.shape[0] - 1) // 2
    x = solution.centres[centre:, centre, 0]
    w_grid = solution.w[centre:, centre]
    exact = gel.hertz_surface(x, solution.force, R, E_STAR)
    assert np.allclose(w_grid, exact, rtol=0.10)
    r = np.linspace(1.05, 3.0, 12) * a
    centres, forces = solution.loads()
    w_out = gel.surface_field(np.stack([r, np.zeros_like(r)], axis=1), HALF_SPACE, centres,
                              forces, cell=solution.cell)[:, 0]
    assert np.allclose(w_out, gel.hertz_surface(r, solution.force, R, E_STAR), rtol=0.10)


def test_a_bonded_layer_is_stiffer_and_its_surface_settles_far_away():
    half_space = _sphere_contact(HALF_SPACE)
    layer = gel.GelLayer(E_STAR, 0.012)
    layered = _sphere_contact(layer)
    assert layered.force > 1.1 * half_space.force  # h / a = 4: the base stiffens it
    r = np.array([[20e-3, 0.0]])
    far = [gel.surface_field(r, lay, *sol.loads()[::1], cell=sol.cell)[0, 0]
           for lay, sol in ((HALF_SPACE, half_space), (layer, layered))]
    assert abs(far[1]) < 0.3 * far[0]


def _displacements(renderer, geometry):
    rest = renderer.marker_state(ContactGeometry(-1.0))
    pressed = renderer.marker_state(geometry)
    return (np.linalg.norm(pressed["centre"] - rest["centre"], axis=1),
            np.linalg.norm(pressed["tips"] - rest["tips"], axis=1), rest)


@pytest.fixture(scope="module")
def renderer():
    return TacTipRenderer(1)


def test_a_flat_press_is_local(renderer):
    """2 mm flat press at the apex: the markers within 5 mm of the contact centre move at least
    3 x more than those of the outer ring (their tips, on the dome). In the image the ratio is
    smaller (about 2.3: the centre's markers move mostly along the line of sight), but still
    well above the kinematic model's zoom."""
    px, mm, rest = _displacements(renderer, ContactGeometry.from_pose(2e-3, 0.0, 0.0))
    contact_point = renderer.config.dome_radius * np.array([0.0, 0.0, 1.0])
    near = np.linalg.norm(renderer._markers - contact_point, axis=1) < 5e-3
    rim = np.arange(len(px)) >= len(px) - 6 * renderer.config.rings
    assert near.sum() >= 7 and rim.sum() == 36
    assert mm[near].mean() > 3 * mm[rim].mean(), (mm[near].mean(), mm[rim].mean())
    assert px[near].mean() > 2 * px[rim].mean(), (px[near].mean(), px[rim].mean())
    # Unlike the kinematic model's zoom: there every marker moves alike.
    kinematic = TacTipRenderer(1, RenderConfig(**KINEMATIC))
    rest_k, _ = kinematic.marker_pixels(-1.0, 0.0, 0.0)
    moved_k, _ = kinematic.marker_pixels(2e-3, 0.0, 0.0)
    d_k = np.linalg.norm(moved_k - rest_k, axis=1)
    assert d_k[near].mean() < 1.2 * d_k[rim].mean()


@pytest.mark.parametrize("sign", [1.0, -1.0])
def test_a_tilt_moves_the_field_towards_it(renderer, sign):
    """6 deg of pitch puts the contact 1.6 mm along +-x on the dome: the displacement field's
    centroid follows it and the markers on that side move more than their mirror images."""
    pitch = sign * math.radians(6.0)
    _, mm, _ = _displacements(renderer, ContactGeometry.from_pose(1.5e-3, 0.0, pitch))
    _, mm0, _ = _displacements(renderer, ContactGeometry.from_pose(1.5e-3, 0.0, 0.0))
    x = renderer._directions[:, 0]
    centroid = (mm * x).sum() / mm.sum()
    centroid0 = (mm0 * x).sum() / mm0.sum()
    assert sign * (centroid - centroid0) > 0.02, (centroid, centroid0)
    side = sign * x > 0.15
    assert mm[side].mean() > 1.2 * mm[-sign * x > 0.15].mean()


def test_the_pins_amplify_the_surface_slope():
    """Inside a flat contact the skin is flat, so each pin turns by s / R and its tip moves
    outwards by about L s / R on top of the skin's own (small) motion."""
    directions = np.array([[math.sin(t), 0.0, math.cos(t)] for t in (0.1, 0.2)])
    layer = gel.GelLayer(E_STAR, 0.012)
    moves = []
    for length in (1e-3, 3e-3):
        pins = gel.DomeGel(0.015, length, directions, layer, 1.0).pins(
            ContactGeometry.from_pose(2.5e-3, 0.0, 0.0))
        moves.append(pins.displacement[:, 0])
    lever = (moves[1] - moves[0]) / 2e-3  # per metre of pin length
    slope = np.array([0.1, 0.2])  # s / R
    assert np.allclose(lever, slope, rtol=0.25), lever


def test_tangential_load_drags_the_contact_and_tilts_pins():
    renderer = TacTipRenderer(2)
    base = ContactGeometry.from_pose(1.5e-3, 0.0, 0.0)
    sheared = ContactGeometry.from_pose(1.5e-3, 0.0, 0.0, tangential_force=[0.0, 1.0, 0.0])
    rest = renderer.marker_state(base)
    moved = renderer.marker_state(sheared)
    d = moved["tips"] - rest["tips"]
    near = np.linalg.norm(renderer._directions[:, :2], axis=1) < 0.3
    assert d[near, 1].mean() > 0.1e-3  # along the load, by a tenth of a millimetre or more
    assert abs(d[near, 0].mean()) < 0.2 * d[near, 1].mean()
    # The layer bulges ahead of the load (K_c): the skin ahead rises, behind it sinks.
    ahead = renderer._directions[:, 1] > 0.3
    behind = renderer._directions[:, 1] < -0.3
    radial = np.einsum("ij,ij->i", d, renderer._directions)
    assert radial[ahead].mean() > radial[behind].mean()


def test_an_edge_gives_a_field_along_it(renderer):
    edge = ContactGeometry.edge(1.5e-3, [0.0, 0.0, 1.0], [1.0, 0.0, 0.0])
    assert edge.kind == "edge"
    _, mm, _ = _displacements(renderer, edge)
    x, y = renderer._directions[:, 0], renderer._directions[:, 1]
    along = (np.abs(x) > 0.25) & (np.abs(y) < 0.1)
    across = (np.abs(y) > 0.25) & (np.abs(x) < 0.1)
    assert mm[along].mean() > 1.4 * mm[across].mean()
    plane = ContactGeometry.from_pose(1.5e-3, 0.0, 0.0)
    assert renderer.gel.normal_force(edge) < 0.5 * renderer.gel.normal_force(plane)


def test_a_sphere_and_a_soft_object_press_less_widely(renderer):
    plane = ContactGeometry.from_pose(1.5e-3, 0.0, 0.0)
    ball = ContactGeometry.sphere(1.5e-3, [0.0, 0.0, 1.0], 0.01)
    soft = ContactGeometry.from_pose(1.5e-3, 0.0, 0.0, object_modulus=E_STAR)
    forces = [renderer.gel.normal_force(g) for g in (plane, ball, soft)]
    assert forces[1] < forces[0] and forces[2] < 0.75 * forces[0]
    mm = [_displacements(renderer, g)[1] for g in (plane, ball, soft)]
    ring2 = (np.arange(len(mm[0])) >= 7) & (np.arange(len(mm[0])) < 19)
    assert mm[1][ring2].mean() < mm[0][ring2].mean()
    assert mm[2][0] < 0.75 * mm[0][0]  # the soft object takes part of the approach


def test_pins_look_elliptical_towards_the_rim(renderer):
    state = renderer.marker_state(ContactGeometry(-1.0))
    ratio = state["axes"][:, 1] / state["axes"][:, 0]
    assert ratio[0] > 0.95
    assert ratio[-36:].mean() < 0.9 * ratio[:7].mean()


def test_markers_out_of_the_field_stop_are_not_seen():
    narrow = TacTipRenderer(1, RenderConfig(field_stop_deg=40.0))
    wide = TacTipRenderer(1)
    assert wide.marker_state(ContactGeometry(-1.0))["visible"].all()
    assert 0 < narrow.marker_state(ContactGeometry(-1.0))["visible"].sum() < 127


def test_shipped_network_configs_keep_the_kinematic_model():
    from pinch_drake.tactile.model import load_model

    config = RenderConfig(**load_model(1).info["data"]["render"])
    assert config.model == "kinematic" and RenderConfig().model == "gel"
    with pytest.raises(ValueError, match="all three or none"):
        RenderConfig(spread=0.0003)


@pytest.mark.parametrize("kwargs, message", [
    (dict(depth=1e-3, normal=[0, 0, 0]), "normal"),
    (dict(depth=1e-3, curvature=-1.0), "curvature"),
    (dict(depth=1e-3, faces=([0, 0, 1.0], [0, 1.0, 0])), "face the dome"),
    (dict(depth=math.nan), "depth"),
])
def test_contact_geometry_rejects_bad_input(kwargs, message):
    with pytest.raises(ValueError, match=message):
        ContactGeometry(**kwargs)


def test_geometry_from_station_shapes():
    from pinch_drake.convex import Box, Sphere
    from pinch_drake.tactile.geometry import contact_geometry_from_shape

    n = np.array([0.0, 0.0, 1.0])
    ball = contact_geometry_from_shape(Sphere(0.02), np.eye(3), [0, 0, 0.035], 1e-3, n)
    assert ball.kind == "sphere" and ball.curvature == pytest.approx(50.0)
    box = Box([0.02, 0.02, 0.02])
    face = contact_geometry_from_shape(box, np.eye(3), [0.0, 0.0, 0.035], 1e-3, n)
    assert face.kind == "plane"
    # An edge along y: the box turned 45 deg about y, its edge towards the dome.
    c, s = math.cos(math.pi / 4), math.sin(math.pi / 4)
    R_SO = np.array([[c, 0, s], [0, 1, 0], [-s, 0, c]])
    edge = contact_geometry_from_shape(box, R_SO, [0.0, 0.0, 0.015 + 0.02 * math.sqrt(2)],
                                       1e-3, n)
    assert edge.kind == "edge"


def test_sensor_passes_the_tangential_load_and_the_sphere_to_the_gel():
    from pinch_drake import contact_frames
    from pinch_drake.hand import make_finger_plant, make_hand, tip_frames
    from pinch_drake.tactile.systems import TactileSensor

    HAND = make_hand("sim_finger")

    q = HAND.nominal_q
    state = np.concatenate([q, np.zeros(8)])
    plant, instances = make_finger_plant(HAND)
    context = plant.CreateDefaultContext()
    plant.SetPositions(context, q)
    R_HS = tip_frames(plant, instances)[0].CalcPoseInWorld(context).rotation().matrix()
    n_H = R_HS @ np.array([0.0, 0.0, 1.0])
    t_x, t_y = contact_frames.tangents_from_normal(n_H, HAND.finger_y[0])
    frames = np.concatenate([t_x, t_y, [1, 0, 0, 0, 1, 0]])
    forces = np.concatenate([4.0 * n_H + 0.5 * t_x, np.zeros(3)])
    sensor = TactileSensor(HAND, 0, period=0.05, gel_modulus=2.5e5, seed=0,
                           render=RenderConfig(), object_radius=0.02)
    sensor_context = sensor.CreateDefaultContext()
    for name, value in (("contact_frames", frames), ("contact_forces", forces),
                        ("signed_distance", np.array([-2e-4, 0.01])), ("finger_state", state)):
        sensor.GetInputPort(name).FixValue(sensor_context, value)
    geometry = sensor.contact_geometry(sensor_context)
    assert geometry.kind == "sphere" and geometry.curvature == pytest.approx(50.0)
    assert np.allclose(geometry.tangential_force, -0.5 * R_HS.T @ t_x, atol=1e-9)
    image = sensor.GetOutputPort("image").Eval(sensor_context)
    assert image.shape == (270, 480)
    calm = sensor.renderer.render_contact(ContactGeometry.sphere(
        geometry.depth, geometry.normal, 0.02))
    assert np.abs(image.astype(int) - calm).mean() > 0.5  # the shear shows


def test_ellipses_are_foreshortened_along_the_radial_direction(renderer):
    state = renderer.marker_state(ContactGeometry(-1.0))
    outer = slice(len(state["angle"]) - 36, None)
    radial = state["centre"][outer] - renderer._centre
    major = np.radians(state["angle"][outer])
    cosine = np.abs(np.cos(major) * radial[:, 0] + np.sin(major) * radial[:, 1]) / np.linalg.norm(
        radial, axis=1)
    assert np.all(cosine < 0.3)  # the major axis runs round the rim


def test_collected_data_use_the_gel_model_by_default():
    from pinch_drake.tactile.data import collect

    data = collect(1, 3, 0)
    config = RenderConfig(**data.config["render"])
    assert config.model == "gel" and config.spread is None
    assert data.images.shape == (3, 135, 240)


def test_a_load_beyond_friction_slides():
    """|Q| above mu P moves the pins no further than |Q| = mu P (the gel cannot hold more)."""
    renderer = TacTipRenderer(1)
    P = renderer.gel.normal_force(ContactGeometry.from_pose(1e-3, 0.0, 0.0))
    tips = [renderer.marker_state(ContactGeometry.from_pose(
        1e-3, 0.0, 0.0, tangential_force=[q, 0.0, 0.0]))["tips"] for q in (P, 3 * P, 0.5 * P)]
    assert np.allclose(tips[0], tips[1])
    assert not np.allclose(tips[0], tips[2])
