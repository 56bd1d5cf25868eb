"""The storage function V and dissipation W of the paper's appendix, on a logged sim run.

V = 1/2 x'^T M_s x' + f_d |p_t2 - p_t1| + r f_d (1 - cos phi + 1 - cos psi)
(with rolling set-points, docs/beyond_the_paper.md: cos(phi - phi*) and cos(psi - psi*); with a
grasp-line set-point e*, plus k_line (1 - t1t2 . e*))
W = sum_j k_vj q_j'^2 (+ the spin friction and contact losses of the sim station)

In the sim station the contact is compliant: the tips penetrate the object by delta_i = -d_i and
store elastic energy V leaves out. For point contact that energy is 1/2 k delta_i^2 exactly
(`contact_elastic_energy`); for any stiffening contact law it is at most B = sum_i |f_i| delta_i
(`contact_energy_bound`).
"""

from __future__ import annotations

import numpy as np
from pinch_drake.analysis.equilibrium import rolling_setpoints, tip_positions
from pinch_drake.simulation import SimulationLog
from pinch_drake.station.sim import RIGID_POINT_STIFFNESS


def kinetic_energy(log: SimulationLog) -> np.ndarray:
    """1/2 v^T M(q) v of the whole plant (fingers with reflected rotor inertia, and object)."""
    plant = log.plant
    context = plant.CreateDefaultContext()
    x = log.signals["plant_state"]
    nq = plant.num_positions()
    out = np.empty(x.shape[1])
    for k in range(x.shape[1]):
        plant.SetPositionsAndVelocities(context, x[:, k])
        v = x[nq:, k]
        out[k] = 0.5 * v @ plant.CalcMassMatrix(context) @ v
    return out


def storage_function(log: SimulationLog) -> np.ndarray:
    """V(t) of the appendix along the logged run, with the run's set-points (the logged
    ``controller_command`` where there is one, else the scenario's ``controller``)."""
    c = log.scenario.controller
    p_t = tip_positions(log.signals["finger_state"], log.rig.hand)
    phi1, phi2, psi1, psi2 = log.signals["rolling_angles"]
    setpoint = rolling_setpoints(log.signals, c.rolling_setpoint)
    phi, psi = phi2 - phi1 - setpoint[0], psi1 - psi2 - setpoint[1]
    command = log.signals.get("controller_command")
    f_d = c.f_d if command is None else command[0]
    d = p_t[3:] - p_t[:3]
    distance = np.linalg.norm(d, axis=0)
    potential = f_d * distance + c.r * f_d * (2.0 - np.cos(phi) - np.cos(psi))
    if command is not None:  # the grasp-line set-point's k_line (1 - t1t2 . e*)
        potential = potential + command[6] * (1.0 - np.sum(d * command[7:10], axis=0) / distance)
    return kinetic_energy(log) + potential


def joint_dissipation(log: SimulationLog) -> np.ndarray:
    """W_joint(t) = sum_j k_vj q_j'^2 [W]."""
    K_v = np.tile(np.asarray(log.scenario.controller.K_v), 2)
    v = log.signals["finger_state"][K_v.size:]
    return K_v @ v**2


def contact_energy_bound(log: SimulationLog) -> np.ndarray:
    """B(t) = sum_i |f_i| max(0, -d_i) [J], an upper bound on the elastic contact energy."""
    f = log.signals["contact_forces"]
    depth = np.maximum(0.0, -log.signals["signed_distance"])
    return np.linalg.norm(f[:3], axis=0) * depth[0] + np.linalg.norm(f[3:], axis=0) * depth[1]


def contact_elastic_energy(log: SimulationLog) -> np.ndarray:
    """sum_i 1/2 k delta_i^2 [J] of point contact, k the tip and object stiffnesses in series."""
    if log.scenario.plant.contact_model != "point":
        raise ValueError("the exact elastic energy is known for point contact only; "
                         "use contact_energy_bound")
    k = 1.0 / (1.0 / log.scenario.contact.point_stiffness + 1.0 / RIGID_POINT_STIFFNESS)
    depth = np.maximum(0.0, -log.signals["signed_distance"])
    return 0.5 * k * np.sum(depth**2, axis=0)
