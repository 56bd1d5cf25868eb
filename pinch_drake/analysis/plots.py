"""Figures of the paper, drawn from logged runs."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from pinch_drake.analysis.equilibrium import EquilibriumSeries  # noqa: E402
from pinch_drake.simulation import SimulationLog  # noqa: E402


def plot_time_responses(log: SimulationLog, eq: EquilibriumSeries, path: str) -> None:
    """Fig. qdot: finger joint velocities, object velocities and grasp force against f_d."""
    t = log.t
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    joints = log.signals["finger_state"].shape[0] // 2  # [q1; q2; v1; v2], any hand
    per_finger = joints // 2
    v = log.signals["finger_state"][joints:]
    for k in range(joints):
        axes[0].plot(t, v[k], lw=1,
                     label=f"$\\dot q_{{{k // per_finger + 1}{k % per_finger + 1}}}$",
                     ls="-" if k < per_finger else "--")
    axes[0].set_ylabel("joint velocity [rad/s]")
    axes[0].legend(ncol=4, fontsize=7)
    w, p_dot = log.signals["object_velocity"][:3], log.signals["object_velocity"][3:]
    for k, axis in enumerate("xyz"):
        axes[1].plot(t, p_dot[k], lw=1, label=f"$\\dot p_{{o,{axis}}}$")
        axes[2].plot(t, w[k], lw=1, label=f"$\\omega_{{o,{axis}}}$")
    axes[1].set_ylabel("object velocity [m/s]")
    axes[2].set_ylabel("object angular\nvelocity [rad/s]")
    axes[1].legend(ncol=3, fontsize=7)
    axes[2].legend(ncol=3, fontsize=7)
    f_d = log.scenario.controller.f_d
    axes[3].plot(t[1:], eq.grasp_force[0, 1:], label="$|f_1|$ (contact results)")
    axes[3].plot(t[1:], eq.grasp_force[1, 1:], "--", label="$|f_2|$ (contact results)")
    axes[3].axhline(f_d, color="k", lw=0.8, ls=":", label=f"$f_d$ = {f_d:g} N")
    axes[3].set_ylabel("grasp force [N]")
    axes[3].set_xlabel("time [s]")
    axes[3].legend(fontsize=7)
    for ax in axes:
        ax.grid(alpha=0.3)
    fig.suptitle(f"{log.scenario.name}: time responses (cf. the paper's Fig. qdot)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_passivity(result, path: str) -> None:
    """V, W, the energy-balance residual e(t) and the three equilibrium conditions of a
    ``passivity.PassivityResult``."""
    e, eq = result.energy, result.equilibrium
    sim = result.log.station_kind != "reference"
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    axes[0].plot(e.t, e.V, label="V")
    if sim:
        axes[0].plot(e.t, e.V + e.contact_elastic, "--", label="V + $E_c$ (tip elastic energy)")
    axes[0].set_ylabel("storage [J]")
    axes[1].plot(e.t, e.W, label="W")
    axes[1].set_ylabel("dissipation W [W]")
    axes[1].set_yscale("symlog", linthresh=1e-6)
    axes[2].plot(e.t, e.residual, label="e = V - V(0) + $\\int W$")
    if sim:
        axes[2].plot(e.t, e.residual + e.contact_elastic - e.contact_elastic[0], "--",
                     label="e + $E_c$ - $E_c(0)$: contact losses (-) and solver error")
    axes[2].set_ylabel("energy residual [J]")
    axes[3].semilogy(e.t[1:], eq.parallel_angle_deg[1:], label="angle t1t2 / c1c2 [deg]")
    axes[3].semilogy(e.t[1:], 100 * eq.force_error_rel[1:], label="force error [%]")
    axes[3].semilogy(e.t[1:], eq.beta_residual_psi_deg[1:], label="|psi - beta_psi| [deg]")
    axes[3].semilogy(e.t[1:], eq.beta_residual_phi_deg[1:], label="|phi - beta_phi| [deg]")
    axes[3].set_ylabel("equilibrium conditions")
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    fig.suptitle(f"{result.report['scenario']} on the {result.log.station_kind} station: "
                 f"{result.report['verdict']}")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def finger_chains(plant, context, fingers):
    """Per finger, the points base, link0..link3 origins and the tip centre, in the hand frame."""
    chains = []
    for finger in fingers:
        points = [plant.GetBodyByName(name, finger).EvalPoseInWorld(context).translation()
                  for name in ("base", "link0", "link1", "link2", "link3")]
        points.append(plant.GetFrameByName("tip_center", finger).CalcPoseInWorld(context)
                      .translation())
        chains.append(np.array(points))
    return chains


def _outline_xz(model, X_HB, samples: int = 180) -> np.ndarray:
    """The object's silhouette in the hand's x-z plane: its support points in x-z directions."""
    R, p = X_HB.rotation().matrix(), X_HB.translation()
    angles = np.linspace(0, 2 * np.pi, samples, endpoint=False)
    far = [p + np.array([np.cos(a), 0.0, np.sin(a)]) for a in angles]
    return np.array([model.closest(R, p, point)[0] for point in far])[:, [0, 2]]


def plot_equilibria(logs, labels, path: str) -> None:
    """Fig. sysfp090err: the final configurations of runs overlaid, seen along the hand's y axis:
    finger links, tip circles, the object's outline and the lines t1t2 and c1c2."""
    from matplotlib.patches import Circle, Polygon

    from pinch_drake.object_model import load_object_model

    fig, ax = plt.subplots(figsize=(7, 5))
    for log, label, color in zip(logs, labels, ("tab:brown", "tab:gray", "tab:blue")):
        plant, fingers = log.plant, log.fingers
        context = plant.CreateDefaultContext()
        plant.SetPositionsAndVelocities(context, log.signals["plant_state"][:, -1])
        X_HB = plant.GetBodyByName("object").EvalPoseInWorld(context)
        model = load_object_model(log.scenario.object.shape)
        ax.add_patch(Polygon(_outline_xz(model, X_HB), closed=True, fill=False, color=color,
                             lw=1.5))
        for chain in finger_chains(plant, context, fingers):
            ax.plot(chain[:, 0], chain[:, 2], "-o", color=color, ms=3, lw=2.5, alpha=0.8)
            ax.add_patch(Circle((chain[-1, 0], chain[-1, 2]), log.scenario.controller.r,
                                fill=False, color=color, lw=1.5))
        c = log.signals["contact_points"][:, -1]
        tips = [chain[-1] for chain in finger_chains(plant, context, fingers)]
        ax.plot([tips[0][0], tips[1][0]], [tips[0][2], tips[1][2]], ":", color=color, lw=1)
        ax.plot([c[0], c[3]], [c[2], c[5]], "--", color=color, lw=1)
        ax.plot([], [], color=color, lw=2.5, label=label)
    ax.plot([], [], "k:", lw=1, label="t1t2")
    ax.plot([], [], "k--", lw=1, label="c1c2")
    ax.set_aspect("equal")
    ax.set_xlabel("x [m]")
    ax.set_ylabel("z [m]")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="lower center")
    ax.set_title("Equilibria overlaid (cf. the paper's Fig. sysfp090err)")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
