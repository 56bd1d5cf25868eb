"""Station 2: the paper's ideal model, rigid tips rolling without slip on a rigid object.

The dynamics are eqs. (sys1)-(sys2) under the constraints (cons): per finger i, the contact
constraint D_i (normal, multiplier f_i) and the rolling constraint A_i (the two tangents,
multipliers lambda_i = [lambda_xi, lambda_yi]), with the spin friction K_s Q_s w_rel_i about the
interaction line c1c2 and no gravity (assumption iv). The fingers' M_i, C_i q_i' come from the
fingers-only plant (reflected rotor inertia included); the object's M = diag(m I3, I_o) from its
SDF inertia, with the gyroscopic term w_o x I_o w_o of a rigid body (zero for the cube and the
sphere).

Continuous state x = [q (n); v (n); p_o (3); quat_o (4, wxyz); v_o (3); w_o (3)], everything in
the hand frame H, n the two pinching fingers' joints (8 for sim_finger, 6 for smg; StateLayout).
The generalised velocity is nu = [v; v_o; w_o] (n + 6). Each derivative solves the KKT system

    [M_s  G^T] [nu' ]   [tau - C v - spin terms          ]
    [G    0  ] [lamb] = [-G' nu - 2 zeta/T G nu - e / T^2 ],

G (6 x (n + 6)) stacking rows [n_z; t_x; t_y]^T (v_tip - v_object) at each contact point, i.e. the
rows D_i, A_i of eq. (cons), and e the penetration -d of each tip sphere on its normal row
(Baumgarte stabilisation). G' nu is a forward difference of G nu along the configuration
velocity. The multipliers are then [f_i, lambda_xi, lambda_yi] of eq. (sys1), and the force tip i
applies to the object is n_zi f_i + t_xi lambda_xi + t_yi lambda_yi.
"""

from __future__ import annotations

import dataclasses as dc
import math

import numpy as np
from pydrake.common.eigen_geometry import AngleAxis, Quaternion
from pydrake.common.value import AbstractValue
from pydrake.math import RotationMatrix
from pydrake.math import VectorToSkewSymmetric as skew
from pydrake.multibody.tree import JacobianWrtVariable
from pydrake.systems.framework import (BasicVector, Diagram, DiagramBuilder, LeafSystem,
                                       ValueProducer)
from pydrake.systems.primitives import MatrixGain, Multiplexer

from pinch_drake import contact_frames
from pinch_drake.contact_frames import cross
from pinch_drake.hand import Hand, finger_state_selector
from pinch_drake.initial import solve_finger_ik, touching_target
from pinch_drake.object_model import ObjectModel
from pinch_drake.rig import Rig
from pinch_drake.scenario import Scenario, ScenarioError
from pinch_drake.station import Station, cheat_ports
from pinch_drake.station.sim import analysis_plant, object_pose

BAUMGARTE_TIME = 0.005  # s: T of the constraint stabilisation
BAUMGARTE_DAMPING = 1.0  # zeta
DIFFERENCE_STEP = 1e-6  # s: the step of the forward difference that gives G' nu
MANIFOLD_TOLERANCE = 1e-6  # m: how far the initial tips may be from the object's surface



@dc.dataclass(frozen=True)
class StateLayout:
    """Slices of the continuous state (see the module docstring)."""

    Q: slice
    V: slice
    P_O: slice
    QUAT_O: slice
    V_O: slice
    W_O: slice

    @classmethod
    def for_joints(cls, n: int) -> "StateLayout":
        return cls(slice(0, n), slice(n, 2 * n), slice(2 * n, 2 * n + 3),
                   slice(2 * n + 3, 2 * n + 7), slice(2 * n + 7, 2 * n + 10),
                   slice(2 * n + 10, 2 * n + 13))

    @property
    def n(self) -> int:
        return self.Q.stop

    @property
    def size(self) -> int:
        return self.W_O.stop

    @property
    def num_velocities(self) -> int:
        return self.n + 6


def quaternion_to_rotation(quat: np.ndarray) -> np.ndarray:
    """The rotation matrix of the quaternion [w, x, y, z] (normalised first)."""
    return RotationMatrix(Quaternion(quat / math.sqrt(quat @ quat))).matrix()


def quaternion_rate(quat: np.ndarray, w: np.ndarray) -> np.ndarray:
    """quat' = 1/2 [0; w] (x) quat for the angular velocity w in the fixed frame.

    Hand-written: Drake's CalculateQuaternionDtFromAngularVelocityExpressedInB wants w in the
    body frame, and rotating it there costs 15.5 us per derivative against 8.5 us for this."""
    return 0.5 * np.concatenate([[-(w @ quat[1:])], quat[0] * w + cross(w, quat[1:])])


