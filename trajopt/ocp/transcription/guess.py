"""The closed-form initial guess of the NLP, phase by phase, and the setters of a phase's
initial knots and durations (which the seeds use too)."""

from __future__ import annotations

import math

import numpy as np

from trajopt.model.convention import NOMINAL_THETA
from trajopt.ocp.transcription.compliant import static_penetration_m
from trajopt.ocp.transcription.context import NlpContext, standing_q
from trajopt.ocp.transcription.variables import PhaseVariables

LEAN_GUESS_S, PUSH_GUESS_S = 0.5, 0.1  # initial guess of a stance with a lean
RELEASE_GUESS_S = 0.1  # initial guess of a transcribed flight's release (Flight.release_knots)
LANDING_SQUAT_DEG = 60.0  # the landing guess squats to this (also the landing seed's)
TOUCHDOWN_GUESS_DEG = 30.0  # the guessed flight touches down in this squat


def set_knots(ctx: NlpContext, ph: PhaseVariables, q: np.ndarray, v: np.ndarray | None) -> None:
    """Initial knots q (and velocities v, v[:, k+1] the chord from knot k to k+1)."""
    k0 = ph.extras["first_new_knot"]
    ctx.opti.set_initial(ph.extras["q_new"], q[:, k0:])
    if v is None:
        return
    if ph.extras.get("scheme") == "rattle":
        ctx.opti.set_initial(ph.extras["chords"], v[:, 1:])
        ctx.opti.set_initial(ph.extras["v_end"], v[:, -1])
    else:
        ctx.opti.set_initial(ph.extras["v_new"], v[:, k0:])


def set_flight_duration(ctx: NlpContext, flight: PhaseVariables, t: np.ndarray) -> None:
    """Initial duration(s) of a transcribed flight whose knots are at times `t` (from 0)."""
    if "release_duration" in flight.extras:
        release = float(t[flight.spec.release_knots])
        ctx.opti.set_initial(flight.extras["release_duration"], release)
        ctx.opti.set_initial(flight.extras["rest_duration"], float(t[-1]) - release)
    else:
        ctx.opti.set_initial(flight.duration, float(t[-1]))


def set_flight_knots(ctx: NlpContext, flight: PhaseVariables, t: np.ndarray, q: np.ndarray):
    """Initial knots q (nq x N+1) of a transcribed flight at times t, its duration(s) and
    its chords, the knot-to-knot differences; returns the velocities (v[:, k+1] the chord
    from knot k to k+1)."""
    v = np.zeros_like(q)
    v[:, 1:] = np.diff(q, axis=1) / np.diff(t)
    set_flight_duration(ctx, flight, t - t[0])
    set_knots(ctx, flight, q, v)
    return v


def stance_guess(ctx: NlpContext, stance: PhaseVariables, duration_s: float | None = None):
    """Thighs open from the squat to the nominal posture (a lean: squat from standing, then
    open); the paw forces carry the weight. Returns the last knot and velocity."""
    p, f, opti, spec = ctx.problem, ctx.numeric_fns, ctx.opti, stance.spec
    n = stance.knots
    t_s = duration_s or float(np.clip(0.2, *spec.duration_s))
    theta0 = min(p.limits.squat_rad, math.radians(110.0))
    lean = spec.lean_knots
    if lean:  # a countermovement: the lean squats from standing, the push opens it
        t_lean = float(np.clip(LEAN_GUESS_S, *spec.lean_duration_s))
        t_push = PUSH_GUESS_S
        push = spec.push_knots
        steps = np.r_[np.full(lean, t_lean / lean), np.full(push, t_push / push)]
        squat = 0.5 - 0.5 * np.cos(np.linspace(0.0, math.pi, lean + 1))
        s = np.r_[1.0 - squat, np.linspace(0, 1, push + 1)[1:] ** 2]
        opti.set_initial(stance.extras["lean_duration"], t_lean)
        opti.set_initial(stance.extras["push_duration"], t_push)
    else:
        steps = np.full(n, t_s / n)
        s = np.linspace(0, 1, n + 1) ** 2
        opti.set_initial(stance.duration, t_s)
    thetas = theta0 + (NOMINAL_THETA - theta0) * s
    qs = np.column_stack([standing_q(ctx.robot, f, th) for th in thetas])
    if ctx.paw is not None:  # standing on the paw compressed by the weight
        qs[f.base_idx["base_z"], :] -= static_penetration_m(ctx)
    # (a planar guess stays vertical: the solver tilts it)
    vs = np.zeros_like(qs)
    vs[:, 1:] = np.diff(qs, axis=1) / steps
    opti.set_initial(stance.q, qs)
    if stance.extras.get("scheme") == "rattle":
        opti.set_initial(stance.extras["chords"], vs[:, 1:])
        opti.set_initial(stance.extras["v_end"], vs[:, -1])
    else:
        opti.set_initial(stance.v, vs)
    opti.set_initial(stance.force[1::2, :], f.weight_n / f.n_paws)
    if "penetration" in stance.extras:  # the compressed paw of the standing robot
        opti.set_initial(stance.extras["penetration"][:, :-1], static_penetration_m(ctx))
    return qs[:, -1], vs[:, -1]


