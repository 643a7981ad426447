"""Landing: a plastic impulse map at touchdown, then a rigid stance that ends at rest.

At touchdown the closures stay active: M (v+ - v-) = J_c^T Lam + J_paw^T Pi, J_c v+ = 0,
J_paw v+ = 0, Pi_z >= 0, |Pi_x| <= mu Pi_z; then an implicit-Euler stance that ends at rest
(v = 0, statically held within the torque limits). At rest q_N = q_N-1, so the closures, paw
anchor and posture limits of knot N would repeat knot N-1's: dependent rows at every feasible
point (multipliers of 1e15, MUMPS reallocating, false points of infeasibility), left out.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from trajopt.ocp.phases import Landing
from trajopt.ocp.transcription.contact import (
    Statics,
    contact_cone,
    paw_anchor,
    paw_plane_jacobian,
    static_equilibrium,
)
from trajopt.ocp.transcription.context import NlpContext
from trajopt.ocp.transcription.schemes import implicit_euler_dynamics
from trajopt.ocp.transcription.variables import PhaseVariables, implicit_euler_variables


@dataclass
class Impact:
    """The velocity after a plastic impact and its closure and paw impulses."""

    v_plus: ca.MX
    closure_impulse: ca.MX
    impulse: ca.MX  # 2 n_paws (x, z per paw)


def plastic_impact(ctx: NlpContext, q_td, v_minus) -> Impact:
    """The impulse map at touchdown q_td from v_minus: the paws stop on the ground with the
    closures active, the paw impulses in the friction cone."""
    f, opti = ctx.fns, ctx.opti
    v_plus = opti.variable(f.nv)
    impulse_c = f.weight_n * 0.1 * opti.variable(f.nc)
    impulse_p = f.weight_n * 0.1 * opti.variable(2 * f.n_paws)
    jp_xz = paw_plane_jacobian(f, q_td)
    jc = f.closure_jacobian(q_td)
    opti.subject_to(
        ca.mtimes(f.mass_matrix(q_td), v_plus - v_minus)
        - ca.mtimes(jc.T, impulse_c)
        - ca.mtimes(jp_xz.T, impulse_p)
        == 0
    )
    if f.nc:
        opti.subject_to(ca.mtimes(jc, v_plus) == 0)
    opti.subject_to(ca.mtimes(jp_xz, v_plus) == 0)
    contact_cone(ctx, ca.reshape(impulse_p, -1, 1))
    return Impact(v_plus, impulse_c, impulse_p)


def landing_phase(
    ctx: NlpContext, spec: Landing, flight: PhaseVariables
) -> tuple[PhaseVariables, Statics]:
    """The impact at the flight's last knot and the landing stance from it to rest (its paws
    where they touched down). Returns the landing and its rest statics."""
    q_td, v_minus = flight.q[:, -1], flight.v[:, -1]
    impact = plastic_impact(ctx, q_td, v_minus)
    landing = implicit_euler_variables(ctx, spec, "landing", q_td, impact.v_plus)
    anchor = ctx.fns.paw_position(q_td)[0::3]
    landing.extras.update(
        anchor_x=anchor,
        v_plus=impact.v_plus,
        impulse=impact.impulse,
        closure_impulse=impact.closure_impulse,
    )
    implicit_euler_dynamics(ctx, landing, at_rest=True)
    # knot 0 is the touchdown itself; the rest knot N is N-1 (v_N = 0)
    paw_anchor(ctx, landing.q[:, 1:-1], anchor)
    contact_cone(ctx, landing.force)
    ctx.opti.subject_to(landing.v[:, -1] == 0)
    return landing, static_equilibrium(ctx, landing.q[:, -1])