def rotation_exp(w: np.ndarray) -> np.ndarray:
    """exp(w^), the rotation by |w| about w."""
    angle = math.sqrt(w @ w)
    if angle < 1e-12:
        return np.eye(3) + skew(w)
    return RotationMatrix(AngleAxis(angle, w / angle)).matrix()


@dc.dataclass
class Contacts:
    """The contact kinematics at one configuration, finger 1 first, hand frame."""

    J: tuple  # the two 6 x n spatial-velocity Jacobians [J_w; J_v] of the tip centres
    c: tuple  # closest points on the object
    n_z: tuple  # normals from the tip into the object
    t_x: tuple
    t_y: tuple
    d: np.ndarray  # signed distances of the tip spheres to the object
    G: np.ndarray  # 6 x (n + 6): per finger the rows D_i (n_z) and A_i (t_x, t_y) of eq. (cons)


class ReferenceDynamics(LeafSystem):
    """The constrained dynamics of eqs. (sys1), (sys2), (cons); see the module docstring.

    Input: ``fingers.torque_commanded`` [u1; u2]. Outputs: ``fingers.state_measured``
    [q1; q2; v1; v2]; ``fingers.torque_measured`` (= the command); ``contact_frames``
    [t_x1, t_y1, t_x2, t_y2]; ``contact_forces`` [f_1; f_2] on the object; ``contact_points``
    [c_1; c_2]; ``signed_distance`` [d_1, d_2]; ``multipliers`` [f_1, f_2, lambda_x1, lambda_y1,
    lambda_x2, lambda_y2]; ``object_state`` [p_o (3); quat_o (4, wxyz); w_o (3); v_o (3)].
    """

    def __init__(self, object_model: ObjectModel, spin_friction: float, hand: Hand):
        super().__init__()
        self.hand = hand
        self.plant, self.tip_frames = hand.kinematics.plant, hand.kinematics.tip_frames
        self._plant_context = self.plant.CreateDefaultContext()
        self.object = object_model
        self._K_s = spin_friction
        self._r = hand.tip_radius
        self.layout = x = StateLayout.for_joints(hand.num_joints)
        n = x.n
        self._torque = self.DeclareVectorInputPort("fingers.torque_commanded", n)
        self.DeclareContinuousState(x.size)
        state = {self.all_state_ticket()}
        new = AbstractValue.Make(()).Clone
        self._contacts = self.DeclareCacheEntry(
            "contacts", ValueProducer(allocate=new, calc=self._calc_contacts), state)
        self._dynamics = self.DeclareCacheEntry(
            "dynamics", ValueProducer(allocate=new, calc=self._calc_dynamics),
            state | {self._torque.ticket()})
        contacts, dynamics = {self._contacts.ticket()}, {self._dynamics.ticket()}
        self.DeclareVectorOutputPort("fingers.state_measured", 2 * n,
                                     self._calc_finger_state, state)
        self.DeclareVectorOutputPort("fingers.torque_measured", n,
                                     self._calc_torque, {self._torque.ticket()})
        self.DeclareVectorOutputPort("contact_frames", 12, self._calc_frames, contacts)
        self.DeclareVectorOutputPort("contact_forces", 6, self._calc_forces, dynamics)
        self.DeclareVectorOutputPort("contact_points", 6, self._calc_points, contacts)
        self.DeclareVectorOutputPort("signed_distance", 2, self._calc_distance, contacts)
        self.DeclareVectorOutputPort("multipliers", 6, self._calc_multipliers, dynamics)
        self.DeclareVectorOutputPort("object_state", 13, self._calc_object_state, state)

    # Kinematics.

    def contacts_at(self, q, p_o, R_o) -> Contacts:
        """Tip Jacobians, closest points, contact frames and G at the configuration q, p_o, R_o."""
        self.plant.SetPositions(self._plant_context, q)
        world = self.plant.world_frame()
        J, c, n_z, t_x, t_y, d = [], [], [], [], [], np.zeros(2)
        n = self.layout.n
        G = np.zeros((6, self.layout.num_velocities))
        for i, frame in enumerate(self.tip_frames):
            J_i = self.plant.CalcJacobianSpatialVelocity(
                self._plant_context, JacobianWrtVariable.kV, frame, np.zeros(3), world, world)
            p_i = frame.CalcPoseInWorld(self._plant_context).translation()
            c_i, n_out, dist = self.object.closest(R_o, p_o, p_i)
            n_i = -n_out
            tx_i, ty_i = contact_frames.tangents_from_normal(n_i, self.hand.finger_y[i])
            E = np.array([n_i, tx_i, ty_i])
            # Velocity of the tip's material point at p_t + r n_z, minus the object's at c_i.
            J_c = J_i[3:] - self._r * skew(n_i) @ J_i[:3]
            rows = slice(3 * i, 3 * i + 3)
            G[rows, :n] = E @ J_c
            G[rows, n:n + 3] = -E
            G[rows, n + 3:] = E @ skew(c_i - p_o)
            J.append(J_i)
            c.append(c_i)
            n_z.append(n_i)
            t_x.append(tx_i)
            t_y.append(ty_i)
            d[i] = dist - self._r
        return Contacts(tuple(J), tuple(c), tuple(n_z), tuple(t_x), tuple(t_y), d, G)

    def _calc_contacts(self, context, value) -> None:
        x, L = context.get_continuous_state_vector().CopyToVector(), self.layout
        value.set_value(self.contacts_at(x[L.Q], x[L.P_O], quaternion_to_rotation(x[L.QUAT_O])))

    # Dynamics.

    def _calc_dynamics(self, context, value) -> None:
        """(nu', multipliers) from the KKT system of the module docstring."""
        x, L = context.get_continuous_state_vector().CopyToVector(), self.layout
        n, nv = L.n, L.num_velocities
        q, v, p_o, w_o = x[L.Q], x[L.V], x[L.P_O], x[L.W_O]
        R_o = quaternion_to_rotation(x[L.QUAT_O])
        nu = np.concatenate([v, x[L.V_O], w_o])
        k = self._contacts.Eval(context)

        self.plant.SetPositionsAndVelocities(self._plant_context, np.concatenate([q, v]))
        M_s = np.zeros((nv, nv))
        M_s[:n, :n] = self.plant.CalcMassMatrix(self._plant_context)
        M_s[n:n + 3, n:n + 3] = self.object.mass * np.eye(3)
        I_o = R_o @ self.object.inertia @ R_o.T
        M_s[n + 3:, n + 3:] = I_o
        rhs = np.zeros(nv)
        rhs[:n] = self._torque.Eval(context) - self.plant.CalcBiasTerm(self._plant_context)
        rhs[n + 3:] = -cross(w_o, I_o @ w_o)
        if self._K_s > 0:  # K_s Q_s w_rel_i: on tip i in eq. (sys1), on the object in eq. (sys2)
            line = k.c[1] - k.c[0]
            u = line / math.sqrt(line @ line)
            for J_i in k.J:
                tau = self._K_s * u * (u @ (J_i[:3] @ v - w_o))
                rhs[:n] -= J_i[:3].T @ tau
                rhs[n + 3:] += tau

        # G' nu by a forward difference along the configuration velocity.
        h = DIFFERENCE_STEP
        G_ahead = self.contacts_at(q + h * v, p_o + h * x[L.V_O], rotation_exp(h * w_o) @ R_o).G
        G_dot_nu = (G_ahead - k.G) @ nu / h
        penetration = np.zeros(6)
        penetration[[0, 3]] = -k.d
        T, zeta = BAUMGARTE_TIME, BAUMGARTE_DAMPING
        b = -G_dot_nu - (2 * zeta / T) * (k.G @ nu) - penetration / T**2

        kkt = np.zeros((nv + 6, nv + 6))
        kkt[:nv, :nv] = M_s
        kkt[:nv, nv:] = k.G.T
        kkt[nv:, :nv] = k.G
        solution = np.linalg.solve(kkt, np.concatenate([rhs, b]))
        value.set_value((solution[:nv], solution[nv:]))

    def DoCalcTimeDerivatives(self, context, derivatives) -> None:
        x, L = context.get_continuous_state_vector().CopyToVector(), self.layout
        accel, _ = self._dynamics.Eval(context)
        quat = x[L.QUAT_O] / math.sqrt(x[L.QUAT_O] @ x[L.QUAT_O])
        derivatives.get_mutable_vector().SetFromVector(np.concatenate([
            x[L.V], accel[:L.n], x[L.V_O], quaternion_rate(quat, x[L.W_O]), accel[L.n:]]))

    # Outputs.

    def _calc_finger_state(self, context, output: BasicVector) -> None:
        x = context.get_continuous_state_vector().CopyToVector()
        output.SetFromVector(x[:2 * self.layout.n])

    def _calc_torque(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._torque.Eval(context))

    def _calc_frames(self, context, output: BasicVector) -> None:
        k = self._contacts.Eval(context)
        output.SetFromVector(contact_frames.pack(k.t_x[0], k.t_y[0], k.t_x[1], k.t_y[1]))

    def _calc_forces(self, context, output: BasicVector) -> None:
        k = self._contacts.Eval(context)
        _, lam = self._dynamics.Eval(context)
        output.SetFromVector(np.concatenate([
            k.n_z[i] * lam[3 * i] + k.t_x[i] * lam[3 * i + 1] + k.t_y[i] * lam[3 * i + 2]
            for i in range(2)]))

    def _calc_points(self, context, output: BasicVector) -> None:
        output.SetFromVector(np.concatenate(self._contacts.Eval(context).c))

    def _calc_distance(self, context, output: BasicVector) -> None:
        output.SetFromVector(self._contacts.Eval(context).d)

    def _calc_multipliers(self, context, output: BasicVector) -> None:
        _, lam = self._dynamics.Eval(context)
        output.SetFromVector(lam[[0, 3, 1, 2, 4, 5]])

    def _calc_object_state(self, context, output: BasicVector) -> None:
        x, L = context.get_continuous_state_vector().CopyToVector(), self.layout
        quat = x[L.QUAT_O] / math.sqrt(x[L.QUAT_O] @ x[L.QUAT_O])
        output.SetFromVector(np.concatenate([x[L.P_O], quat, x[L.W_O], x[L.V_O]]))


