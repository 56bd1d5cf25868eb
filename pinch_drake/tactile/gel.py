"""The TacTip's gel as a linear-elastic layer: the contact pressure that an object's local shape
makes, and the surface displacement, slope and pin-tip motion that pressure causes.

Model (docs/tactile_gel.md has the derivation and the checks):

- **Material.** The gel is incompressible (nu = 1/2; silicone gels are 0.49-0.5), linear
  elastic, of plane-strain modulus E* = E / (1 - nu^2) (``TactileConfig.gel_modulus``, the
  same E* the sensor's force-to-depth law uses), shear modulus G = E / 3 = E* / 4.
- **Geometry.** Near the contact the dome is a layer of thickness h (``GelLayer.thickness``:
  the gel from the skin to the rigid window, measured along the dome's normal) bonded to a rigid
  base, with a traction-free surface outside the contact. The layer's surface Green's tensor is
  exact for a flat layer: in Fourier space (wave number k, t = k h) the surface displacement
  under a surface traction is the half-space one (Boussinesq and Cerruti, Johnson, *Contact
  Mechanics* (1985), eqs. 2.18-2.19 and 3.19) times the bonded-layer factors

      normal -> normal          K_n(t) = (sinh 2t - 2t) / (cosh 2t + 2t^2 + 1)
      tangential, along k       K_l(t) = (sinh 2t + 2t) / (cosh 2t + 2t^2 + 1)
      tangential, across k      K_t(t) = tanh t
      normal <-> tangential     K_c(t) = 2t^2 / (cosh 2t + 2t^2 + 1)   (zero on a half-space)

  derived here from the Stokes-form equations of incompressible elasticity (stream function
  (A + B z) e^{kz} + (C + D z) e^{-kz}, surface loaded, base clamped; the script is in
  docs/tactile_gel.md). All tend to the half-space values (1, 1, 1, 0) for t -> inf; K_n ->
  2 t^3 / 3 for t -> 0 is the squeeze-film limit u = h^3 k^2 p / (3 G) of a thin layer. The
  coupling K_c is what makes a finite incompressible layer bulge ahead of a tangential load and
  squeeze outwards under a normal one. The real-space kernels (Hankel transforms of these) are
  the half-space 1/r terms in closed form plus smooth remainders tabulated once in r / h.
- **Contact.** The normal pressure p >= 0 on the contact grid satisfies the complementarity
  conditions gap = g0 - delta + w >= 0, p gap = 0 (g0 the undeformed separation of the object's
  local surface from the dome's, delta the approach, w the normal displacement of gel and, for
  a soft object, of the object as an elastic half-space of its own E*: Johnson eq. 3.69). It is
  solved by the conjugate-gradient method of Polonsky & Keer (Wear 231, 1999) with FFT
  convolution; influence coefficients are exact cell integrals of 1/r (Love's uniform
  rectangle, Johnson eq. 3.25) plus the layer's remainder at cell centres.
  Tangential traction does not change the pressure (Goodman's approximation, Johnson sec. 7.1).
  For axisymmetric contacts (a plane or a sphere on the dome) a tangential load Q below the
  friction limit mu P gives the partial-slip traction q = mu [p(delta) - p(delta_c)] with
  P(delta_c) = P - |Q| / mu (Ciavarella 1998, Jaeger 1998; Cattaneo-Mindlin's for Hertz,
  Johnson eq. 7.39); elsewhere q = (Q / P) p; either way |Q| is capped at mu P (sliding).
- **Known answer.** On a half-space (h = inf) a sphere of radius R pressed with force F gives
  Hertz's contact radius a = (3 F R / 4 E*)^(1/3), approach a^2 / R and the surface profile of
  Johnson eq. 3.42; tests/test_tactile_gel.py checks the solver against them within 10 %.

Why not an FEM of the dome: a precomputed FEM basis fixes the mesh and the material and needs
a contact solve per frame anyway; the layer's exact Green's tensor gives the same linear
response for the part of the dome that the contact loads (a contact radius of 2-6 mm on a
15 mm dome, h / a = 2-6) at a cost the renderer can pay per frame, keeps gel thickness and
modulus per-sensor parameters, and is checkable against closed forms. What it leaves out: the
dome's curvature in the elastic response (it enters the gap, as in Hertz's theory), the skin's
bending stiffness, finite strain (2 mm on 15 mm is 13 %), and the rim's support.
"""

