"""One controller step compiled with numba: tip kinematics, mirror frames, eq. (control), rates.

A Python LeafSystem that calls the plant for two Jacobians and two poses and then does its 3-vector
algebra in numpy spent ~60 us per step, nearly all of it in per-call overhead. Here the fingers'
kinematic chains are read once from the controller's MultibodyPlant (``TipChains``) and the whole
step runs as one compiled function (~2 us with its call from Python; benchmarks/bench_sim.py);
tests/test_controller.py checks it against the plant's Jacobians and against an independent numpy
evaluation of the paper's equations.
"""

from __future__ import annotations

import dataclasses as dc

import numba
import numpy as np
from pydrake.math import RigidTransform

from pinch_drake.contact_frames import cross3, mirror_status


@dc.dataclass(frozen=True)
class TipChains:
    """The two tip centres' kinematic chains from the world frame, as arrays for ``step``.

    ``joints[k, j]`` describes finger k's j-th revolute joint, base to tip: the rotation (9,
    row-major) and translation (3) of its frame F in the previous joint's frame M (or the world),
    then its unit axis in F (3). ``index[k, 0, j]`` and ``index[k, 1, j]`` are its position and
    velocity index in the fingers' q and v; ``tip[k]`` is the tip centre in the last joint's M.
    Weld joints on the way are folded into these fixed transforms.
    """

    joints: np.ndarray  # (2, n, 15)
    index: np.ndarray   # (2, 2, n)
    tip: np.ndarray     # (2, 3)


def tip_chains(plant, tip_frames) -> TipChains:
    """Read the chains world -> tip_frames[k] of a plant with only revolute and weld joints."""
    joint_of_child = {}
    for index in plant.GetJointIndices():
        joint = plant.get_joint(index)
        joint_of_child[joint.child_body().index()] = joint
    joints, index, tip = [], [], []
    for frame in tip_frames:
        chain, body = [], frame.body()
        while body.index() != plant.world_body().index():
            chain.append(joint_of_child[body.index()])
            body = chain[-1].parent_body()
        X = RigidTransform()  # from the last revolute joint's M frame (or the world)
        rows, q_index, v_index = [], [], []
        for joint in reversed(chain):
            X_PF = joint.frame_on_parent().GetFixedPoseInBodyFrame()
            X_MC = joint.frame_on_child().GetFixedPoseInBodyFrame().inverse()
            if joint.type_name() == "weld":
                X = X @ X_PF @ joint.X_FM() @ X_MC
            elif joint.type_name() == "revolute":
                X_F = X @ X_PF
                rows.append(np.concatenate([X_F.rotation().matrix().ravel(), X_F.translation(),
                                            joint.revolute_axis()]))
                q_index.append(joint.position_start())
                v_index.append(joint.velocity_start())
                X = X_MC
            else:
                raise ValueError(f"joint {joint.name()}: the controller's kinematics handle "
                                 f"revolute and weld joints, not {joint.type_name()}")
        joints.append(rows)
        index.append([q_index, v_index])
        tip.append((X @ frame.GetFixedPoseInBodyFrame()).translation())
    return TipChains(np.array(joints), np.array(index, dtype=np.int64), np.array(tip))


# 3-vectors and row-major 3 x 3 matrices as tuples: on the stack, where small arrays would cost
# a heap allocation each.

@numba.njit(cache=True)
def _dot(a, b) -> float:
    return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]


@numba.njit(cache=True)
def _mat_vec(R, v) -> tuple:
    return (R[0] * v[0] + R[1] * v[1] + R[2] * v[2], R[3] * v[0] + R[4] * v[1] + R[5] * v[2],
            R[6] * v[0] + R[7] * v[1] + R[8] * v[2])


@numba.njit(cache=True)
def _mat_mat(A, B) -> tuple:
    return (A[0] * B[0] + A[1] * B[3] + A[2] * B[6], A[0] * B[1] + A[1] * B[4] + A[2] * B[7],
            A[0] * B[2] + A[1] * B[5] + A[2] * B[8], A[3] * B[0] + A[4] * B[3] + A[5] * B[6],
            A[3] * B[1] + A[4] * B[4] + A[5] * B[7], A[3] * B[2] + A[4] * B[5] + A[5] * B[8],
            A[6] * B[0] + A[7] * B[3] + A[8] * B[6], A[6] * B[1] + A[7] * B[4] + A[8] * B[7],
            A[6] * B[2] + A[7] * B[5] + A[8] * B[8])


