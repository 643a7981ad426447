"""Starts from other solutions: a transcribed flight (and landing) seeded by the closed-form
twin's optimum (`flight_seed`), and a lean refined from a coarser lean's (`lean_refined_x`).
Torques and forces of a seeded motion come from its inverse dynamics (`least_forces`)."""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from trajopt.ocp.transcription.contact import paw_plane_rows
from trajopt.ocp.transcription.context import NlpContext, standing_q
from trajopt.ocp.transcription.guess import (
    LANDING_SQUAT_DEG,
    RELEASE_GUESS_S,
    set_flight_knots,
    set_knots,
)
from trajopt.ocp.transcription.variables import PhaseVariables


def least_forces(ctx: NlpContext, q, v, a, force: bool) -> np.ndarray:
    """The least-squares (tau, lam[, paw forces]) of the balance at (q, v, a), in the NLP's
    scaled units (torques / limit, forces / weight): the guess's inverse dynamics."""
    f = ctx.numeric_fns
    n_f = 2 * f.n_paws
    zeros = [np.zeros(f.na), np.zeros(f.nc), np.zeros(n_f)]
    scales = [ctx.torque_limit, f.weight_n, f.weight_n]
    r0 = np.asarray(f.dynamics_residual(q, v, a, *zeros)).ravel()
    cols = []
    for block, scale in enumerate(scales[: 3 if force else 2]):
        for i in range(zeros[block].size):
            unit = [z.copy() for z in zeros]
            unit[block][i] = scale
            cols.append(np.asarray(f.dynamics_residual(q, v, a, *unit)).ravel() - r0)
    return np.linalg.lstsq(np.column_stack(cols), -r0, rcond=None)[0]


def inverse_dynamics_guess(ctx: NlpContext, ph: PhaseVariables, q, v, duration) -> None:
    """Torques, closure and paw forces of an implicit-Euler phase's guess at its knots
    1..N (the torques within the limit)."""
    f, n = ctx.numeric_fns, ph.knots
    h = duration / n
    stance = ph.force is not None
    sol = np.column_stack(
        [
            least_forces(ctx, q[:, k], v[:, k], (v[:, k] - v[:, k - 1]) / h, stance)
            for k in range(1, n + 1)
        ]
    )
    ctx.opti.set_initial(ph.tau, ctx.torque_limit * np.clip(sol[: f.na], -1.0, 1.0))
    if f.nc:
        ctx.opti.set_initial(ph.lam, f.weight_n * sol[f.na : f.na + f.nc])
    if stance:
        ctx.opti.set_initial(ph.force, f.weight_n * sol[f.na + f.nc :])


def statics_guess(ctx: NlpContext, q, expr: dict, name: str) -> None:
    """The torques and forces of the static equilibrium `name` (expr's `{name}_tau`, ...) at q
    by least squares."""
    f = ctx.numeric_fns
    zero = np.zeros(f.nv)
    sol = least_forces(ctx, q, zero, zero, True)
    ctx.opti.set_initial(expr[f"{name}_tau"], ctx.torque_limit * sol[: f.na])
    if f.nc:
        ctx.opti.set_initial(expr[f"{name}_lam"], f.weight_n * sol[f.na : f.na + f.nc])
    ctx.opti.set_initial(expr[f"{name}_force"], f.weight_n * sol[f.na + f.nc :])


