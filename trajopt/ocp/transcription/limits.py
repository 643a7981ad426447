"""The robot's limits at the knots: joint ranges and the 5-bar's posture bounds, and the
motors' torque and torque-speed envelope.

The torque-speed envelope is two linear half-planes per motor: tau <= k (w0 - w),
-tau <= k (w0 + w), k = peak / (w0 - w1), plus |tau| <= limit.
"""

from __future__ import annotations

import math

from trajopt.ocp.transcription.context import NlpContext


def posture_limits(ctx: NlpContext, q) -> None:
    """Joint ranges, thigh openings within [min_opening, squat], knee singularity margin, at
    every column of q."""
    lim, f = ctx.problem.limits, ctx.fns
    for jl in ctx.robot.joint_limits.values():
        if jl.name.startswith("base_"):
            continue
        ctx.bounds(jl.lower, q[jl.idx_q, :], jl.upper)
    for (i_front, i_rear), (k_front, k_rear) in zip(f.motor_idx, f.knee_idx, strict=True):
        ctx.bounds(lim.min_opening_rad, -q[i_front, :], lim.squat_rad)
        ctx.bounds(lim.min_opening_rad, q[i_rear, :], lim.squat_rad)
        m = lim.knee_margin_rad
        ctx.bounds(m, q[k_front, :], math.pi - m)
        ctx.bounds(-(math.pi - m), q[k_rear, :], -m)


def torque_limits(ctx: NlpContext, tau, v) -> None:
    """|tau| <= limit and (with `JumpLimits.torque_speed`) the motors' torque-speed envelope
    at the joint velocities v (one column per column of tau)."""
    lim = ctx.problem.limits
    ctx.bounds(-ctx.torque_limit, tau, ctx.torque_limit)
    if not lim.torque_speed:
        return
    for i, act in enumerate(ctx.fns.actuators):
        w = v[act.idx_v, :]
        w0, w1 = act.no_load_speed_rad_s, act.full_torque_speed_rad_s
        k = act.peak_torque_nm / (w0 - w1)
        ctx.opti.subject_to(tau[i, :] <= k * (w0 - w))
        ctx.opti.subject_to(-tau[i, :] <= k * (w0 + w))
