"""The two integration schemes of a phase's dynamics: RATTLE and implicit Euler.

Both evaluate the constrained dynamics only where the closures and contacts hold (an explicit
step with the position constraints at k+1 lets the constraint forces do work, and the optimiser
turns that work into a fake jump far higher than the motors can make). Knots q_k satisfy phi(q_k) = 0 (closures, position level); the contact rows are
the contact's (`contact`, `compliant`).

RATTLE (default for the stance, `scheme="rattle"`): chord velocities u_k = (q_k+1 - q_k) / h;
at every interior knot the Stormer-Verlet (SHAKE) balance

    rnea(q_k, (u_k-1 + u_k) / 2, (u_k - u_k-1) / h) = S^T tau_k + J_c(q_k)^T lam_k
                                                     + J_paw(q_k)^T f_k + tau_spring + tau_loss,

and RATTLE half steps at both ends: from rest at q_0, and to the take-off velocity v_N with
J_c(q_N) v_N = 0, J_paw(q_N) v_N = 0 (the projection whose multipliers are the knot-N
forces). The constraint forces act at a knot between two chords of the constraint manifold,
so their work is O(h^3) per step; the scheme is second order and conserves energy to O(h^2)
instead of damping it: the energy residue (motor work - losses - energy gained) is a small
share of the motor work, and a near-rigid-contact simulation reproduces the apex
(tests/test_ocp_vertical.py bounds both; every result reports its residue). With two grids (a lean, a release) the steps vary: q_k+1 = q_k + h_k u_k and the
knot balance takes acc = (u_k - u_k-1) / ((h_k-1 + h_k) / 2) (the variational integrator of
the two grids; the same scheme where they are equal).

Implicit Euler (`scheme="implicit-euler"`, and always for the flight and landing of a
jump-and-land, whose impulse map takes the knot velocity before it):

    q_k+1 = q_k + h v_k+1,  rnea(q_k+1, v_k+1, (v_k+1 - v_k) / h) = forces at q_k+1.

q_k and q_k+1 both satisfy phi = 0, so J_c(q_k+1) v_k+1 = O(h |v|^2): the constraint work
vanishes with h and the scheme's own error is dissipative (a few % of the motor work and a
lower apex than RATTLE's; tests/test_ocp_vertical.py bounds it), so the optimiser cannot gain
energy from the discretisation.

Both impose the closures at position level only: the velocity level then holds to O(h) (and
exactly at RATTLE's take-off); imposing both at every knot would over-determine the system
without a projection term.
"""

from __future__ import annotations

import casadi as ca

from trajopt.ocp.transcription.contact import paw_plane_jacobian
from trajopt.ocp.transcription.context import NlpContext
from trajopt.ocp.transcription.flight import flight_momentum, leg_velocity_steps
from trajopt.ocp.transcription.limits import posture_limits, torque_limits
from trajopt.ocp.transcription.variables import PhaseVariables