def flight_seed(
    ctx: NlpContext, phases: list[PhaseVariables], expr: dict, closed, closed_form_nx: int
) -> None:
    """Initial guess from an `OcpResult` of this problem with the closed-form flight
    (`Flight()`, and no Landing): its values for all its variables, which this NLP creates
    first and in the same order (the stance, its contact and the closed-form apex; checked
    by their count, `closed_form_nx`), the transcribed flight's knots sampled from its
    interpolated closed-form flight (the legs blend to the apex posture, the body turns at
    L / I). With a Landing (an implicit-Euler flight) the flight's torques by inverse
    dynamics and the landing from the sampled touchdown (`seed_landing`, its rest statics by
    least squares); a flight that ends the jump keeps the initial guess's torques and
    forces."""
    p, opti = ctx.problem, ctx.opti
    if len(phases) < 2 or phases[1].kind != "flight":
        raise ValueError(f"{p.name}: a flight seed needs a transcribed flight (Flight(knots=N))")
    flight = phases[1]
    x_closed = np.asarray(closed.raw["x"], dtype=float).ravel()
    twin = closed.problem
    if not twin.flight.closed_form or twin.stance != p.stance or x_closed.size != closed_form_nx:
        raise ValueError(
            f"{p.name}: the flight seed must be a solution of the same problem with the "
            f"closed-form flight and the same stance ({closed_form_nx} variables), got "
            f"{twin.name} with {[type(ph).__name__ for ph in twin.phases]} and "
            f"{x_closed.size} variables"
        )
    x = np.asarray(opti.debug.value(opti.x, opti.initial())).ravel()
    x[: x_closed.size] = x_closed
    opti.set_initial(opti.x, x)
    traj, n_s = closed.trajectory, twin.stance.knots
    t0, t1 = float(traj.t[n_s]), float(traj.events["touchdown"])
    spec = flight.spec
    if spec.release_knots:  # the release's own steps, then the rest's
        t_r = float(np.clip(RELEASE_GUESS_S, *spec.release_duration_s))
        t_r = min(t_r, 0.5 * (t1 - t0))
        grid = np.concatenate([
            np.linspace(t0, t0 + t_r, spec.release_knots + 1),
            np.linspace(t0 + t_r, t1, spec.knots - spec.release_knots + 1)[1:],
        ])  # fmt: skip
    else:
        grid = np.linspace(t0, t1, flight.knots + 1)
    t, q = traj.t[n_s:], traj.q[n_s:]
    qf = np.array([[np.interp(tk, t, q[:, i]) for i in range(q.shape[1])] for tk in grid]).T
    vf = set_flight_knots(ctx, flight, grid, qf)
    if len(phases) > 2:  # a landing after the (implicit-Euler) flight
        inverse_dynamics_guess(ctx, flight, qf, vf, t1 - t0)
        q_rest = seed_landing(ctx, phases[2], qf[:, -1], vf[:, -1])
        statics_guess(ctx, q_rest, expr, "rest")


def seed_landing(
    ctx: NlpContext, landing: PhaseVariables, q_touchdown: np.ndarray, v_minus: np.ndarray
) -> np.ndarray:
    """The landing's guess from the seeded touchdown (q_touchdown, v_minus): the plastic
    impact's v+ and impulses (the impulse map solved at the guess), then the body braked
    from v+ at a constant rate with the paw where it touched down, over the time it takes
    to stop within LANDING_SQUAT_DEG (at least the shortest landing); the torques and
    forces of every knot by inverse dynamics (`least_forces`). Returns the rest knot."""
    f, opti = ctx.numeric_fns, ctx.opti
    m = np.asarray(f.mass_matrix(q_touchdown))
    jc = np.asarray(f.closure_jacobian(q_touchdown)).reshape(f.nc, f.nv)
    jp = np.asarray(f.paw_jacobian(q_touchdown))[paw_plane_rows(f.n_paws)]
    jac = np.vstack([jc, jp])
    kkt = np.block([[m, -jac.T], [jac, np.zeros((jac.shape[0],) * 2)]])
    sol = np.linalg.lstsq(kkt, np.r_[m @ v_minus, np.zeros(jac.shape[0])], rcond=None)[0]
    v_plus, impulse = sol[: f.nv], sol[f.nv :]
    opti.set_initial(landing.extras["v_plus"], v_plus)
    if f.nc:
        opti.set_initial(landing.extras["closure_impulse"], impulse[: f.nc])
    opti.set_initial(landing.extras["impulse"], impulse[f.nc :])
    front, rear = f.motor_idx[0]
    theta_td = 0.5 * (q_touchdown[rear] - q_touchdown[front])
    thetas = np.linspace(theta_td, ctx.problem.limits.squat_rad, 41)
    postures = np.column_stack([standing_q(ctx.robot, f, th) for th in thetas])
    for name in ("base_x", "base_z"):  # the paw where the seeded flight puts it down
        if name in f.base_idx:
            i = f.base_idx[name]
            postures[i, :] += q_touchdown[i] - postures[i, 0]
    iz = f.base_idx["base_z"]
    z0, vz0 = postures[iz, 0], min(v_plus[iz], -1e-3)
    squat_z = float(np.interp(-math.radians(LANDING_SQUAT_DEG), -thetas, postures[iz]))
    duration = float(np.clip(2.0 * (z0 - squat_z) / -vz0, *landing.spec.duration_s))
    # braked at a constant rate over the duration (the last chord is not zero: a guess
    # with q_N = q_N-1 would satisfy the landing's dependent rows exactly: rest v_N = 0,
    # closures and anchor at both knots)
    t = np.linspace(0.0, duration, landing.knots + 1)
    z = np.maximum(z0 + vz0 * t - 0.5 * vz0 / duration * t**2, postures[iz, -1])
    ql = np.column_stack(
        [[np.interp(zk, postures[iz, ::-1], postures[i, ::-1]) for i in range(f.nq)] for zk in z]
    )
    ql[:, 0] = q_touchdown
    vl = np.zeros_like(ql)
    vl[:, 0] = v_plus
    vl[:, 1:] = np.diff(ql, axis=1) / (duration / landing.knots)
    opti.set_initial(landing.duration, duration)
    set_knots(ctx, landing, ql, vl)
    inverse_dynamics_guess(ctx, landing, ql, vl, duration)
    return ql[:, -1]