def sim_plant_state_matrix(plant, fingers) -> np.ndarray:
    """S with the sim station's ``plant_state`` = S [fingers.state_measured; object_state], for
    the sim station's ``plant`` and its pinching ``fingers``."""
    nq = plant.num_positions()
    body = plant.GetBodyByName("object")
    q0, v0 = body.floating_positions_start(), nq + body.floating_velocities_start_in_v()
    m = 2 * sum(plant.num_velocities(f) for f in fingers)
    S = np.zeros((nq + plant.num_velocities(), m + 13))
    S[:, :m] = finger_state_selector(plant, fingers).T
    # The floating joint's q = [quat (wxyz); p], v = [w; v]; object_state = [p; quat; w; v].
    for rows, start, size in ((q0, 3, 4), (q0 + 4, 0, 3), (v0, 7, 3), (v0 + 3, 10, 3)):
        S[rows:rows + size, m + start:m + start + size] = np.eye(size)
    return S


# Logged in every run: logger name -> exported port.
LOGGED = {
    "plant_state": "plant_state",
    "finger_state": "fingers.state_measured",
    "contact_forces": "contact_truth.contact_forces",
    "contact_points": "contact_truth.contact_points",
    "contact_frames": "contact_truth.contact_frames",
    "signed_distance": "contact_truth.signed_distance",
}