def rattle_dynamics(ctx: NlpContext, ph: PhaseVariables) -> None:
    """Stormer-Verlet/SHAKE at the interior knots, RATTLE half steps at both ends.

    Interior knot k: rnea(q_k, (u_k-1 + u_k)/2, (u_k - u_k-1)/h) = forces at q_k, with
    q_k+1 = q_k + h u_k and phi(q_k) = 0: the constraint forces act at the knot between
    two chords of the constraint manifold, their work is O(h^3) per step (second order,
    not dissipative). A lean's variable steps: h is (h_k-1 + h_k)/2 and the knot velocity
    Verlet's u_k-1 + (h_k-1 / 2) a_k, the chords weighted h_k : h_k-1 (their plain mean
    would be off at the knees where the lean's long step meets the push's short one).
    Start: half step from rest, u_0 = (h/2) a(q_0) (a flight: from the take-off
    velocity, u_0 = v_0 + (h/2) a(q_0)); end: half step to the take-off (touchdown)
    velocity v_end with J_c(q_N) v_end = 0 and, for a rigid stance, J_paw(q_N) v_end = 0
    (the RATTLE projection; the knot-N forces are its multipliers). A flight's base rows
    are its momentum's, conserved exactly (`flight.flight_momentum`).
    """
    f, opti = ctx.fns, ctx.opti
    n = ph.knots
    stance = ph.kind == "stance"
    q, u, v_end = ph.q, ph.extras["chords"], ph.extras["v_end"]
    if "steps" in ph.extras:  # a lean: variable steps, knot balance over (h_k-1 + h_k) / 2
        h = ph.steps
        h_first, h_last = h[0], h[-1]
        h_knot = ca.repmat(0.5 * (h[:-1] + h[1:]), f.nv, 1)
        opti.subject_to(q[:, 1:] == q[:, :-1] + ca.repmat(h, f.nq, 1) * u)
    else:
        h = h_first = h_last = h_knot = ph.step
        opti.subject_to(q[:, 1:] == q[:, :-1] + h * u)
    v0 = ca.DM.zeros(f.nv, 1) if stance else ph.v[:, 0]
    force = ph.force if stance else ca.DM.zeros(2 * f.n_paws, n + 1)  # a flight: no paw
    res0 = f.dynamics_residual(
        q[:, 0], v0, (u[:, 0] - v0) / (0.5 * h_first), ph.tau[:, 0], ph.lam[:, 0], force[:, 0]
    )
    v_mid = ph.v[:, 1:-1]  # Verlet's knot velocities (on a uniform grid the chords' mean)
    acc = (u[:, 1:] - u[:, :-1]) / h_knot
    res = f.dynamics_residual.map(n - 1)(
        q[:, 1:-1], v_mid, acc, ph.tau[:, 1:-1], ph.lam[:, 1:-1], force[:, 1:-1]
    )
    res_n = f.dynamics_residual(
        q[:, -1],
        v_end,
        (v_end - u[:, -1]) / (0.5 * h_last),
        ph.tau[:, -1],
        ph.lam[:, -1],
        force[:, -1],
    )
    if not stance:  # a flight: the base's rows are the momentum's, kept exactly
        legs = [i for i in range(f.nv) if i not in f.base_idx.values()]
        res0, res, res_n = res0[legs], res[legs, :], res_n[legs]
        flight_momentum(ctx, ph)
        leg_velocity_steps(ctx, ph, legs)
    opti.subject_to(ca.vertcat(res0, ca.vec(res), res_n) / f.weight_n == 0)
    lean = ph.spec.lean_knots if stance else 0
    if lean:  # the lean is slow: its steps resolve its motion (Stance.lean_max_accel)
        a_max = ph.spec.lean_max_accel
        ctx.bounds(-1.0, ca.horzcat(u[:, 0] / (0.5 * h_first), acc[:, :lean]) / a_max, 1.0)
    if stance and ctx.paw is None:  # rigid paw: a constraint of the projection too
        opti.subject_to(ca.mtimes(paw_plane_jacobian(f, q[:, -1]), v_end) == 0)
    k0 = ph.extras["first_new_knot"]  # a shared first knot is the previous phase's
    if f.nc:
        opti.subject_to(ca.vec(f.closure.map(n + 1 - k0)(q[:, k0:])) == 0)
        opti.subject_to(ca.mtimes(f.closure_jacobian(q[:, -1]), v_end) == 0)
    posture_limits(ctx, q[:, k0:])
    torque_limits(ctx, ph.tau, ph.v)


def implicit_euler_dynamics(ctx: NlpContext, ph: PhaseVariables, at_rest: bool = False) -> None:
    """Implicit Euler. `at_rest`: the phase ends at rest (v_N = 0, imposed by the caller),
    so q_N = q_N-1 and the position-level rows at knot N (closures, limits) repeat knot
    N-1's: they are left out (dependent rows, exactly so at every feasible point)."""
    f = ctx.fns
    n, h = ph.knots, ph.step
    q, v = ph.q, ph.v
    ctx.opti.subject_to(q[:, 1:] == q[:, :-1] + h * v[:, 1:])
    force = ph.force if ph.force is not None else ca.MX.zeros(2 * f.n_paws, n)
    acc = (v[:, 1:] - v[:, :-1]) / h
    res = f.dynamics_residual.map(n)(q[:, 1:], v[:, 1:], acc, ph.tau, ph.lam, force)
    ctx.opti.subject_to(ca.vec(res) / f.weight_n == 0)
    k0 = ph.extras["first_new_knot"]
    k1 = n if at_rest else n + 1  # knots k0 .. k1 - 1 carry the position-level rows
    if f.nc:
        ctx.opti.subject_to(ca.vec(f.closure.map(k1 - k0)(q[:, k0:k1])) == 0)
    posture_limits(ctx, q[:, k0:k1])
    torque_limits(ctx, ph.tau, v[:, 1:])