from __future__ import annotations

import dataclasses as dc
import functools
import math

import numba
import numpy as np
from scipy import special

RHO_MAX = 12.0  # the remainder tables reach r = 12 h; the layer's kernels are ~0 beyond
_RHO = np.linspace(0.0, RHO_MAX, 601)
_EPS_CELL = 1.0 / (4.0 * math.log(1.0 + math.sqrt(2.0)))  # 1/r averaged over a unit square


@dc.dataclass(frozen=True)
class GelLayer:
    """The gel: plane-strain modulus E* [Pa] and thickness h [m] (math.inf: a half-space)."""

    modulus: float
    thickness: float

    def __post_init__(self):
        if not (math.isfinite(self.modulus) and self.modulus > 0):
            raise ValueError(f"gel modulus: must be > 0 Pa, got {self.modulus}")
        if not self.thickness > 0:
            raise ValueError(f"gel thickness: must be > 0 m (inf for a half-space), got "
                             f"{self.thickness}")

    @property
    def shear_modulus(self) -> float:
        return self.modulus / 4.0  # G = E / 3, E* = E / (1 - 1/4)


def layer_factors(t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """(K_n, K_l, K_t, K_c) of the bonded incompressible layer at t = k h (see the docstring),
    written in e^{-2t} so that large t does not overflow."""
    t = np.asarray(t, dtype=float)
    e2 = np.exp(-2.0 * t)
    e4 = e2 * e2
    denominator = 1.0 + 2.0 * e2 + e4 + 4.0 * t * t * e2
    k_n = (1.0 - e4 - 4.0 * t * e2) / denominator
    k_l = (1.0 - e4 + 4.0 * t * e2) / denominator
    k_c = 4.0 * t * t * e2 / denominator
    return k_n, k_l, np.tanh(t), k_c


@functools.cache
def _remainder_tables() -> np.ndarray:
    """Rows (value, d/drho) of the dimensionless remainders on ``_RHO``:
    R_n = int (K_n - 1) J0, F_c = int K_c J1 / rho, R_0 = int (K_l - 1 + 2 (K_t - 1)) J0,
    R_2 = -int (K_l - 1 - 2 (K_t - 1)) J2, each d kappa over (0, inf) (trapezoidal, to
    kappa = 12 where the integrands are below 1e-9 of their peak)."""
    kappa = np.linspace(0.0, 12.0, 1201)
    k_n, k_l, k_t, k_c = layer_factors(kappa)
    arg = np.outer(_RHO, kappa)
    weights = np.full(kappa.size, kappa[1] - kappa[0])
    weights[[0, -1]] *= 0.5
    j0, j1, j2 = special.j0(arg), special.j1(arg), special.jv(2, arg)
    r_n = j0 @ ((k_n - 1.0) * weights)
    c = j1 @ (k_c * weights)
    rho = np.maximum(_RHO, 1e-12)
    f_c = np.where(_RHO > 0, c / rho, 0.5 * np.sum(kappa * k_c * weights))  # J1(x)/x -> 1/2
    r_0 = j0 @ ((k_l - 1.0 + 2.0 * (k_t - 1.0)) * weights)
    r_2 = -(j2 @ ((k_l - 1.0 - 2.0 * (k_t - 1.0)) * weights))
    rows = []
    for values in (r_n, f_c, r_0, r_2):
        rows += [values, np.gradient(values, _RHO)]
    return np.ascontiguousarray(np.array(rows))


@numba.njit(cache=True)
def _lookup(tables, row, rho, drho):
    """Linear interpolation of table ``row`` at rho (0 beyond the table)."""
    x = rho / drho
    i = int(x)
    if i >= tables.shape[1] - 1:
        return 0.0
    f = x - i
    return tables[row, i] * (1.0 - f) + tables[row, i + 1] * f


@numba.njit(cache=True)
def _surface_field(px, py, cx, cy, force, qx, qy, eps, shear, thickness, tables, drho, out):
    """Adds to out[:, 0:5] = (w, u_x, u_y, dw/dx, dw/dy) at the points (px, py) the surface
    field of point loads at (cx, cy): normal forces ``force`` [N] (pressing into the gel) and
    tangential forces (qx, qy) [N]. w is the displacement into the gel; 1/r is regularised as
    1/sqrt(r^2 + eps^2), eps chosen so that a cell's own load gives its cell-averaged value.
    Compiled: the sum runs over points x loads, which numpy would do through large temporaries."""
    c4 = 1.0 / (4.0 * math.pi * shear)
    c8 = 1.0 / (8.0 * math.pi * shear)
    layered = thickness < 1e300
    h = thickness if layered else 1.0
    beyond = tables.shape[1] * drho
    for i in range(px.shape[0]):
        w = ux = uy = dwx = dwy = 0.0
        for j in range(cx.shape[0]):
            dx = px[i] - cx[j]
            dy = py[i] - cy[j]
            r2 = dx * dx + dy * dy
            r = math.sqrt(r2)
            rr2 = r2 + eps * eps
            rr = math.sqrt(rr2)
            inv_r = 1.0 / r if r > 0.0 else 0.0
            ex, ey = dx * inv_r, dy * inv_r
            p, tx, ty = force[j], qx[j], qy[j]
            g_n = c4 / rr
            dg_n = -c4 * r / (rr2 * rr)
            g_0 = 3.0 * c8 / rr
            g_2 = c8 / rr
            f_c = df_c = 0.0
            if layered:
                rho = r / h
                if rho < beyond:
                    g_n += c4 / h * _lookup(tables, 0, rho, drho)
                    dg_n += c4 / (h * h) * _lookup(tables, 1, rho, drho)
                    f_c = c4 / (h * h) * _lookup(tables, 2, rho, drho)
                    df_c = c4 / (h * h * h) * _lookup(tables, 3, rho, drho)
                    g_0 += c8 / h * _lookup(tables, 4, rho, drho)
                    g_2 += c8 / h * _lookup(tables, 6, rho, drho)
                else:  # the layer carries nothing this far: cancel the half-space terms
                    g_n = dg_n = g_0 = g_2 = 0.0
            # normal load: w = P g_n(r); tangential u = P r g_c(r) / r outwards (g_c = r f_c)
            w += p * g_n
            dwx += p * dg_n * ex
            dwy += p * dg_n * ey
            ux += p * f_c * dx
            uy += p * f_c * dy
            # tangential load: u = g_0 Q + g_2 S(theta) Q, w = -(r . Q) f_c(r)
            c2 = (dx * dx - dy * dy) * inv_r * inv_r
            s2 = 2.0 * dx * dy * inv_r * inv_r
            ux += g_0 * tx + g_2 * (c2 * tx + s2 * ty)
            uy += g_0 * ty + g_2 * (s2 * tx - c2 * ty)
            dot = dx * tx + dy * ty
            w -= dot * f_c
            dwx -= tx * f_c + dot * df_c * ex
            dwy -= ty * f_c + dot * df_c * ey
        out[i, 0] += w
        out[i, 1] += ux
        out[i, 2] += uy
        out[i, 3] += dwx
        out[i, 4] += dwy


def surface_field(points: np.ndarray, layer: GelLayer, centres: np.ndarray, normal: np.ndarray,
                  tangential: np.ndarray | None = None, cell: float = 0.0) -> np.ndarray:
    """(n, 5) rows (w, u_x, u_y, dw/dx, dw/dy) of the gel surface at ``points`` (n, 2) [m] under
    point loads at ``centres`` (m, 2): normal forces (m,) [N] into the gel and tangential forces
    (m, 2) [N] on it. ``cell`` is the side of the square cells the loads stand for (0: points)."""
    points = np.ascontiguousarray(points, dtype=float)
    centres = np.ascontiguousarray(centres, dtype=float)
    normal = np.ascontiguousarray(normal, dtype=float)
    q = (np.zeros((len(centres), 2)) if tangential is None
         else np.ascontiguousarray(tangential, dtype=float))
    out = np.zeros((len(points), 5))
    _surface_field(points[:, 0], points[:, 1], centres[:, 0], centres[:, 1], normal,
                   np.ascontiguousarray(q[:, 0]), np.ascontiguousarray(q[:, 1]),
                   _EPS_CELL * cell, layer.shear_modulus,
                   layer.thickness if math.isfinite(layer.thickness) else 1e308,
                   _remainder_tables(), _RHO[1] - _RHO[0], out)
    return out


# ---- the normal contact problem on a grid --------------------------------------------------

def _inverse_r_cell_integral(x: np.ndarray, y: np.ndarray, d: float) -> np.ndarray:
    """The integral of 1 / |(x, y) - x'| over the square cell of side d centred on the origin:
    the corner differences of F(X, Y) = X ln(Y + r) + Y ln(X + r) (Love's uniform rectangle,
    Johnson eq. 3.25), with ln(Y + r) = ln X^2 - ln(r - Y) for Y < 0 to keep its digits."""
    def log_sum(a, b, r):  # ln(a + r), a and b the point's coordinates, r = |(a, b)|
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(a >= 0, np.log(a + r), np.log(b * b) - np.log(r - a))

    def F(X, Y):
        r = np.hypot(X, Y)
        with np.errstate(invalid="ignore"):
            return (np.where(X != 0, X * log_sum(Y, X, r), 0.0)
                    + np.where(Y != 0, Y * log_sum(X, Y, r), 0.0))
    s = d / 2
    return F(x + s, y + s) - F(x - s, y + s) - F(x + s, y - s) + F(x - s, y - s)


@dc.dataclass(frozen=True)
class ContactSolution:
    """The normal contact on an n x n grid of cells of side ``cell`` centred on the contact
    point: ``pressure`` [Pa] (n, n), the gel's normal displacement ``w`` [m] there, the cells'
    centres (n, n, 2) [m], the approach [m], Polonsky-Keer iterations and final residual."""

    pressure: np.ndarray
    w: np.ndarray
    centres: np.ndarray
    cell: float
    approach: float
    iterations: int
    residual: float

    @property
    def force(self) -> float:
        return float(self.pressure.sum() * self.cell ** 2)

    @property
    def area(self) -> float:
        return float(np.count_nonzero(self.pressure) * self.cell ** 2)

    def contact_radius(self) -> float:
        """sqrt(area / pi): the radius of a circle of the contact's area."""
        return math.sqrt(self.area / math.pi)

    def loads(self) -> tuple[np.ndarray, np.ndarray]:
        """(centres (m, 2), forces (m,)) of the cells in contact."""
        mask = self.pressure > 0
        return self.centres[mask], self.pressure[mask] * self.cell ** 2


def solve_contact(gap: np.ndarray, cell: float, approach: float, layer: GelLayer,
                  object_modulus: float = math.inf, tolerance: float = 1e-7,
                  max_iterations: int = 400) -> ContactSolution:
    """Polonsky & Keer's conjugate-gradient solution of the frictionless normal contact at a
    fixed approach: ``gap`` (n, n) is the undeformed separation g0 [m] of object and gel on
    square cells of side ``cell`` centred on the grid's middle; the object, if soft, is an
    elastic half-space of plane-strain modulus ``object_modulus`` [Pa]."""
    n = gap.shape[0]
    if gap.shape != (n, n):
        raise ValueError(f"contact gap: a square grid, got {gap.shape}")
    offsets = (np.arange(2 * n) - n) * cell
    X, Y = np.meshgrid(offsets, offsets, indexing="ij")
    integral = _inverse_r_cell_integral(X, Y, cell)
    gel = integral / (math.pi * layer.modulus)  # Boussinesq: w = P / (pi E* r)
    if math.isfinite(layer.thickness):
        rho = np.hypot(X, Y).ravel() / layer.thickness
        remainder = np.interp(rho, _RHO, _remainder_tables()[0], right=0.0)
        far = rho >= RHO_MAX  # cancel the half-space part where the layer carries nothing
        gel = gel + (cell ** 2 / (4.0 * math.pi * layer.shear_modulus * layer.thickness)
                     * remainder.reshape(X.shape))
        gel.ravel()[far] = 0.0
    total = gel + (integral / (math.pi * object_modulus) if math.isfinite(object_modulus) else 0)
    spectra = [np.fft.rfft2(np.fft.ifftshift(k)) for k in (total, gel)]

    def convolve(field, which=0):
        padded = np.zeros((2 * n, 2 * n))
        padded[:n, :n] = field
        return np.fft.irfft2(np.fft.rfft2(padded) * spectra[which], s=(2 * n, 2 * n))[:n, :n]

    p = np.maximum(approach - gap, 0.0) * layer.modulus / (n * cell)
    t = np.zeros_like(p)
    g_old, conjugate, residual, iteration = 1.0, False, math.inf, 0
    for iteration in range(1, max_iterations + 1):
        if not np.any(p > 0):
            break
        g = gap - approach + convolve(p)
        active = p > 0
        g_norm = float(np.sum(g[active] ** 2))
        t = np.where(active, g + (g_norm / g_old if conjugate else 0.0) * t, 0.0)
        g_old = g_norm
        r = convolve(t)
        denominator = float(np.sum(r[active] * t[active]))
        tau = float(np.sum(g[active] * t[active])) / denominator if denominator > 0 else 0.0
        previous = p
        p = np.maximum(p - tau * t, 0.0)
        overlap = (p == 0) & (g < 0)
        conjugate = not np.any(overlap)
        p = np.where(overlap, p - tau * g, p)
        residual = float(np.abs(p - previous).sum() / max(p.sum(), 1e-300))
        if residual < tolerance:
            break
    half = (np.arange(n) - (n - 1) / 2.0) * cell
    centres = np.stack(np.meshgrid(half, half, indexing="ij"), axis=-1)
    return ContactSolution(p, convolve(p, 1), centres, cell, approach, iteration, residual)


# ---- Hertz: the known answer ---------------------------------------------------------------

def hertz_radius(force: float, radius: float, modulus: float) -> float:
    """Contact radius a = (3 F R / 4 E*)^(1/3) of a sphere on a half-space (Johnson eq. 4.22)."""
    return (3.0 * force * radius / (4.0 * modulus)) ** (1.0 / 3.0)


def hertz_force(approach: float, radius: float, modulus: float) -> float:
    """F = (4/3) E* R^(1/2) delta^(3/2) (Johnson eq. 4.23)."""
    return 4.0 / 3.0 * modulus * math.sqrt(radius) * max(approach, 0.0) ** 1.5


def hertz_surface(r: np.ndarray, force: float, radius: float, modulus: float) -> np.ndarray:
    """The normal surface displacement u_z(r) of the half-space under Hertz's pressure
    p0 sqrt(1 - r^2 / a^2), p0 = 3 F / (2 pi a^2): Johnson eqs. 3.42a (r <= a) and 3.42b."""
    a = hertz_radius(force, radius, modulus)
    p0 = 3.0 * force / (2.0 * math.pi * a * a)
    r = np.abs(np.asarray(r, dtype=float))
    inside = math.pi * p0 / (4.0 * a * modulus) * (2 * a * a - r * r)
    ro = np.maximum(r, a)
    outside = p0 / (2.0 * a * modulus) * ((2 * a * a - ro * ro) * np.arcsin(a / ro)
                                           + a * np.sqrt(ro * ro - a * a))
    return np.where(r <= a, inside, outside)


# ---- the dome: local gap, response tables, pin tips ----------------------------------------

GRID = 40  # cells across the contact grid
_TABLE_DEPTHS = 32  # approaches in an axisymmetric response table, uniform in sqrt(depth)
_TABLE_MAX_DEPTH = 6e-3


def _sphere_drop(rho: np.ndarray, radius: float) -> np.ndarray:
    """How far a sphere of ``radius`` falls below its tangent plane at distance rho (a large
    number past its equator, where it cannot touch)."""
    return np.where(rho < radius, radius - np.sqrt(np.maximum(radius * radius - rho * rho, 0.0)),
                    1.0)


def local_gap(geometry, dome_radius: float, x: np.ndarray, y: np.ndarray,
              frame: tuple[np.ndarray, np.ndarray]) -> np.ndarray:
    """The undeformed separation g0 [m] of the object's surface from the dome's at the points
    (x, y) of the contact's tangent plane (axes ``frame`` = (e1, e2) in S, origin at the dome's
    point R n): the dome's drop below the plane plus the object's rise above it. A polytope's
    faces pass through the contact point: rise = max over faces of (m . X) / (-m . n)."""
    rise = np.zeros_like(x)
    if geometry.faces:
        e1, e2 = frame
        n = geometry.normal
        rise = np.max([(x * (m @ e1) + y * (m @ e2)) / (-(m @ n)) for m in geometry.faces],
                      axis=0)
        rise = np.maximum(rise, 0.0)
    elif geometry.curvature > 0:
        rise = _sphere_drop(np.hypot(x, y), 1.0 / geometry.curvature)
    return _sphere_drop(np.hypot(x, y), dome_radius) + rise


def tangent_frame(n: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Unit e1, e2 with (e1, e2, n) right-handed; e1 from the sensor's x axis where it can."""
    reference = np.array([1.0, 0.0, 0.0]) if abs(n[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = reference - (reference @ n) * n
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(n, e1)


def _grid_field(solution: ContactSolution, points: np.ndarray, layer: GelLayer,
                tangential: np.ndarray | None) -> np.ndarray:
    """(w, u_x, u_y, dw/dx, dw/dy) at ``points`` (n, 2) of the tangent plane: the point sum over
    the contact cells everywhere, with w and its gradient taken from the grid's own convolution
    (exact cell integrals) inside the grid, where the sum's regularisation would blur them."""
    centres, forces = solution.loads()
    q = None if tangential is None else np.outer(forces / max(forces.sum(), 1e-300), tangential)
    field = surface_field(points, layer, centres, forces, q, solution.cell)
    n, cell = solution.pressure.shape[0], solution.cell
    index = points / cell + (n - 1) / 2.0  # fractional cell index
    inside = np.all((index >= 0.0) & (index <= n - 1.0), axis=1)
    if np.any(inside):
        from scipy.ndimage import map_coordinates

        w = solution.w
        gx, gy = np.gradient(w, cell)
        coords = index[inside].T
        field[inside, 0] = map_coordinates(w, coords, order=1)
        field[inside, 3] = map_coordinates(gx, coords, order=1)
        field[inside, 4] = map_coordinates(gy, coords, order=1)
        if tangential is not None:  # the tangential load's own w on top (a point sum above)
            coupling = surface_field(points[inside], layer, centres, np.zeros(len(forces)), q,
                                     cell)
            field[inside, 0] += coupling[:, 0]
            field[inside, 3:5] += coupling[:, 3:5]
    return field


def _solve(geometry, dome_radius: float, layer: GelLayer, depth: float,
           frame: tuple[np.ndarray, np.ndarray]) -> ContactSolution | None:
    """The contact on a GRID x GRID grid sized to 1.35 x the geometric overlap g0 < depth."""
    probe = np.linspace(-dome_radius, dome_radius, 97)
    X, Y = np.meshgrid(probe, probe, indexing="ij")
    overlap = local_gap(geometry, dome_radius, X, Y, frame) < depth
    if not np.any(overlap):
        return None
    extent = max(np.abs(X[overlap]).max(), np.abs(Y[overlap]).max()) + probe[1] - probe[0]
    half = 1.35 * extent
    cell = 2.0 * half / GRID
    axis = (np.arange(GRID) - (GRID - 1) / 2.0) * cell
    X, Y = np.meshgrid(axis, axis, indexing="ij")
    return solve_contact(local_gap(geometry, dome_radius, X, Y, frame), cell, depth, layer,
                         geometry.object_modulus)


@dc.dataclass(frozen=True)
class AxisymmetricTable:
    """Responses of a plane or a sphere on the dome, per approach ``depths`` (J,) and geodesic
    distance ``s`` (S,) from the contact point: ``force`` (J,) [N]; for the normal load the
    gel's w, dw/ds and outward u_s (J, S); for a tangential traction shaped like the pressure,
    per newton along x: u_x on the ray along x (A + B) and across it (A - B), and w, dw/ds on
    the ray along x (C, C'). Built by ``axisymmetric_table``; approaches beyond the last
    (6 mm, 40 % of the dome's radius) are read as the last."""

    depths: np.ndarray
    s: np.ndarray
    force: np.ndarray
    w: np.ndarray
    dw: np.ndarray
    u: np.ndarray
    t_along: np.ndarray
    t_across: np.ndarray
    t_w: np.ndarray
    t_dw: np.ndarray

    def rows(self, depth: float) -> tuple[int, float]:
        x = (len(self.depths) - 1) * math.sqrt(min(max(depth, 0.0), self.depths[-1])
                                                / self.depths[-1])
        j = min(int(x), len(self.depths) - 2)
        return j, x - j

    def at(self, name: str, depth: float, s: np.ndarray) -> np.ndarray:
        j, f = self.rows(depth)
        table = getattr(self, name)
        row = table[j] * (1.0 - f) + table[j + 1] * f
        return np.interp(s, self.s, row)

    def force_at(self, depth: float) -> float:
        return float(np.interp(depth, self.depths, self.force))

    def depth_at(self, force: float) -> float:
        """The approach that carries ``force`` (the inverse of force_at)."""
        return float(np.interp(force, self.force, self.depths))


@functools.lru_cache(maxsize=32)
def axisymmetric_table(dome_radius: float, curvature: float, modulus: float, thickness: float,
                       object_modulus: float = math.inf) -> AxisymmetricTable:
    """Solves a plane (curvature 0) or a sphere of ``curvature`` on the dome at _TABLE_DEPTHS
    approaches up to 6 mm (about 1 s; cached per argument set)."""
    from pinch_drake.tactile.geometry import ContactGeometry

    layer = GelLayer(modulus, thickness)
    depths = _TABLE_MAX_DEPTH * np.linspace(0.0, 1.0, _TABLE_DEPTHS) ** 2
    s = np.linspace(0.0, math.pi * dome_radius, 161)
    along = np.stack([s, np.zeros_like(s)], axis=1)
    across = np.stack([np.zeros_like(s), s], axis=1)
    n = np.array([0.0, 0.0, 1.0])
    frame = tangent_frame(n)
    shape = (len(depths), len(s))
    out = {k: np.zeros(shape) for k in ("w", "dw", "u", "t_along", "t_across", "t_w", "t_dw")}
    force = np.zeros(len(depths))
    for j, depth in enumerate(depths):
        if depth <= 0:
            continue
        geometry = ContactGeometry(depth, n, curvature=curvature, object_modulus=object_modulus)
        solution = _solve(geometry, dome_radius, layer, depth, frame)
        if solution is None:
            continue
        force[j] = solution.force
        normal = _grid_field(solution, along, layer, None)
        out["w"][j], out["dw"][j], out["u"][j] = normal[:, 0], normal[:, 3], normal[:, 1]
        unit = np.array([1.0, 0.0])
        centres, forces = solution.loads()
        q = np.outer(forces / forces.sum(), unit)
        zero = np.zeros(len(forces))
        t_along = surface_field(along, layer, centres, zero, q, solution.cell)
        t_across = surface_field(across, layer, centres, zero, q, solution.cell)
        out["t_along"][j], out["t_w"][j], out["t_dw"][j] = t_along[:, 1], t_along[:, 0], \
            t_along[:, 3]
        out["t_across"][j] = t_across[:, 1]
    return AxisymmetricTable(depths, s, force, **out)


@dc.dataclass(frozen=True)
class PinField:
    """Per marker: the pin tip's displacement (N, 3) [m] and the pin's unit direction (N, 3)
    (root to tip, into the dome), in S."""

    displacement: np.ndarray
    direction: np.ndarray


class DomeGel:
    """The dome's gel and pins: markers on pins of ``pin_length`` whose roots sit on the dome
    of ``dome_radius`` at the unit ``directions`` (N, 3).

    A pin is stiffer than the gel and bonded to the skin, so it stays normal to the deformed
    skin: its tip moves by the skin's displacement plus pin_length times the skin's tilt,

        d = -w m + u_t - L grad w       (m the root's outward normal, w inward)

    so the surface slope that a press or a tangential load (through the layer's coupling K_c)
    makes is amplified by the lever L. The field at a marker is taken at its geodesic distance
    from the contact point, in the direction it lies from there (the dome unrolled about the
    contact: the local half-space approximation), and carried back onto the dome."""

    def __init__(self, dome_radius: float, pin_length: float, directions: np.ndarray,
                 layer: GelLayer, friction: float):
        if not (0 < pin_length < dome_radius):
            raise ValueError(f"pin length: must be in (0, dome radius), got {pin_length}")
        if not (math.isfinite(friction) and friction > 0):
            raise ValueError(f"gel friction: must be > 0, got {friction}")
        self.radius, self.pin_length, self.layer, self.friction = (
            float(dome_radius), float(pin_length), layer, float(friction))
        self.directions = np.asarray(directions, dtype=float)

    def table(self, geometry) -> AxisymmetricTable:
        return axisymmetric_table(self.radius, float(geometry.curvature), self.layer.modulus,
                                  self.layer.thickness, float(geometry.object_modulus))

    def normal_force(self, geometry) -> float:
        """The normal force [N] the gel carries at the geometry's depth."""
        if geometry.kind == "none":
            return 0.0
        if geometry.axisymmetric:
            return self.table(geometry).force_at(geometry.depth)
        solution = _solve(geometry, self.radius, self.layer, geometry.depth,
                          tangent_frame(geometry.normal))
        return 0.0 if solution is None else solution.force

    def pins(self, geometry) -> PinField:
        m = self.directions
        rest = PinField(np.zeros_like(m), -m)
        if geometry.kind == "none":
            return rest
        n = geometry.normal
        e1, e2 = tangent_frame(n)
        cos_psi = np.clip(m @ n, -1.0, 1.0)
        psi = np.arccos(cos_psi)
        sin_psi = np.sin(psi)
        lateral = m - np.outer(cos_psi, n)
        norm = np.linalg.norm(lateral, axis=1)
        e_hat = np.where(norm[:, None] > 1e-12, lateral / np.maximum(norm, 1e-12)[:, None], e1)
        s = self.radius * psi
        phi = np.arctan2(e_hat @ e2, e_hat @ e1)  # direction from the contact, in (e1, e2)
        if geometry.axisymmetric:
            w_s = self._axisymmetric(geometry, s, phi)
        else:
            w_s = self._general(geometry, s, phi, (e1, e2))
        if w_s is None:
            return rest
        w, u_s, u_t, g_s, g_t = w_s
        e_s = cos_psi[:, None] * e_hat - sin_psi[:, None] * n  # along the geodesic, at m
        e_t = np.cross(n, e_hat)
        u_skin = -w[:, None] * m + u_s[:, None] * e_s + u_t[:, None] * e_t
        grad = g_s[:, None] * e_s + g_t[:, None] * e_t
        displacement = u_skin - self.pin_length * grad
        direction = -(m + grad)
        direction /= np.linalg.norm(direction, axis=1)[:, None]
        return PinField(displacement, direction)

    def _axisymmetric(self, geometry, s, phi):
        table = self.table(geometry)
        depth = geometry.depth
        w = table.at("w", depth, s)
        g_s = table.at("dw", depth, s)
        u_s = table.at("u", depth, s)
        u_t = np.zeros_like(s)
        g_t = np.zeros_like(s)
        Q = geometry.tangential_force
        q = float(np.linalg.norm(Q))
        if q > 0:
            e1, e2 = tangent_frame(geometry.normal)
            theta = phi - math.atan2(Q @ e2, Q @ e1)  # marker direction relative to the load
            P = table.force_at(depth)
            if P <= 0:
                return w, u_s, u_t, g_s, g_t
            if q < self.friction * P:  # partial slip: mu [P T(depth) - P_c T(depth_c)]
                terms = [(self.friction * P, depth),
                         (-(self.friction * P - q), table.depth_at(P - q / self.friction))]
            else:  # sliding: the traction is mu p, whatever more the load asks for
                terms = [(self.friction * P, depth)]
            cos, sin = np.cos(theta), np.sin(theta)
            safe_s = np.maximum(s, 1e-9)
            for weight, d in terms:
                along = table.at("t_along", d, s)
                across = table.at("t_across", d, s)
                c = table.at("t_w", d, s)
                dc_ = table.at("t_dw", d, s)
                a, b = (along + across) / 2, (along - across) / 2
                u_s = u_s + weight * (a + b) * cos
                u_t = u_t + weight * (b - a) * sin
                w = w + weight * c * cos
                g_s = g_s + weight * dc_ * cos
                g_t = g_t - weight * np.where(s > 1e-9, c / safe_s, dc_) * sin
        return w, u_s, u_t, g_s, g_t

    def _general(self, geometry, s, phi, frame):
        solution = _solve(geometry, self.radius, self.layer, geometry.depth, frame)
        if solution is None:
            return None
        e1, e2 = frame
        Q = geometry.tangential_force
        q = float(np.linalg.norm(Q))
        limit = self.friction * solution.force  # sliding: no more than mu P
        Q = Q * (min(1.0, limit / q) if q > 0 else 0.0)
        tangential = np.array([Q @ e1, Q @ e2]) if q > 0 else None
        points = np.stack([s * np.cos(phi), s * np.sin(phi)], axis=1)
        field = _grid_field(solution, points, self.layer, tangential)
        cos, sin = np.cos(phi), np.sin(phi)
        u_s = field[:, 1] * cos + field[:, 2] * sin
        u_t = -field[:, 1] * sin + field[:, 2] * cos
        g_s = field[:, 3] * cos + field[:, 4] * sin
        g_t = -field[:, 3] * sin + field[:, 4] * cos
        return field[:, 0], u_s, u_t, g_s, g_t