@numba.njit(cache=True)
def _rotation(x, y, z, angle) -> tuple:
    """Rodrigues: the rotation by ``angle`` about the unit axis (x, y, z)."""
    c, s = np.cos(angle), np.sin(angle)
    C = 1.0 - c
    return (c + x * x * C, x * y * C - z * s, x * z * C + y * s,
            y * x * C + z * s, c + y * y * C, y * z * C - x * s,
            z * x * C - y * s, z * y * C + x * s, c + z * z * C)


@numba.njit(cache=True)
def tip_kinematics(q, joints, index, tip, J, p_tips) -> None:
    """Fill J (12 x num_v, zeroed) with the stack [J_w1; J_v1; J_w2; J_v2] of the tip centres'
    spatial-velocity Jacobians in the world frame and p_tips (2 x 3) with their positions."""
    n = joints.shape[1]
    origins = np.empty((n, 3))
    for k in range(2):
        R_W = (1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0)
        o = (0.0, 0.0, 0.0)
        for j in range(n):
            g = joints[k, j]
            dp = _mat_vec(R_W, (g[9], g[10], g[11]))
            o = (o[0] + dp[0], o[1] + dp[1], o[2] + dp[2])
            R_W = _mat_mat(R_W, (g[0], g[1], g[2], g[3], g[4], g[5], g[6], g[7], g[8]))
            a = _mat_vec(R_W, (g[12], g[13], g[14]))
            column = index[k, 1, j]
            for i in range(3):
                origins[j, i] = o[i]
                J[6 * k + i, column] = a[i]
            R_W = _mat_mat(R_W, _rotation(g[12], g[13], g[14], q[index[k, 0, j]]))
        dp = _mat_vec(R_W, tip[k])
        p = (o[0] + dp[0], o[1] + dp[1], o[2] + dp[2])
        for i in range(3):
            p_tips[k, i] = p[i]
        for j in range(n):
            column = index[k, 1, j]
            a = (J[6 * k, column], J[6 * k + 1, column], J[6 * k + 2, column])
            v = cross3(a, (p[0] - origins[j, 0], p[1] - origins[j, 1], p[2] - origins[j, 2]))
            for i in range(3):
                J[6 * k + 3 + i, column] = v[i]


# ``step``'s params: [f_d, r, reference axis (3), K_v (num_v)].
F_D, RADIUS, REFERENCE, K_V = 0, 1, slice(2, 5), 5
# ``step``'s command, the inputs that may change at run time (docs/beyond_the_paper.md):
# [f_d, phi*, psi*, load force (3), k_line, e* (3)]: the grasp force, the rolling set-points of
# eq. (psiall), a force both tips add to what they apply on the object (hand frame), to carry its
# weight, and the stiffness [N m/rad] and unit direction of a grasp-line set-point, the potential
# k_line (1 - t1t2 . e*) (its forces on the tips +-k_line (I - t1t2 t1t2^T) e* / |p_t2 - p_t1|).
CMD_F_D, CMD_SETPOINT, CMD_LOAD = 0, slice(1, 3), slice(3, 6)
CMD_LINE_GAIN, CMD_LINE = 6, slice(7, 10)
COMMAND_SIZE = 10
NONFINITE_STATE = 5  # the status of a non-finite x (1-4: contact_frames.mirror_status)


def params(f_d: float, r: float, reference, K_v) -> np.ndarray:
    return np.concatenate([[f_d, r], reference, K_v])


# The controller's discrete state, ``memory``: [phi1, phi2, psi1, psi2, stepped yet, q (num_v)].
ROLLING, STEPPED, PREVIOUS_Q = slice(0, 4), 4, 5
# ``out``: [torques (num_v), rates (4), controller frames (12), memory after this step (5 + num_v)];
# the offsets of the last three after the torques:
RATES, FRAMES, NEXT = 0, 4, 16


