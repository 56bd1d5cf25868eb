"""The reorientation experiment (docs/beyond_the_paper.md): a settled grasp turns its object to a
sequence of orientation targets; how close, how fast, at what grasp force, with or without slip.

Every figure comes from the run: the object's orientation from the plant's state (or the
reference station's), the grasp force from the contact results, slip from the tips' velocities
relative to the object at the contact points (metrics.slip_speeds). The target [a, b] [deg] is
the rotation a y_g + b z_g of ReorientConfig, relative to the object's orientation at
``reorient.start``; a target counts as settled within 0.5 deg with truth frames and 2 deg with
tactile frames (issue 16's criteria); the grasp frame (x_g the grasp line then) is recomputed here
from the logged finger state, not read from the controller.
"""

from __future__ import annotations

import copy
import dataclasses as dc

import numpy as np

from pinch_drake.analysis.equilibrium import equilibrium_series, tip_positions
from pinch_drake.analysis.metrics import SLIP_SPEED, SLIP_TIME, _first_sustained, slip_speeds
from pinch_drake.control.orientation import commanded_rotation, grasp_frame
from pinch_drake.scenario import ReorientConfig, Scenario, validate
from pinch_drake.simulation import SimulationLog, simulate

# the first criterion of issue 16: each target settles to this error, by the frames' source
SETTLED_DEG = {"truth": 0.5, "tactile": 2.0}
FORCE_ERROR_REL = 0.02  # and the grasp force stays within this fraction of f_d


def with_targets(scenario: Scenario, targets_deg=None, where: str = "reorient",
                 start: float | None = None, hold: float | None = None) -> Scenario:
    """The scenario with a ReorientConfig (its own, or the default) whose targets are
    ``targets_deg``, starting at ``start`` [s] and holding each ``hold`` [s] (None: keep the
    config's), lasting until the last target's hold ends; validated."""
    out = copy.deepcopy(scenario)
    out.reorient = copy.deepcopy(scenario.reorient) or ReorientConfig()
    if targets_deg is not None:
        out.reorient.targets_deg = [list(map(float, t)) for t in targets_deg]
    if start is not None:
        out.reorient.start = start
    if hold is not None:
        out.reorient.hold = hold
    r = out.reorient
    out.duration = r.start + r.hold * len(r.targets_deg)
    validate(out, where=where)
    return out


@dc.dataclass
class ReorientResult:
    report: dict
    log: SimulationLog
    t: np.ndarray
    achieved_deg: np.ndarray  # 2 x T: the object's swing [a, b] relative to the start
    commanded_deg: np.ndarray  # 2 x T: the ramped command (ObjectOrientationController)
    error_deg: np.ndarray  # T: angle between the achieved and commanded grasp axis
    grasp_force: np.ndarray  # 2 x T

    @property
    def passed(self) -> bool:
        return self.report["verdict"] == "PASS"


def object_rotations(log: SimulationLog) -> np.ndarray:
    """The object's rotation matrices (T x 3 x 3, hand frame) from the plant's state."""
    plant = log.plant
    context = plant.CreateDefaultContext()
    body = plant.GetBodyByName("object")
    out = np.empty((log.t.size, 3, 3))
    for k in range(log.t.size):
        plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, k])
        out[k] = body.EvalPoseInWorld(context).rotation().matrix()
    return out


def _swing(frame: np.ndarray, x_new: np.ndarray) -> np.ndarray:
    """[a, b] [rad] of the shortest rotation taking x_g to x_new (its axis is in y_g, z_g)."""
    x = frame[:, 0]
    axis = np.cross(x, x_new)
    s = np.linalg.norm(axis)
    if s == 0.0:
        return np.zeros(2)
    angle = np.arctan2(s, x @ x_new)
    return angle * np.array([axis @ frame[:, 1], axis @ frame[:, 2]]) / s


