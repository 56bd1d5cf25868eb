"""The closed loop linearised at an equilibrium on the reference station, on the constraint manifold.

Coordinates (a chart around the point): configuration c = [q (n); p_o (3); theta_o (3); rolling
angles (4)], with the object's orientation exp(theta_o^) R_o*, and velocities nu = [v (n); v_o (3);
w_o (3)], n the hand's joints (8 for sim_finger; ``Chart``). The flow is the reference station's (eqs. sys1, sys2, cons) under the continuous-time
PinchController (eqs. control, psiall). Its Jacobian, by central differences, is restricted to the
tangent space of the constraint manifold {d_i = 0, G nu = 0} (dimension (n + 8) + n; 16 + 8 for
sim_finger): the other
directions are the constraint stabilisation's, not the system's.

At an equilibrium nu = 0, an eigenvector of eigenvalue 0 has no velocity part, and its
configuration part dc keeps nu' = 0: it points along the set of equilibria. So the number of
zero eigenvalues equals (n + 8) - rank(d nu'/dc on the manifold), counted separately as
``manifold_dim``: the two agree when every zero eigenvalue is a direction along the equilibrium
manifold.
"""

from __future__ import annotations

import copy
import dataclasses as dc

import numpy as np
from pydrake.math import RotationMatrix
from scipy.linalg import null_space

from pinch_drake.control import PinchController
from pinch_drake.diagram import build_closed_loop
from pinch_drake.rig import Rig
from pinch_drake.station.reference import quaternion_to_rotation, rotation_exp

STEP = 1e-7  # central-difference step [m, rad, m/s, rad/s]
ZERO_TOLERANCE = 1e-4  # 1/s: |eigenvalue| below this counts as zero
RANK_TOLERANCE = 1e-6  # relative singular value below which d nu'/dc loses rank


@dc.dataclass(frozen=True)
class Chart:
    """Slices of the chart's z = [q; p_o; theta_o; rolling angles; v; v_o; w_o]."""

    Q: slice
    P: slice
    THETA: slice
    ROLL: slice
    V: slice
    VO: slice
    WO: slice

    @classmethod
    def for_joints(cls, n: int) -> "Chart":
        return cls(slice(0, n), slice(n, n + 3), slice(n + 3, n + 6), slice(n + 6, n + 10),
                   slice(n + 10, 2 * n + 10), slice(2 * n + 10, 2 * n + 13),
                   slice(2 * n + 13, 2 * n + 16))

    @property
    def num_config(self) -> int:
        return self.V.start

    @property
    def num_nu(self) -> int:
        return self.WO.stop - self.V.start


@dc.dataclass
class Linearization:
    eigenvalues: np.ndarray  # of the closed loop on the constraint manifold (24)
    eig_max_real: float
    zero_eigs: int
    manifold_dim: int  # dimension of the equilibrium set through the point
    equilibrium_residual: float  # |nu'| at the point used [m/s^2, rad/s^2]


class ClosedLoopField:
    """The closed-loop vector field z' = F(z) in the chart around a base state (module docstring)."""

    def __init__(self, rig: Rig, make_controller=PinchController):
        continuous = copy.deepcopy(rig.scenario)
        continuous.controller.control_period = 0.0
        rig = dc.replace(rig, scenario=continuous)
        diagram = build_closed_loop(rig, "reference", controller=make_controller(
            continuous.controller, rig.hand)).diagram
        self.chart = Chart.for_joints(rig.hand.num_joints)
        self._context = diagram.CreateDefaultContext()
        self.dynamics = diagram.GetSubsystemByName("station").GetSubsystemByName(
            "reference_dynamics")
        self._controller = diagram.GetSubsystemByName("controller")
        self._dynamics_context = self.dynamics.GetMyMutableContextFromRoot(self._context)
        self._controller_context = self._controller.GetMyMutableContextFromRoot(self._context)
        self.base = None  # R_o of the chart's origin

    def set_base(self, station_state: np.ndarray, rolling: np.ndarray) -> np.ndarray:
        """Takes the base point of the chart; returns its z (theta_o = 0)."""
        L = self.dynamics.layout
        self.base = quaternion_to_rotation(station_state[L.QUAT_O])
        return np.concatenate([station_state[L.Q], station_state[L.P_O], np.zeros(3), rolling,
                               station_state[L.V], station_state[L.V_O], station_state[L.W_O]])

    def rebase(self, z: np.ndarray) -> np.ndarray:
        """Moves the chart's base to z; returns the same point in the new chart."""
        self.base = rotation_exp(z[self.chart.THETA]) @ self.base
        z = z.copy()
        z[self.chart.THETA] = 0.0
        return z

    def _set(self, z: np.ndarray) -> None:
        L, Z = self.dynamics.layout, self.chart
        x = np.zeros(L.size)
        x[L.Q], x[L.P_O] = z[Z.Q], z[Z.P]
        x[L.QUAT_O] = RotationMatrix(rotation_exp(z[Z.THETA]) @ self.base).ToQuaternion().wxyz()
        x[L.V], x[L.V_O], x[L.W_O] = z[Z.V], z[Z.VO], z[Z.WO]
        self._dynamics_context.SetContinuousState(x)
        self._controller_context.SetContinuousState(z[Z.ROLL])

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self._set(z)
        xdot = self.dynamics.EvalTimeDerivatives(self._dynamics_context).CopyToVector()
        rolling_rates = self._controller.EvalTimeDerivatives(
            self._controller_context).CopyToVector()
        # theta_o' = w_o to first order about the base, which is all the linearisation needs.
        L, Z = self.dynamics.layout, self.chart
        return np.concatenate([z[Z.V], z[Z.VO], z[Z.WO], rolling_rates, xdot[L.V],
                               xdot[L.V_O], xdot[L.W_O]])

    def constraints(self, z: np.ndarray):
        """(d, G): the tips' signed distances and the 6 x (n + 6) constraint matrix of eq. (cons)."""
        Z = self.chart
        k = self.dynamics.contacts_at(z[Z.Q], z[Z.P], rotation_exp(z[Z.THETA]) @ self.base)
        return k.d, k.G


