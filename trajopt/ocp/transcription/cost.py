"""The NLP's cost: the goal of the problem's objective and the regularising terms, each a
function of the phases (`electrical_energy`, `torque_smoothing`, `after_liftoff_effort`),
summed by `objective`.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.ocp.transcription.context import NlpContext
from trajopt.ocp.transcription.variables import PhaseVariables

POSITIVE_WORK_SMOOTHING_W = 1.0  # softplus width of the positive mechanical power (energy goal)
COPPER_FACTOR = 1.5  # 3-phase PMSM, amplitude-invariant dq currents: P_cu = 1.5 R I_q^2


def electrical_energy(ctx: NlpContext, phases: list[PhaseVariables]):
    """The motors' copper losses plus their positive mechanical work (a softplus of the
    power), integrated over the phases (J)."""
    total = 0
    for ph in phases:
        if ph.extras.get("scheme") == "rattle":  # knot values, trapezoidal weights
            w = ph.v
            weights = np.ones(ph.knots + 1)
            weights[[0, -1]] = 0.5
        else:  # implicit Euler: interval values at the interval's end knot
            w = ph.v[:, 1:]
            weights = np.ones(ph.knots)
        for i, act in enumerate(ctx.fns.actuators):
            tau = ph.tau[i, :]
            current = tau / act.torque_constant_nm_per_a
            copper = COPPER_FACTOR * act.phase_resistance_ohm * current**2
            power = tau * w[act.idx_v, :]
            eps = POSITIVE_WORK_SMOOTHING_W
            positive = eps * ca.log1p(ca.exp(power / eps))
            if "steps" in ph.extras:  # a lean: two steps
                total = total + ca.sum2(ph.knot_weights * (copper + positive))
            else:
                total = total + ph.step * ca.sum2(ca.DM(weights).T * (copper + positive))
    return total


def torque_smoothing(ctx: NlpContext, phases: list[PhaseVariables]):
    """The torques' squared changes knot to knot (in torque limits) per knot of the phases,
    times `JumpProblem.regularisation`."""
    reg = 0
    for ph in phases:
        du = ph.tau[:, 1:] - ph.tau[:, :-1]
        reg = reg + ca.sumsqr(du) / (ctx.torque_limit**2)
    return ctx.problem.regularisation * reg / max(1, sum(ph.knots for ph in phases))


def after_liftoff_effort(ctx: NlpContext, phases: list[PhaseVariables]):
    """The squared torques (in torque limits) integrated over the phases after the stance.
    After lift-off the torques do not change the apex: with `JumpProblem.landing_effort_weight`
    this small cost makes the flight and landing motion unique instead of a flat valley."""
    return sum(ph.step * ca.sumsqr(ph.tau) / ctx.torque_limit**2 for ph in phases[1:])


def goal(ctx: NlpContext, expr: dict):
    """The problem's objective from the NLP's named expressions (energy: with its target as a
    constraint)."""
    p = ctx.problem
    if p.objective == "body-apex":
        return -expr["apex_body_height"]
    if p.objective == "paw-clearance":
        return -expr["paw_clearance"]
    if p.objective == "distance":
        return -expr["distance"]
    # energy, reaching a target
    if p.target_height_m is not None:
        ctx.opti.subject_to(expr["apex_body_height"] >= p.target_height_m)
    else:
        ctx.opti.subject_to(expr["distance"] >= p.target_distance_m)
    return expr["electrical_energy"] / 100.0


def objective(ctx: NlpContext, phases: list[PhaseVariables], expr: dict) -> None:
    """Minimise the goal plus the regularisation; records electrical_energy, regularisation and
    goal in `expr`."""
    p = ctx.problem
    expr["electrical_energy"] = electrical_energy(ctx, phases)
    expr["regularisation"] = torque_smoothing(ctx, phases)
    if p.landing_effort_weight > 0.0 and len(phases) > 1:
        effort = after_liftoff_effort(ctx, phases)
        expr["regularisation"] = expr["regularisation"] + p.landing_effort_weight * effort
    expr["goal"] = goal(ctx, expr)
    ctx.opti.minimize(expr["goal"] + expr["regularisation"])
