"""The passivity check of the paper's appendix on a logged run: dV/dt + W = 0, with W >= 0.

V and W are those of docs/DESIGN.md and ``storage``: V = 1/2 x'^T M_s x' + f_d |p_t2 - p_t1|
+ r f_d (1 - cos phi + 1 - cos psi) (phi - phi*, psi - psi* with constant rolling set-points
``controller.rolling_setpoint``, docs/beyond_the_paper.md), W = sum_j k_vj q_j'^2 + sum_i K_s (c1c2 . w_rel_i)^2, and
the energy-balance residual e(t) = V(t) - V(0) + int_0^t W. On the reference station (rigid
rolling, continuous-time controller) e = 0 up to integration error. On the sim station the tips
are compliant: they store elastic energy E_c that V leaves out (``storage``), and what remains,
e + E_c - E_c(0), is the contact's damping and regularised friction together with the discrete
solver's own energy error; it is not sign-definite, so the check bounds its largest value.
"""

from __future__ import annotations

import copy
import dataclasses as dc
from typing import Callable

import numpy as np

from pinch_drake.analysis.equilibrium import EquilibriumSeries, equilibrium_series
from pinch_drake.analysis.storage import (contact_elastic_energy, contact_energy_bound,
                                          storage_function)
from pinch_drake.control import PinchController
from pinch_drake.hand import Hand
from pinch_drake.rig import resolve
from pinch_drake.scenario import ControllerConfig, Scenario, ScenarioError
from pinch_drake.simulation import SimulationLog, simulate
from pinch_drake.station.reference import station_state_from_plant_state

# Tolerances of the verdict.
# max |e| / V0 on the reference station; on the sim station, max (e + E_c - E_c(0)) / V0: its
# discrete contact solver and 1 kHz held torques are not passive step by step (V + E_c rises
# for a step now and then), so what is checked is that the grasp never holds more energy than
# it started with less what W dissipated.
ENERGY_RESIDUAL_REL = 1e-4
DVDT_TOLERANCE = 1e-5  # J/s: the noise of V differenced at the log period
CONSTRAINT_DRIFT = 1e-6  # m, reference station
EIG_MAX_REAL = 1e-6  # 1/s
EQUILIBRIUM_RESIDUAL = 1e-6  # m/s^2 (rad/s^2): the accelerations at the linearisation point
REFERENCE_EQUILIBRIUM = {"parallel_angle_deg": 0.1, "force_error_rel": 0.01,
                         "beta_residual_deg": 0.1}


@dc.dataclass
class EnergySeries:
    """V, W and the balance of one run, each of length T (SI units)."""

    t: np.ndarray
    V: np.ndarray
    W: np.ndarray  # the appendix's dissipation rate [W]
    dissipated: np.ndarray  # int_0^t W [J]
    residual: np.ndarray  # e(t) [J]
    contact_elastic: np.ndarray  # E_c(t) [J]: zero on the reference station


def energy_series(log: SimulationLog) -> EnergySeries:
    """V, W and e(t) along a run made with ``simulate(..., meter=True)``."""
    V = storage_function(log)
    _, spin, joint = log.signals["energy"]
    dissipated = spin + joint
    W = np.gradient(dissipated, log.t)
    if log.station_kind == "reference":
        elastic = np.zeros_like(V)
    elif log.scenario.plant.contact_model == "point":
        elastic = contact_elastic_energy(log)
    else:
        elastic = contact_energy_bound(log)
    return EnergySeries(log.t, V, W, dissipated, V - V[0] + dissipated, elastic)


@dc.dataclass
class PassivityResult:
    """The verdict, the figures behind it (``report``, JSON-ready) and the series for plots."""

    passed: bool
    reasons: list[str]
    report: dict
    energy: EnergySeries
    equilibrium: EquilibriumSeries
    log: SimulationLog


def _equilibrium_figures(eq: EquilibriumSeries) -> dict:
    return {"parallel_angle_deg": float(eq.parallel_angle_deg[-1]),
            "force_error_rel": float(eq.force_error_rel[-1]),
            "beta_residual_deg": float(max(eq.beta_residual_psi_deg[-1],
                                           eq.beta_residual_phi_deg[-1]))}


