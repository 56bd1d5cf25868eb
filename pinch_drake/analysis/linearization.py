"""The closed loop linearised at an equilibrium on the reference station, on the constraint manifold.

Coordinates (a chart around the point): configuration c = [q (8); p_o (3); theta_o (3); rolling
angles (4)], with the object's orientation exp(theta_o^) R_o*, and velocities nu = [v (8); v_o (3);
w_o (3)]. The flow is the reference station's (eqs. sys1, sys2, cons) under the continuous-time
PinchController (eqs. control, psiall). Its Jacobian, by central differences, is restricted to the
tangent space of the constraint manifold {d_i = 0, G nu = 0} (dimension 16 + 8): the other
directions are the constraint stabilisation's, not the system's.

At an equilibrium nu = 0, an eigenvector of eigenvalue 0 has no velocity part, and its
configuration part dc keeps nu' = 0: it points along the set of equilibria. So the number of
zero eigenvalues equals 16 - rank(d nu'/dc on the manifold), counted separately as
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
from pinch_drake.hand import NUM_JOINTS, scenario_hand
from pinch_drake.scenario import Scenario
from pinch_drake.station.reference import (P_O, Q, QUAT_O, V, V_O, W_O, NUM_STATES,
                                           quaternion_to_rotation, rotation_exp)

STEP = 1e-7  # central-difference step [m, rad, m/s, rad/s]
ZERO_TOLERANCE = 1e-4  # 1/s: |eigenvalue| below this counts as zero
RANK_TOLERANCE = 1e-6  # relative singular value below which d nu'/dc loses rank
NUM_CONFIG = NUM_JOINTS + 6 + 4
NUM_NU = NUM_JOINTS + 6
# Slices of the chart's z = [q; p_o; theta_o; rolling angles; v; v_o; w_o].
Z_Q, Z_P, Z_THETA = slice(0, 8), slice(8, 11), slice(11, 14)
Z_ROLL, Z_V, Z_VO, Z_WO = slice(14, 18), slice(18, 26), slice(26, 29), slice(29, 32)


@dc.dataclass
class Linearization:
    eigenvalues: np.ndarray  # of the closed loop on the constraint manifold (24)
    eig_max_real: float
    zero_eigs: int
    manifold_dim: int  # dimension of the equilibrium set through the point
    equilibrium_residual: float  # |nu'| at the point used [m/s^2, rad/s^2]


class ClosedLoopField:
    """The closed-loop vector field z' = F(z) in the chart around a base state (module docstring)."""

    def __init__(self, scenario: Scenario, make_controller=PinchController):
        continuous = copy.deepcopy(scenario)
        continuous.controller.control_period = 0.0
        diagram = build_closed_loop(continuous, "reference",
                                    controller=make_controller(continuous.controller,
                                                               scenario_hand(continuous)))
        self._context = diagram.CreateDefaultContext()
        self.dynamics = diagram.GetSubsystemByName("station").GetSubsystemByName(
            "reference_dynamics")
        self._controller = diagram.GetSubsystemByName("controller")
        self._dynamics_context = self.dynamics.GetMyMutableContextFromRoot(self._context)
        self._controller_context = self._controller.GetMyMutableContextFromRoot(self._context)
        self.base = None  # R_o of the chart's origin

    def set_base(self, station_state: np.ndarray, rolling: np.ndarray) -> np.ndarray:
        """Takes the base point of the chart; returns its z (theta_o = 0)."""
        self.base = quaternion_to_rotation(station_state[QUAT_O])
        return np.concatenate([station_state[Q], station_state[P_O], np.zeros(3), rolling,
                               station_state[V], station_state[V_O], station_state[W_O]])

    def rebase(self, z: np.ndarray) -> np.ndarray:
        """Moves the chart's base to z; returns the same point in the new chart."""
        self.base = rotation_exp(z[Z_THETA]) @ self.base
        z = z.copy()
        z[Z_THETA] = 0.0
        return z

    def _set(self, z: np.ndarray) -> None:
        x = np.zeros(NUM_STATES)
        x[Q], x[P_O] = z[Z_Q], z[Z_P]
        x[QUAT_O] = RotationMatrix(rotation_exp(z[Z_THETA]) @ self.base).ToQuaternion().wxyz()
        x[V], x[V_O], x[W_O] = z[Z_V], z[Z_VO], z[Z_WO]
        self._dynamics_context.SetContinuousState(x)
        self._controller_context.SetContinuousState(z[Z_ROLL])

    def __call__(self, z: np.ndarray) -> np.ndarray:
        self._set(z)
        xdot = self.dynamics.EvalTimeDerivatives(self._dynamics_context).CopyToVector()
        rolling_rates = self._controller.EvalTimeDerivatives(
            self._controller_context).CopyToVector()
        # theta_o' = w_o to first order about the base, which is all the linearisation needs.
        return np.concatenate([z[Z_V], z[Z_VO], z[Z_WO], rolling_rates, xdot[V],
                               xdot[V_O], xdot[W_O]])

    def constraints(self, z: np.ndarray):
        """(d, G): the tips' signed distances and the 6 x 14 constraint matrix of eq. (cons)."""
        k = self.dynamics.contacts_at(z[Z_Q], z[Z_P], rotation_exp(z[Z_THETA]) @ self.base)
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
    z = z.copy()
    z[NUM_CONFIG:] = 0.0
    config = range(NUM_CONFIG)

    def residual(z):
        return np.concatenate([field(z)[NUM_CONFIG:], field.constraints(z)[0]])

    best, best_error = z.copy(), np.abs(residual(z)).max()
    for _ in range(iterations):
        if best_error < 1e-10:
            break
        step = np.linalg.lstsq(jacobian(residual, best, config), residual(best), rcond=None)[0]
        if not np.all(np.isfinite(step)):
            break
        base = field.base
        z = best.copy()
        z[:NUM_CONFIG] -= step
        z = field.rebase(z)
        error = np.abs(residual(z)).max()
        if not error < best_error:  # not converging (or not finite): keep the best point
            field.base = base
            break
        best, best_error = z, error
    return best