@numba.njit(cache=True)
def step(x, measured, memory, joints, index, tip, params, command, out) -> int:
    """One controller step into ``out`` = [torques (num_v); rates (4); controller frames (12);
    memory after this step: the rolling angles, 1, q]. Returns 0, or NONFINITE_STATE, or the
    status of contact_frames.mirror_status (``out`` is then not valid).

    x = [q; v] of both fingers; measured: the contact_frames input (only its normals are used);
    memory = [phi1, phi2, psi1, psi2] at the previous step, then 1 and q there (or 0 before a
    first step); params as ``params``; command = [f_d, phi*, psi*, load force (3), k_line, e*
    (3)] (``CMD_*``; f_d here, not params' F_D, is the one used). rates = [phi1', phi2', psi1',
    psi2'] = [t_y1.w_t1, -t_y2.w_t2, t_x1.w_t1, t_x2.w_t2]. The rolling angles advance by the same projections of the
    tips' rotations since the previous step, w_ti dt = J_wi (q - q_previous): the displacement,
    not v dt, so that a state sampled late, twice or not at all (a hand's status stream) neither
    loses nor repeats rolling. torques = eq. (control) with eq. (psiall) on the mirror frames and
    these rolling angles, each measured from its set-point (sin(psi - psi*), sin(phi - phi*):
    with zero set-points, zero load and k_line = 0 the torques are exactly those of eq.
    (control)), plus the load force on each tip and the grasp-line forces, applied at the
    contact points p_ti + r n_zi (J_vi^T F + J_wi^T (r n_zi x F), n_zi the measured normals).
    """
    for value in x:
        if not np.isfinite(value):
            return NONFINITE_STATE
    num_v = x.size // 2
    nxt = out[num_v + NEXT:2 * num_v + NEXT + PREVIOUS_Q]
    nxt[STEPPED] = 1.0
    nxt[PREVIOUS_Q:] = x[:num_v]
    J = np.zeros((12, num_v))
    p_tips = np.empty((2, 3))
    tip_kinematics(x, joints, index, tip, J, p_tips)
    d = (p_tips[1, 0] - p_tips[0, 0], p_tips[1, 1] - p_tips[0, 1], p_tips[1, 2] - p_tips[0, 2])
    norm = np.sqrt(_dot(d, d))
    t1t2 = np.array([d[0] / norm, d[1] / norm, d[2] / norm])
    frames = out[num_v + FRAMES:num_v + NEXT]
    status = mirror_status(measured, t1t2, params[REFERENCE], frames)
    if status:
        return status
    w = np.zeros(6)  # [w_t1; w_t2]
    turn = np.zeros(6)  # the tips' rotations since the previous step
    for column in range(num_v):
        v = x[num_v + column]
        dq = x[column] - memory[PREVIOUS_Q + column] if memory[STEPPED] else 0.0
        for i in range(3):
            w[i] += J[i, column] * v
            w[3 + i] += J[6 + i, column] * v
            turn[i] += J[i, column] * dq
            turn[3 + i] += J[6 + i, column] * dq
    rates, angles = out[num_v + RATES:num_v + FRAMES], nxt[ROLLING]
    for signal, spin in ((rates, w), (angles, turn)):
        signal[0] = _dot(frames[3:6], spin[0:3])
        signal[1] = -_dot(frames[9:12], spin[3:6])
        signal[2] = _dot(frames[0:3], spin[0:3])
        signal[3] = _dot(frames[6:9], spin[3:6])
    for i in range(4):
        angles[i] += memory[i]
    f_d, r = command[CMD_F_D], params[RADIUS]
    a = -r * f_d * np.sin(angles[2] - angles[3] - command[2])  # eq. (psiall), psi - psi*
    b = r * f_d * np.sin(angles[1] - angles[0] - command[1])  # phi - phi*
    # Tip wrenches [tau; f]: finger 1 pushes along +t1t2, finger 2 along -t1t2; the rolling
    # terms -r f_d [(-1)^(i+1) t_xi sin(psi) - t_yi sin(phi)].
    wrench = np.empty(12)
    k_line = command[CMD_LINE_GAIN] / norm
    along = _dot(t1t2, command[CMD_LINE])
    added = np.empty(6)  # the load and line forces on tips 1 and 2
    for i in range(3):
        line = k_line * (command[7 + i] - along * t1t2[i])  # on tip 2; minus it on tip 1
        added[i] = command[3 + i] - line
        added[3 + i] = command[3 + i] + line
        wrench[i] = a * frames[i] + b * frames[3 + i]
        wrench[3 + i] = f_d * t1t2[i] + added[i]
        wrench[6 + i] = b * frames[9 + i] - a * frames[6 + i]
        wrench[9 + i] = -f_d * t1t2[i] + added[3 + i]
    if command[CMD_LINE_GAIN] != 0.0 or command[3] != 0.0 or command[4] != 0.0 or command[5] != 0.0:
        # applied at the contact point p_t + r n_z, not at the tip centre: the moment r n_z x F,
        # so that the rolling term need not react it (docs/beyond_the_paper.md)
        for k in range(2):
            n = cross3((frames[6 * k], frames[6 * k + 1], frames[6 * k + 2]),
                       (frames[6 * k + 3], frames[6 * k + 4], frames[6 * k + 5]))
            m = cross3(n, (added[3 * k], added[3 * k + 1], added[3 * k + 2]))
            for i in range(3):
                wrench[6 * k + i] += r * m[i]
    for column in range(num_v):
        torque = -params[K_V + column] * x[num_v + column]
        for row in range(12):
            torque += wrench[row] * J[row, column]
        out[column] = torque
    return 0