def jacobian(f, z: np.ndarray, columns) -> np.ndarray:
    """d f / d z[columns] by central differences."""
    out = []
    for j in columns:
        dz = np.zeros_like(z)
        dz[j] = STEP
        out.append((f(z + dz) - f(z - dz)) / (2 * STEP))
    return np.array(out).T


def polish_equilibrium(field: ClosedLoopField, z: np.ndarray, iterations: int = 8) -> np.ndarray:
    """Gauss-Newton (minimum norm) on the configuration for nu' = 0 and d = 0, from z at rest."""
    m = field.chart.num_config
    z = z.copy()
    z[m:] = 0.0
    config = range(m)

    def residual(z):
        return np.concatenate([field(z)[m:], field.constraints(z)[0]])

    best, best_error = z.copy(), np.abs(residual(z)).max()
    for _ in range(iterations):
        if best_error < 1e-10:
            break
        step = np.linalg.lstsq(jacobian(residual, best, config), residual(best), rcond=None)[0]
        if not np.all(np.isfinite(step)):
            break
        base = field.base
        z = best.copy()
        z[:m] -= step
        z = field.rebase(z)
        error = np.abs(residual(z)).max()
        if not error < best_error:  # not converging (or not finite): keep the best point
            field.base = base
            break
        best, best_error = z, error
    return best


def linearize_at_equilibrium(rig: Rig, station_state: np.ndarray, rolling: np.ndarray,
                             make_controller=PinchController) -> Linearization:
    """Eigenvalues of the closed loop near the given reference-station state (e.g. a run's end)."""
    field = ClosedLoopField(rig, make_controller)
    m, m_nu = field.chart.num_config, field.chart.num_nu
    z = polish_equilibrium(field, field.set_base(station_state, rolling))
    J = jacobian(field, z, range(z.size))
    D = jacobian(lambda z: field.constraints(z)[0], z, range(m))
    _, G = field.constraints(z)
    # (n + 10) x (n + 8) and (n + 6) x n: 18 x 16 and 14 x 8 for sim_finger.
    config_tangent, velocity_tangent = null_space(D), null_space(G)
    T = np.block([[config_tangent, np.zeros((m, velocity_tangent.shape[1]))],
                  [np.zeros((m_nu, config_tangent.shape[1])), velocity_tangent]])
    eigenvalues = np.linalg.eigvals(T.T @ J @ T)
    stiffness = velocity_tangent.T @ J[m:, :m] @ config_tangent
    singular = np.linalg.svd(stiffness, compute_uv=False)
    rank = int(np.sum(singular > RANK_TOLERANCE * singular[0]))
    return Linearization(
        eigenvalues=eigenvalues,
        eig_max_real=float(eigenvalues.real.max()),
        zero_eigs=int(np.sum(np.abs(eigenvalues) < ZERO_TOLERANCE)),
        manifold_dim=config_tangent.shape[1] - rank,
        equilibrium_residual=float(np.abs(field(z)[m:]).max()))
