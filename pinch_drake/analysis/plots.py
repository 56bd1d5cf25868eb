"""Figures of the paper, drawn from logged runs."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

from pinch_drake.analysis.equilibrium import EquilibriumSeries  # noqa: E402
from pinch_drake.hand import NUM_JOINTS  # noqa: E402
from pinch_drake.simulation import SimulationLog  # noqa: E402


def plot_time_responses(log: SimulationLog, eq: EquilibriumSeries, path: str) -> None:
    """Fig. qdot: finger joint velocities, object velocities and grasp force against f_d."""
    t = log.t
    fig, axes = plt.subplots(4, 1, figsize=(7, 9), sharex=True)
    v = log.signals["finger_state"][NUM_JOINTS:]
    for k in range(NUM_JOINTS):
        axes[0].plot(t, v[k], lw=1, label=f"$\\dot q_{{{k // 4 + 1}{k % 4 + 1}}}$",
                     ls="-" if k < 4 else "--")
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
                     label="e + $E_c$ - $E_c(0)$ = -(contact losses)")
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
