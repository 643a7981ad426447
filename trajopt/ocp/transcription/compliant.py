"""The compliant stance paw (`paw_contact="compliant"`, the default): the simulator's.

The paw is `trajopt.sim.contact`'s, parameters from the problem's `LossModel.contact` (the
single source). Per paw a penetration delta_k >= 0 at every knot where the stance forces act,
with paw_z(q_k) = r - delta_k; the normal force is the Hunt-Crossley law
f_z = k delta (1 + alpha d(delta)/dt) and the tangential force the elasto-plastic law in its
stick regime, f_x = -k_t (paw_x - anchor) - c_t d(paw_x)/dt, kept inside the friction cone (so
the simulator's paw does not slip either); the rates are the paw velocities J_paw(q_k) v_k at
the scheme's knot velocities (RATTLE: the mean of the adjacent chords). The anchor is the paw's
position at the start (where the simulator anchors its stick spring). Lift-off is the last
knot, where the clipped law's normal force is zero (no penetration left, or the paw rising
faster than 1 / alpha); before it the normal force keeps the stance's margin (a zero-force paw
on the ground would be a hop). The RATTLE end step then projects onto the closures only (the
paw is no constraint). The initial state is a static equilibrium on the compressed paw
(delta_0 = f_z / k, zero tangential deflection). The step h = T / N must resolve the paw's
contact mode (omega h <= CONTACT_MODE_RESOLUTION, omega from the paw's apparent mass), which
bounds the stance to T <= N h_max. The paw's contact work enters the energy audit.

Lean (`Stance.lean_knots` > 0, forward jumps): on the lean's long steps the paw contact mode
is not resolved, so the lean does not model it: the compliant paw is held where it stands at
the start (compressed by the weight; lean knots 1..L, the junction knot too, whose force acts
over half a lean step) with its force within `Stance.lean_load_fraction` of the weight of the
standing force. The simulator's paw under such a slowly varying load is at most that share of
the static compression (0.5 x 1.5 mm on Mars) from the held one; `residuals` reports the lean's
offset from the compliant law. The push knots obey the compliant law and its step bound.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from trajopt.model.convention import NOMINAL_THETA
from trajopt.ocp.transcription.contact import (
    Statics,
    contact_cone,
    min_normal_force_n,
    paw_plane_rows,
    static_equilibrium,
)
from trajopt.ocp.transcription.context import NlpContext, standing_q
from trajopt.ocp.transcription.variables import PhaseVariables

# Compliant paw: the stance step h resolves the fastest paw-contact mode, omega h <= this.
# Stormer-Verlet is stable for omega h < 2 and shifts the mode's frequency by 1 % at 0.5 and
# 4.7 % at 1; an unresolved contact mode aliases (knot-to-knot alternating forces) and lets the
# optimiser gain from the discretisation: at omega h <= 1 a 40-knot Mars jump found a short
# countermovement "worth" some apex that an 80-knot grid does not have (and the simulator not).
CONTACT_MODE_RESOLUTION = 0.5


def static_penetration_m(ctx: NlpContext) -> float:
    """Compression of each paw under the robot's weight shared by its paws (m)."""
    return ctx.fns.weight_n / (ctx.fns.n_paws * ctx.paw.stiffness_n_per_m)