def check_passivity(log: SimulationLog, linearization=None) -> PassivityResult:
    """Evaluates the appendix's energy balance and the equilibrium conditions on a metered run
    (``simulate(..., meter=True)``), with the linearisation's eigenvalues on the reference station.
    """
    scenario, kind = log.scenario, log.station_kind
    energy = energy_series(log)
    eq = equilibrium_series(log.signals, scenario.controller.f_d, log.rig.hand,
                            scenario.controller.rolling_setpoint)
    V0 = float(energy.V[0])
    dVdt = np.diff(energy.V) / np.diff(energy.t)
    stored = energy.V + energy.contact_elastic  # what the balance conserves but for W and D_c
    balance = energy.residual + energy.contact_elastic - energy.contact_elastic[0]
    figures = _equilibrium_figures(eq)
    report = {
        "station": kind,
        "scenario": scenario.name,
        "duration_s": float(log.t[-1]),
        "controller_period_s": scenario.controller.control_period,
        "V0": V0,
        "V_end": float(energy.V[-1]),
        "dissipated_J": float(energy.dissipated[-1]),
        "max_dVdt": float(dVdt.max()),
        "energy_residual_rel": float(np.abs(energy.residual).max() / V0),
        "constraint_drift_max": float(np.abs(log.signals["signed_distance"]).max()),
        "eig_max_real": None if linearization is None else linearization.eig_max_real,
        "zero_eigs": None if linearization is None else linearization.zero_eigs,
        "equilibrium_manifold_dim": None if linearization is None else linearization.manifold_dim,
        "equilibrium": figures,
        "rolling_setpoint": list(scenario.controller.rolling_setpoint),
        "final_joint_speed_max": float(np.abs(
            log.signals["finger_state"][log.signals["finger_state"].shape[0] // 2:, -1]).max()),
        "linearization_residual": (None if linearization is None
                                   else linearization.equilibrium_residual),
        "wall_time_s": log.wall_time_s,
    }
    reasons = []

    def require(ok: bool, reason: str) -> None:
        if not ok:
            reasons.append(reason)

    if kind == "reference":
        limits = REFERENCE_EQUILIBRIUM
        require(report["energy_residual_rel"] <= ENERGY_RESIDUAL_REL,
                f"energy balance: max |V - V0 + int W| = {report['energy_residual_rel']:.2e} V0 "
                f"> {ENERGY_RESIDUAL_REL:g} V0")
        require(report["max_dVdt"] <= DVDT_TOLERANCE,
                f"V increased: dV/dt reached {report['max_dVdt']:.3g} J/s "
                f"(> {DVDT_TOLERANCE:g} J/s)")
        require(report["constraint_drift_max"] <= CONSTRAINT_DRIFT,
                f"constraint drift {report['constraint_drift_max']:.2e} m > {CONSTRAINT_DRIFT:g} m")
        if linearization is not None:
            if linearization.equilibrium_residual > EQUILIBRIUM_RESIDUAL:
                # Eigenvalues away from an equilibrium say nothing about its stability.
                reasons.append(
                    f"no equilibrium near the final state: accelerations "
                    f"{linearization.equilibrium_residual:.2e} after polishing, joints still "
                    f"moving at {report['final_joint_speed_max']:.1e} rad/s")
            else:
                require(linearization.eig_max_real <= EIG_MAX_REAL,
                        f"unstable linearisation: an eigenvalue has real part "
                        f"{linearization.eig_max_real:.3g} 1/s > {EIG_MAX_REAL:g}")
                require(linearization.zero_eigs == linearization.manifold_dim,
                        f"{linearization.zero_eigs} zero eigenvalues but an equilibrium manifold "
                        f"of dimension {linearization.manifold_dim}")
    else:
        c = scenario.convergence
        limits = {"parallel_angle_deg": c.parallel_angle_deg, "force_error_rel": c.force_error_rel,
                  "beta_residual_deg": c.beta_residual_deg}
        report["contact"] = {
            "model": scenario.plant.contact_model,
            "elastic_energy_max_J": float(energy.contact_elastic.max()),
            "unaccounted_J": float(balance[-1]),
            "max_dVdt_with_elastic": float((np.diff(stored) / np.diff(energy.t)).max()),
            "energy_created_rel": float(balance.max() / V0),
        }
        require(report["contact"]["energy_created_rel"] <= ENERGY_RESIDUAL_REL,
                f"energy created: V + E_c - (V0 + E_c0) + int W reached "
                f"{report['contact']['energy_created_rel']:.2e} V0 > {ENERGY_RESIDUAL_REL:g} V0")
    for name, limit in limits.items():
        require(figures[name] <= limit,
                f"equilibrium not reached: {name} {figures[name]:.3g} > {limit:g}")
    report["verdict"] = "FAIL" if reasons else "PASS"
    report["reasons"] = reasons
    return PassivityResult(not reasons, reasons, report, energy, eq, log)


def verify_passivity(scenario: Scenario, station_kind: str = "reference",
                     duration: float | None = None, progress: bool | None = None,
                     make_controller: Callable[[ControllerConfig, Hand], PinchController] = (
                         PinchController)) -> PassivityResult:
    """Runs the scenario with a DissipationMeter and checks it (``check_passivity``).

    On the reference station the controller is the continuous-time one of the appendix
    (``control_period`` 0) and the closed loop is linearised at the run's final state.
    ``make_controller`` builds the controller from its config and hand (tests pass a broken one).
    """
    if station_kind == "reference" and scenario.hand != "sim_finger":
        raise ScenarioError(f"hand: verify-passivity on the reference station (its "
                            f"linearisation) supports the sim_finger hand only, not "
                            f"{scenario.hand}; use --station sim")
    if station_kind == "reference":
        scenario = copy.deepcopy(scenario)
        scenario.controller.control_period = 0.0
    log = simulate(scenario, duration, progress=progress, station_kind=station_kind,
                   controller=make_controller(scenario.controller, resolve(scenario).hand),
                   meter=True)
    linearization = None
    if station_kind == "reference":
        from pinch_drake.analysis.linearization import linearize_at_equilibrium

        x = station_state_from_plant_state(log.rig, log.signals["plant_state"][:, -1])
        linearization = linearize_at_equilibrium(log.rig, x,
                                                 log.signals["rolling_angles"][:, -1],
                                                 make_controller)
    return check_passivity(log, linearization)