def f_d_history(t: np.ndarray, f_d: np.ndarray, step: float = 1e-3) -> list[list[float]]:
    """[[t, f_d], ...]: the first sample, each sample where f_d moved by more than ``step`` [N]
    since the last one listed, and the last sample."""
    out, last = [[float(t[0]), float(f_d[0])]], f_d[0]
    for k in range(1, t.size):
        if abs(f_d[k] - last) > step:
            out.append([float(t[k]), float(f_d[k])])
            last = f_d[k]
    if out[-1][0] != float(t[-1]):
        out.append([float(t[-1]), float(f_d[-1])])
    return out


def run_reorient(scenario: Scenario, station_kind: str = "sim", meshcat=None,
                 progress: bool | None = None) -> ReorientResult:
    """Runs a scenario with ``reorient`` set (``with_targets``) and judges each target."""
    r = scenario.reorient
    log = simulate(scenario, meshcat=meshcat, progress=progress, station_kind=station_kind)
    t = log.t
    start = int(np.searchsorted(t, r.start))
    hand = log.rig.hand
    p = tip_positions(log.signals["finger_state"][:, start:start + 1], hand)[:, 0]
    frame = grasp_frame(p[3:] - p[:3], np.asarray(hand.tangent_reference, dtype=float))
    R = object_rotations(log)
    R0 = R[start]
    commanded = log.signals["orientation_command"][:2]
    achieved = np.zeros((2, t.size))
    error = np.zeros(t.size)
    spin = np.zeros(t.size)
    for k in range(start, t.size):
        rel = R[k] @ R0.T
        x_now = rel @ frame[:, 0]
        achieved[:, k] = _swing(frame, x_now)
        R_cmd = commanded_rotation(frame, commanded[:, k])
        x_cmd = R_cmd @ frame[:, 0]
        error[k] = np.arctan2(np.linalg.norm(np.cross(x_now, x_cmd)), x_now @ x_cmd)
        # the turn about the grasp axis left over once the swing is undone
        residual = R_cmd.T @ rel
        y = residual @ frame[:, 1]
        spin[k] = np.arctan2(y @ frame[:, 2], y @ frame[:, 1])
    error_deg = np.degrees(error)
    f_d = scenario.controller.f_d
    eq = equilibrium_series(log.signals, f_d, hand)
    pushing = log.signals["contact_normal_forces"] > 0
    settled_deg = SETTLED_DEG[scenario.contact_frames]
    targets = []
    for k, target in enumerate(r.targets_deg):
        begin, end = r.start + k * r.hold, r.start + (k + 1) * r.hold
        window = np.flatnonzero((t >= begin) & (t < end))
        ok = error_deg[window] <= settled_deg
        settle = None
        if ok[-1]:
            bad = np.flatnonzero(~ok)
            settle = float(t[window[bad[-1] + 1]] - begin) if bad.size else 0.0
        sliding = (slip_speeds(log, window) > SLIP_SPEED) & pushing[:, window]
        slip_at = _first_sustained(t[window], sliding, SLIP_TIME)
        # the grasp force: |f_i| of the contact results against the f_d commanded then
        f_cmd = log.signals["controller_command"][0, window]
        force_error = np.max(np.abs(eq.grasp_force[:, window] - f_cmd), axis=0) / f_cmd
        targets.append({
            "target_deg": list(map(float, target)),
            "start_s": float(begin),
            "orientation_error_deg": float(error_deg[window[-1]]),
            "achieved_deg": np.degrees(achieved[:, window[-1]]).tolist(),
            "spin_about_grasp_axis_deg": float(np.degrees(spin[window[-1]])),
            "settle_time_s": settle,
            "force_error_rel_max": float(force_error.max()),
            "slip_detected": slip_at is not None,
            "slip_at_s": slip_at,
            "max_slip_speed_m_s": float(slip_speeds(log, window).max()),
        })
    reasons = []
    for k, item in enumerate(targets):
        if item["settle_time_s"] is None or item["settle_time_s"] > r.hold:
            reasons.append(f"target {k + 1} {item['target_deg']}: error "
                           f"{item['orientation_error_deg']:.2f} deg at its end > {settled_deg}")
        if item["force_error_rel_max"] > FORCE_ERROR_REL:
            reasons.append(f"target {k + 1}: grasp force off f_d by up to "
                           f"{100 * item['force_error_rel_max']:.2f} % > "
                           f"{100 * FORCE_ERROR_REL:g} %")
        if item["slip_detected"]:
            reasons.append(f"target {k + 1}: slip at {item['slip_at_s']:.3f} s")
    report = {
        "scenario": scenario.name,
        "station": station_kind,
        "contact_frames": scenario.contact_frames,
        "f_d_N": f_d,
        "orientation_stiffness_N_m_rad": scenario.controller.orientation_stiffness,
        "reorient": dc.asdict(r),
        "grasp_frame": frame.T.tolist(),
        "duration_s": float(t[-1]),
        "wall_time_s": log.wall_time_s,
        "targets": targets,
        "orientation_error_deg_max": max(item["orientation_error_deg"] for item in targets),
        "settle_time_s_max": (None if any(i["settle_time_s"] is None for i in targets)
                              else max(i["settle_time_s"] for i in targets)),
        "force_error_rel_max": max(item["force_error_rel_max"] for item in targets),
        "slip_detected": any(item["slip_detected"] for item in targets),
        "f_d_history": f_d_history(t, log.signals["controller_command"][0]),
        "criteria": {"orientation_error_deg": settled_deg, "settle_time_s": r.hold,
                     "force_error_rel": FORCE_ERROR_REL},
        "verdict": "FAIL" if reasons else "PASS",
        "reasons": reasons,
    }
    return ReorientResult(report, log, t, np.degrees(achieved), np.degrees(commanded),
                          error_deg, eq.grasp_force)