def check_lean_refinement(fine, coarse) -> None:
    """Raises unless problem `coarse` is `fine` at another lean resolution (no design)."""
    l0, l1 = coarse.stance.lean_knots, fine.stance.lean_knots
    same_otherwise = coarse.with_(phases=(fine.stance, *coarse.phases[1:])) == fine
    if not (0 < l0 and 0 < l1 and same_otherwise and coarse.design_variables is None):
        raise ValueError(
            f"{fine.name}: a lean refinement needs a solution of the same problem (no design "
            f"variables) at another lean resolution, got lean knots {l0} -> {l1}"
        )


def lean_refined_x(fine, fine_opti: ca.Opti, coarse_opti: ca.Opti, coarse) -> np.ndarray:
    """Primal values for the NLP `fine_opti` of problem `fine` from `coarse`, an `OcpResult`
    of the same problem with fewer lean knots whose NLP is `coarse_opti`: every variable
    copied, but the stance's, whose lean columns (knots, or intervals at their midpoints) are
    interpolated onto this lean's uniform grid and whose push columns are copied. The lean's
    optimum hardly moves with its resolution, so the fine problem starts next to it (see
    `library.continuation`)."""
    cp = coarse.problem
    check_lean_refinement(fine, cp)
    l0, l1 = cp.stance.lean_knots, fine.stance.lean_knots
    old_vars = coarse_opti.advanced.symvar(coarse_opti.x)
    new_vars = fine_opti.advanced.symvar(fine_opti.x)
    values = ca.Function("values", [coarse_opti.x], old_vars)(coarse.raw["x"])
    n0 = cp.stance.knots
    lean_knots = (np.linspace(0.0, 1.0, l0 + 1), np.linspace(0.0, 1.0, l1 + 1))
    lean_cells = ((np.arange(l0) + 0.5) / l0, (np.arange(l1) + 0.5) / l1)
    parts = []
    for old, new, value in zip(old_vars, new_vars, values, strict=True):
        a = np.asarray(value, dtype=float).reshape(old.shape, order="F")
        if old.shape == new.shape:
            parts.append(a)
            continue
        if old.shape[0] != new.shape[0] or a.shape[1] not in (n0, n0 + 1):
            raise ValueError(f"{fine.name}: cannot map a {old.shape} variable onto {new.shape}")
        cols = l0 + 1 if a.shape[1] == n0 + 1 else l0  # the lean's knots or intervals
        s0, s1 = lean_knots if a.shape[1] == n0 + 1 else lean_cells
        lean = np.array([np.interp(s1, s0, row) for row in a[:, :cols]])
        parts.append(np.hstack([lean, a[:, cols:]]))
    return np.concatenate([part.ravel(order="F") for part in parts])