def linearize_at_equilibrium(scenario: Scenario, station_state: np.ndarray, rolling: np.ndarray,
                             make_controller=PinchController) -> Linearization:
    """Eigenvalues of the closed loop near the given reference-station state (e.g. a run's end)."""
    field = ClosedLoopField(scenario, make_controller)
    z = polish_equilibrium(field, field.set_base(station_state, rolling))
    J = jacobian(field, z, range(z.size))
    D = jacobian(lambda z: field.constraints(z)[0], z, range(NUM_CONFIG))
    _, G = field.constraints(z)
    config_tangent, velocity_tangent = null_space(D), null_space(G)  # 18 x 16, 14 x 8
    T = np.block([[config_tangent, np.zeros((NUM_CONFIG, velocity_tangent.shape[1]))],
                  [np.zeros((NUM_NU, config_tangent.shape[1])), velocity_tangent]])
    eigenvalues = np.linalg.eigvals(T.T @ J @ T)
    stiffness = velocity_tangent.T @ J[NUM_CONFIG:, :NUM_CONFIG] @ config_tangent
    singular = np.linalg.svd(stiffness, compute_uv=False)
    rank = int(np.sum(singular > RANK_TOLERANCE * singular[0]))
    return Linearization(
        eigenvalues=eigenvalues,
        eig_max_real=float(eigenvalues.real.max()),
        zero_eigs=int(np.sum(np.abs(eigenvalues) < ZERO_TOLERANCE)),
        manifold_dim=config_tangent.shape[1] - rank,
        equilibrium_residual=float(np.abs(field(z)[NUM_CONFIG:]).max()))