def plot_reorient(result: ReorientResult, path: str) -> None:
    """Commanded and achieved angles, the orientation error and the grasp force against f_d."""
    settled_deg = result.report["criteria"]["orientation_error_deg"]
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    t = result.t
    fig, axes = plt.subplots(3, 1, figsize=(8, 8), sharex=True)
    for i, (axis, style) in enumerate((("y_g", "-"), ("z_g", "--"))):
        axes[0].plot(t, result.commanded_deg[i], "k" + style, lw=0.8, label=f"commanded, {axis}")
        axes[0].plot(t, result.achieved_deg[i], style, lw=1.2, label=f"achieved, {axis}")
    axes[0].set_ylabel("object orientation [deg]")
    axes[0].legend(ncol=2, fontsize=7)
    axes[1].semilogy(t, np.maximum(result.error_deg, 1e-3), lw=1)
    axes[1].axhline(settled_deg, color="r", lw=0.8, ls=":", label=f"{settled_deg} deg")
    axes[1].set_ylabel("orientation error [deg]")
    axes[1].legend(fontsize=7)
    f_cmd = result.log.signals["controller_command"][0]
    axes[2].plot(t[1:], result.grasp_force[0, 1:], lw=1, label="$|f_1|$")
    axes[2].plot(t[1:], result.grasp_force[1, 1:], "--", lw=1, label="$|f_2|$")
    axes[2].plot(t, f_cmd, "k:", lw=0.8, label="$f_d$")
    axes[2].fill_between(t, f_cmd * (1 - FORCE_ERROR_REL), f_cmd * (1 + FORCE_ERROR_REL),
                         color="k", alpha=0.08, label="$\\pm$2 %")
    axes[2].set_ylabel("grasp force [N]")
    axes[2].set_xlabel("time [s]")
    axes[2].legend(ncol=4, fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
        for item in result.report["targets"]:
            ax.axvline(item["start_s"], color="0.7", lw=0.5)
    fig.suptitle(f"{result.report['scenario']}: in-hand reorientation "
                 f"({result.report['contact_frames']} frames)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