def flight_guess(ctx: NlpContext, flight: PhaseVariables, q_to, v_to) -> np.ndarray:
    """Legs held at the take-off posture (q_to, v_to), the body ballistic, touchdown in a
    TOUCHDOWN_GUESS_DEG squat at the end. Returns the last knot."""
    f, g, m = ctx.numeric_fns, ctx.g, flight.knots
    q_land = standing_q(ctx.robot, f, math.radians(TOUCHDOWN_GUESS_DEG))
    iz = f.base_idx["base_z"]
    vz = v_to[iz]
    t_f = float(np.clip(2 * max(vz, 1.0) / g, *flight.spec.duration_s))
    tt = np.linspace(0, t_f, m + 1)
    qf = np.repeat(q_to[:, None], m + 1, axis=1)
    qf[iz, :] = q_to[iz] + vz * tt - 0.5 * g * tt**2
    qf[iz, -1] = q_land[iz]
    vf = np.zeros_like(qf)
    vf[:, 1:] = np.diff(qf, axis=1) / (t_f / m)
    set_flight_duration(ctx, flight, tt)
    set_knots(ctx, flight, qf, vf)
    return qf[:, -1]


def landing_guess(ctx: NlpContext, landing: PhaseVariables) -> None:
    """From the touchdown squat down to LANDING_SQUAT_DEG, the paw forces carrying the weight."""
    f, m = ctx.numeric_fns, landing.knots
    theta_l = np.linspace(math.radians(TOUCHDOWN_GUESS_DEG), math.radians(LANDING_SQUAT_DEG), m + 1)
    ql = np.column_stack([standing_q(ctx.robot, f, th) for th in theta_l])
    ctx.opti.set_initial(landing.duration, float(np.mean(landing.spec.duration_s)))
    set_knots(ctx, landing, ql, None)
    ctx.opti.set_initial(landing.force[1::2, :], f.weight_n / f.n_paws)


def initial_guess(
    ctx: NlpContext, phases: list[PhaseVariables], expr: dict, duration_s: float | None = None
) -> None:
    """The closed-form kinematic guess of every phase (`duration_s`: the stance's), the
    initial statics carrying the weight, a free apex posture at the nominal one."""
    f, opti = ctx.numeric_fns, ctx.opti
    last_q, last_v = stance_guess(ctx, phases[0], duration_s)
    for ph in phases[1:]:
        if ph.kind == "flight":
            last_q = flight_guess(ctx, ph, last_q, last_v)
        else:
            landing_guess(ctx, ph)
    opti.set_initial(expr["initial_force"][1::2], f.weight_n / f.n_paws)
    if "q_apex_free" in expr:
        opti.set_initial(expr["q_apex_free"], ctx.q_nominal_rel)