def compliant_paw_law(ctx: NlpContext) -> ca.Function:
    """(q, v, delta, anchor) -> (gap, force): the paw height residual paw_z - (r - delta)
    and the simulator's contact force (f_x, f_z) per paw before its clip at f_z = 0, in
    the NLP's scaling (gap in units of the static compression, force in weights). With
    co-design the design vector is a last input."""
    f, c = ctx.fns, ctx.paw
    design = [] if ctx.design is None else [ca.SX.sym("d", ctx.design.numel())]
    if design:
        f = f.at(design[0])
    q, v = ca.SX.sym("q", f.nq), ca.SX.sym("v", f.nv)
    delta, anchor = ca.SX.sym("delta", f.n_paws), ca.SX.sym("anchor", f.n_paws)
    pos, vel = f.paw_position(q), ca.mtimes(f.paw_jacobian(q), v)
    gap, force = [], []
    for i in range(f.n_paws):
        x, z, vx, vz = pos[3 * i], pos[3 * i + 2], vel[3 * i], vel[3 * i + 2]
        gap.append((z - (f.paw_radius_m - delta[i])) / static_penetration_m(ctx))
        fz = c.stiffness_n_per_m * delta[i] * (1.0 + c.hunt_crossley_s_per_m * (-vz))
        fx = -c.tangential_stiffness_n_per_m * (x - anchor[i])
        force += [fx - c.tangential_damping_ns_per_m * vx, fz]
    return ca.Function(
        "compliant_paw",
        [q, v, delta, anchor, *design],
        [ca.vertcat(*gap), ca.vertcat(*force) / f.weight_n],
    )


def compliant_paw(ctx: NlpContext, ph: PhaseVariables, anchor) -> None:
    """The simulator's compliant paw at every knot where the stance forces act (RATTLE:
    0..N, implicit Euler: 1..N); the paw starts at its anchor. Lift-off at the last knot:
    the clipped law's force is zero (no penetration left, or the paw rising faster than
    1 / alpha, where the simulator's Hunt-Crossley force lets go), and so is the friction
    (bounded by mu f_z); before it, the unclipped law holds with f_z >= 0 (a zero force
    earlier would be the lift-off). A lean holds the paw instead (module docstring)."""
    f, opti, spec = ctx.fns, ctx.opti, ph.spec
    k0 = 0 if ph.extras.get("scheme") == "rattle" else 1
    lean = spec.lean_knots
    # a lean holds the paw at knots 1..lean (the last lean knot too: its force acts over
    # half a lean step, a law-driven force there would be an impulse the push lacks)
    knots = [0, *range(lean + 1, ph.knots + 1)] if lean else list(range(k0, ph.knots + 1))
    m = len(knots)
    q, v, stance_force = ph.q[:, knots], ph.v[:, knots], ph.force[:, knots]
    scale = static_penetration_m(ctx)
    delta = scale * opti.variable(f.n_paws, m)
    opti.subject_to(ca.vec(delta) >= 0)
    design = [] if ctx.design is None else [ca.repmat(ctx.design, 1, m)]
    law = compliant_paw_law(ctx).map(m)
    gap, force = law(q, v, delta, ca.repmat(anchor, 1, m), *design)
    opti.subject_to(ca.vec(gap) == 0)
    opti.subject_to(ca.vec(stance_force[:, :-1] / f.weight_n - force[:, :-1]) == 0)
    opti.subject_to(stance_force[:, -1] == 0)
    opti.subject_to(force[1::2, -1] <= 0)
    opti.subject_to(f.paw_position(ph.q[:, 0])[0::3] == anchor)
    if lean:  # lean knots 1..lean: the paw held where it stands at the start, under a
        # load near the standing one (Stance.lean_load_fraction)
        paws = f.paw_position.map(lean)(ph.q[:, 1 : lean + 1])
        start = f.paw_position(ph.q[:, 0])
        for r in paw_plane_rows(f.n_paws):
            opti.subject_to((paws[r, :] - start[r]) / scale == 0)
        band = spec.lean_load_fraction / f.n_paws
        load = (ph.force[:, 1 : lean + 1] - ca.repmat(ph.force[:, 0], 1, lean)) / f.weight_n
        ctx.bounds(-band, load, band)
    ph.extras["penetration"] = delta
    ph.extras["paw_law_knots"] = knots
    contact_step_limit(ctx, ph)


