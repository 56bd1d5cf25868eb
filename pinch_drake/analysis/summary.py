"""The human summary of a grasp's metrics (analysis.metrics.compute_metrics), as every command
that runs a grasp prints it."""

from __future__ import annotations


def simulation_summary(m: dict) -> str:
    """A few lines: the verdict, then each of issue #2's figures, the phases and measured-frame
    errors where the run had them, and the criteria not met."""
    verdict = "converged" if m["converged"] else "NOT converged"
    settle = "-" if m["settle_time_s"] is None else f"{m['settle_time_s']:.2f} s"
    f1, f2 = m["grasp_force_N"]
    return "\n".join([
        f"{m['scenario']}: {verdict} after {m['sim_time_s']:.2f} s simulated "
        f"({m['wall_time_s']:.1f} s wall, real-time factor {m['real_time_factor']:.2f})",
        f"  settle time            {settle}",
        f"  parallel angle t1t2/c1c2  {m['initial_parallel_angle_deg']:.2f} -> "
        f"{m['parallel_angle_deg']:.3f} deg",
        f"  grasp force (contact)  {f1:.3f} N, {f2:.3f} N (error {100 * m['force_error_rel']:.2f} %)",
        f"  joint speed max        {m['final_joint_speed_max']:.2e} rad/s",
        f"  object speed           {m['final_object_speed']['linear']:.2e} m/s, "
        f"{m['final_object_speed']['angular']:.2e} rad/s",
        f"  beta residuals         psi {m['beta_residual_deg']['psi']:.3f} deg, "
        f"phi {m['beta_residual_deg']['phi']:.3f} deg",
        f"  slip at the contacts   {m['slip_speed_m_s'][0]:.1e} m/s, {m['slip_speed_m_s'][1]:.1e} m/s",
    ] + _phase_lines(m) + _frame_error_lines(m["measured_frame_error_deg"])
      + _held_lines(m.get("tactile_held_fraction")) + (
        [f"  not met                {', '.join(m['failed_criteria'])}"]
        if m["failed_criteria"] else []))


def _phase_lines(m: dict) -> list[str]:
    if "final_phase" not in m:
        return []
    if m["phase_switch_time_s"] is None:
        return [f"  phases                 never switched to grasping (final: {m['final_phase']})"]
    c1, c2 = m["contact_detected_s"]
    return [f"  phases                 contact at {c1:.3f} s, {c2:.3f} s; grasping from "
            f"{m['phase_switch_time_s']:.3f} s; {m['contact_losses']} re-closings; "
            f"final: {m['final_phase']}"]


def _frame_error_lines(errors) -> list[str]:
    if errors is None:
        return []
    return [f"  measured frames off    {errors[0]['final']:.2f} deg, {errors[1]['final']:.2f} deg "
            f"at the end (max {errors[0]['max']:.2f}, {errors[1]['max']:.2f}; mean "
            f"{errors[0]['mean']:.2f}, {errors[1]['mean']:.2f})"]


HELD_WARNING = 0.05  # issue 13: more than this and the verdict says nothing about the estimate


def _held_lines(held) -> list[str]:
    if held is None:
        return []
    line = (f"  tactile estimate held  {100 * held[0]:.1f} %, {100 * held[1]:.1f} % of the "
            f"run (no contact, out of range or bad frame)")
    if max(held) > HELD_WARNING:
        line += (f"; WARNING: over {100 * HELD_WARNING:.0f} %, the controller ran on held "
                 f"poses, not tactile estimates")
    return [line]
