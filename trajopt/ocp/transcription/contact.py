"""Rigid paw contact: the friction cone, paws held at their anchors, static equilibria, and the
rigid stance's contact rows (`rigid_stance`; the compliant paw's are in `compliant`).

Each paw carries a planar force (f_x, f_z) in the world frame, the rows x and z of its
position and Jacobian (`paw_plane_rows`).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from trajopt.ocp.robot_functions import RobotFunctions
from trajopt.ocp.transcription.context import NlpContext
from trajopt.ocp.transcription.variables import PhaseVariables


def paw_plane_rows(n_paws: int) -> list[int]:
    """Rows (x, z) of every paw in the stacked paw positions and Jacobians (3 per paw)."""
    return [r for i in range(n_paws) for r in (3 * i, 3 * i + 2)]


def paw_plane_jacobian(fns: RobotFunctions, q):
    """The paws' (x, z) rows of the paw Jacobian at q: the map of the planar paw forces."""
    jp = fns.paw_jacobian(q)
    return ca.vertcat(*[jp[r, :] for r in paw_plane_rows(fns.n_paws)])


def contact_cone(ctx: NlpContext, force) -> None:
    """f_z >= 0 and |f_x| <= mu_used f_z, mu_used = friction_use * friction_coefficient:
    a margin, so the compliant paw of the simulator does not slip where the rigid contact
    of the OCP would sit on the cone's edge. `force`: 2 n_paws rows (f_x, f_z per paw)."""
    lim = ctx.problem.limits
    mu = lim.friction_coefficient * lim.friction_use
    fx, fz = force[0::2, :], force[1::2, :]
    ctx.opti.subject_to(fz >= 0)
    ctx.opti.subject_to(fx <= mu * fz)
    ctx.opti.subject_to(-fx <= mu * fz)


def paw_anchor(ctx: NlpContext, q, anchor_x) -> None:
    """Paws fixed on the ground (sphere resting on z = 0) at x = anchor_x, at every knot of q."""
    f = ctx.fns
    paws = f.paw_position.map(q.shape[1])(q)
    for i in range(f.n_paws):
        ctx.opti.subject_to(paws[3 * i + 2, :] == f.paw_radius_m)
        ctx.opti.subject_to(paws[3 * i, :] == anchor_x[i])


def min_normal_force_n(ctx: NlpContext) -> float:
    """Each paw's least normal force before lift-off (`JumpLimits.min_normal_force_fraction`
    of its share of the weight)."""
    f = ctx.fns
    return ctx.problem.limits.min_normal_force_fraction * f.weight_n / f.n_paws


@dataclass
class Statics:
    """The torques, closure forces and paw forces of a static equilibrium."""

    tau: ca.MX
    lam: ca.MX
    force: ca.MX

    def named(self, name: str) -> dict:
        """The NLP's named expressions of this equilibrium: {name}_tau, _lam, _force."""
        return {f"{name}_tau": self.tau, f"{name}_lam": self.lam, f"{name}_force": self.force}


def static_equilibrium(ctx: NlpContext, q) -> Statics:
    """Static equilibrium at q (v = a = 0) with torques within the limit and the paw forces in
    the friction cone: its new variables."""
    f, opti = ctx.fns, ctx.opti
    tau = ctx.torque_limit * opti.variable(f.na)
    lam = f.weight_n * opti.variable(f.nc)
    force = f.weight_n * opti.variable(2 * f.n_paws)
    zero = ca.DM.zeros(f.nv)
    res = f.dynamics_residual(q, zero, zero, tau, lam, force)
    opti.subject_to(res / f.weight_n == 0)
    ctx.bounds(-ctx.torque_limit, tau, ctx.torque_limit)
    contact_cone(ctx, force)
    return Statics(tau, lam, force)


def rigid_stance(ctx: NlpContext, stance: PhaseVariables, anchor) -> Statics:
    """The rigid paw of a stance: at its anchor on the ground at every knot, forces in the cone
    with the margin `min_normal_force_n` until lift-off, where the normal force is zero; the
    start a static equilibrium (implicit Euler: also at rest, which RATTLE is by construction).
    Returns the initial statics."""
    opti = ctx.opti
    paw_anchor(ctx, stance.q, anchor)
    contact_cone(ctx, stance.force)
    opti.subject_to(stance.force[1::2, :-1] >= min_normal_force_n(ctx))
    if stance.extras.get("scheme") != "rattle":
        opti.subject_to(stance.v[:, 0] == 0)
    statics = static_equilibrium(ctx, stance.q[:, 0])
    opti.subject_to(stance.force[1::2, -1] == 0)  # lift-off: the normal force reached zero
    return statics