def make_reference_station(rig: Rig) -> Station:
    """The reference station: the ``fingers.*`` ports shared with every station, the
    ``contact_truth.*`` cheat ports of the sim station (same conventions; ``contact_forces`` from
    the multipliers), ``plant_state`` in the layout of the sim station's plant, and the cheat
    ports ``multipliers`` and ``object_state`` (see ReferenceDynamics). Its initializer is
    ``set_reference_initial_state``. The state is continuous: Drake's default integrator
    (RK3, accuracy 1e-4) keeps the tips within 1e-9 m of the surface on the bundled scenarios."""
    builder = DiagramBuilder()
    hand = rig.hand
    dynamics = builder.AddNamedSystem("reference_dynamics", ReferenceDynamics(
        rig.object_model, rig.scenario.contact.spin_friction, hand))
    state = builder.AddNamedSystem("plant_state_mux", Multiplexer([2 * hand.num_joints, 13]))
    builder.Connect(dynamics.GetOutputPort("fingers.state_measured"), state.get_input_port(0))
    builder.Connect(dynamics.GetOutputPort("object_state"), state.get_input_port(1))
    plant, fingers = analysis_plant(rig)
    layout = builder.AddNamedSystem("plant_state", MatrixGain(sim_plant_state_matrix(plant,
                                                                                     fingers)))
    builder.Connect(state.get_output_port(), layout.get_input_port())
    builder.ExportOutput(layout.get_output_port(), "plant_state")
    builder.ExportInput(dynamics.GetInputPort("fingers.torque_commanded"),
                        "fingers.torque_commanded")
    for name in ("fingers.state_measured", "fingers.torque_measured", "multipliers",
                 "object_state"):
        builder.ExportOutput(dynamics.GetOutputPort(name), name)
    for name in ("contact_frames", "contact_forces", "contact_points", "signed_distance"):
        builder.ExportOutput(dynamics.GetOutputPort(name), f"contact_truth.{name}")
    diagram = builder.Build()
    diagram.set_name("station")
    return Station("reference", diagram, cheat_ports(diagram), dict(LOGGED), plant,
                   lambda context: set_reference_initial_state(diagram, context, rig.scenario))