def contact_mode_rad_s(ctx: NlpContext, n_postures: int = 6) -> float:
    """Fastest natural frequency of the robot on its compliant paws (rad/s): the paw's
    apparent mass (closures active, motors free) against the contact stiffnesses
    diag(k_t, k) per paw, over postures from the nominal one to the squat limit (with
    co-design: of the initial design)."""
    f, c = ctx.numeric_fns, ctx.paw
    stiff = np.diag([c.tangential_stiffness_n_per_m, c.stiffness_n_per_m] * f.n_paws)
    rows = paw_plane_rows(f.n_paws)
    fastest = 0.0
    for theta in np.linspace(NOMINAL_THETA, ctx.problem.limits.squat_rad, n_postures):
        q = standing_q(ctx.robot, f, theta)
        m_inv = np.linalg.inv(np.asarray(f.mass_matrix(q)))
        jc = np.asarray(f.closure_jacobian(q))
        jp = np.asarray(f.paw_jacobian(q))[rows]
        if jc.size:  # M^-1 projected onto the closures' tangent space
            m_inv = m_inv - m_inv @ jc.T @ np.linalg.solve(jc @ m_inv @ jc.T, jc @ m_inv)
        mobility = jp @ m_inv @ jp.T  # inverse apparent mass at the paws
        omega2 = np.linalg.eigvals(mobility @ stiff).real.max()
        fastest = max(fastest, math.sqrt(omega2))
    return fastest


def contact_step_limit(ctx: NlpContext, ph: PhaseVariables) -> None:
    """h <= CONTACT_MODE_RESOLUTION / omega: the stance step resolves the paw's contact
    mode (an under-resolved stiff contact aliases: see CONTACT_MODE_RESOLUTION)."""
    spec = ph.spec
    h_max = CONTACT_MODE_RESOLUTION / contact_mode_rad_s(ctx)
    t_max = spec.push_knots * h_max
    lean_max = spec.lean_duration_s[1] if spec.lean_knots else 0.0
    lo = spec.duration_s[0] - lean_max
    if lo > t_max:
        what = "push knots" if spec.lean_knots else "knots"
        raise ValueError(
            f"{ph.name}: {what}={spec.push_knots} cannot resolve the compliant paw (step <= "
            f"{h_max * 1e3:.2f} ms) over the shortest push {lo} s: use {what} >= "
            f"{math.ceil(lo / h_max)}"
        )
    ctx.opti.subject_to(ph.extras.get("push_duration", ph.duration) <= t_max)
    ph.extras["max_step_s"] = h_max


def compliant_initial_state(ctx: NlpContext, q0, initial_force):
    """The static equilibrium's forces are the compliant paw's at rest: f_z = k delta_0
    with delta_0 = r - paw_z(q_0) >= 0, f_x = 0 (the paw at its anchor). With a base free
    in x the statics already balance the paws' f_x to zero: one paw's f_x = 0 would repeat
    that row (linearly dependent constraints; their multipliers grew to 1e13 and IPOPT
    regularised every iteration), so the last paw's is left to the statics. Returns the
    initial penetrations delta_0."""
    f, c = ctx.fns, ctx.paw
    delta0 = f.paw_radius_m - f.paw_position(q0)[2::3]
    ctx.opti.subject_to(delta0 / static_penetration_m(ctx) >= 0)
    ctx.opti.subject_to((initial_force[1::2] - c.stiffness_n_per_m * delta0) / f.weight_n == 0)
    tangential = initial_force[0::2]
    if "base_x" in f.base_idx:
        tangential = tangential[: f.n_paws - 1]
    if tangential.numel():
        ctx.opti.subject_to(tangential / f.weight_n == 0)
    return delta0


def compliant_stance(ctx: NlpContext, stance: PhaseVariables, anchor) -> tuple[Statics, ca.MX]:
    """The compliant paw of a stance: forces in the cone with the margin `min_normal_force_n`
    until lift-off, the paw law (`compliant_paw`), the start a static equilibrium on the
    compressed paw. Returns the initial statics and penetrations."""
    contact_cone(ctx, stance.force)
    statics = static_equilibrium(ctx, stance.q[:, 0])
    ctx.opti.subject_to(stance.force[1::2, :-1] >= min_normal_force_n(ctx))
    compliant_paw(ctx, stance, anchor)
    return statics, compliant_initial_state(ctx, stance.q[:, 0], statics.force)