def reference_tip_targets(scenario: Scenario, dynamics: ReferenceDynamics) -> list[np.ndarray]:
    """Each ``initial.tip`` target moved to touch the object at zero penetration: c + r n."""
    X_HB = object_pose(scenario)
    R, p = X_HB.rotation().matrix(), X_HB.translation()
    targets = []
    for i, target in enumerate((scenario.initial.tip1, scenario.initial.tip2)):
        c, n, _ = dynamics.object.closest(R, p, np.asarray(target, dtype=float))
        targets.append(touching_target(i, target, c, n, 0.0, dynamics.hand.tip_radius))
    return targets


def polish_ik(dynamics: ReferenceDynamics, q: np.ndarray, targets) -> np.ndarray:
    """Gauss-Newton steps (minimum norm) on the tip positions, from solve_finger_ik's answer
    (within its 1e-5 m tolerance) to round-off: a gap left at t = 0 would be closed by the
    stabilisation with work f_i d_i that the storage function does not account for."""
    plant, context = dynamics.plant, dynamics.plant.CreateDefaultContext()
    world = plant.world_frame()
    q = q.copy()
    for _ in range(5):
        plant.SetPositions(context, q)
        for frame, target in zip(dynamics.tip_frames, targets):
            error = target - frame.CalcPoseInWorld(context).translation()
            J_v = plant.CalcJacobianTranslationalVelocity(
                context, JacobianWrtVariable.kQDot, frame, np.zeros(3), world, world)
            q += np.linalg.pinv(J_v) @ error
    return q


def set_reference_initial_state(station: Diagram, context, scenario: Scenario) -> np.ndarray:
    """Puts the reference station (in its own ``context``) at rest in the scenario's grasp:
    object at ``object.position``/``rpy_deg``, fingers at ``initial.q`` or solved by IK for the
    tip targets. Raises ScenarioError if a tip is more than MANIFOLD_TOLERANCE off the object's
    surface. Returns q = [q1; q2]. It takes the scenario as given: apply
    ``scenario.perturbed`` first for a jittered start."""
    dynamics = station.GetSubsystemByName("reference_dynamics")
    if scenario.initial.q is not None:
        q = np.asarray(scenario.initial.q, dtype=float)
    else:
        targets = reference_tip_targets(scenario, dynamics)
        q = polish_ik(dynamics, solve_finger_ik(dynamics.plant, dynamics.tip_frames, targets,
                                                dynamics.hand), targets)
    X_HB = object_pose(scenario)
    L = dynamics.layout
    x = np.zeros(L.size)
    x[L.Q] = q
    x[L.P_O] = X_HB.translation()
    x[L.QUAT_O] = X_HB.rotation().ToQuaternion().wxyz()
    gap = dynamics.contacts_at(q, x[L.P_O], X_HB.rotation().matrix()).d
    if np.abs(gap).max() > MANIFOLD_TOLERANCE:
        raise ScenarioError(
            f"initial grasp: the tips are {np.round(1e3 * gap, 4).tolist()} mm from the object's "
            f"surface; the reference station needs them on it within "
            f"{1e3 * MANIFOLD_TOLERANCE:g} mm")
    station.GetMutableSubsystemContext(dynamics, context).SetContinuousState(x)
    return q


def station_state_from_plant_state(rig: Rig, plant_state: np.ndarray) -> np.ndarray:
    """The reference station's continuous state from its ``plant_state`` output (inverts the
    layout of ``sim_plant_state_matrix``)."""
    fingers_and_object = sim_plant_state_matrix(*analysis_plant(rig)).T @ plant_state
    m = 2 * rig.hand.num_joints
    finger, obj = fingers_and_object[:m], fingers_and_object[m:]
    return np.concatenate([finger, obj[0:3], obj[3:7], obj[10:13], obj[7:10]])
