"""The flight: in closed form from the take-off state, or transcribed (its momentum rows, the
legs' velocity steps, the paws above the ground, touchdown).

Closed form (`Flight(knots=0)`): after lift-off only gravity acts, so the COM is exactly
ballistic; the body apex is the COM apex minus the COM's height above the body in the apex
posture (the nominal posture by default, as the paper; or a free closed posture). The legs can
move to that posture while the body rises without the paw touching the ground (the leg length
can follow the body's rise), which the apex paw-clearance constraint >= 0 makes possible.
Forward jumps end at touchdown, when the body returns to its nominal standing height; the body
pitch then is bounded (constant angular momentum about the COM, rigid apex posture).

Transcribed to touchdown (`Flight(knots=M)` ending the jump): RATTLE from the take-off knot and
velocity (shared with the stance) to a last knot where the paw is on the ground. The closed
form turns a body free in pitch at L / I(q_apex) from lift-off, as if the legs reached the apex
posture at once; in the simulator the legs get there from their take-off speed and the shape
change turns the body further (problems/forward_jump.py -> results/ocp/forward_jump.md lists
both touchdown pitches).
Transcribed, the legs move under their torque limits and the body turns with them; the
distance and the pitch bound are the touchdown knot's. The legs' rows are RATTLE's; the base's
are replaced by the momentum, conserved exactly (`flight_momentum`: the COM on the parabola at
the knots, the angular momentum at the chord midpoints): RNEA's base rows at Verlet's knot
velocities are not a discrete conservation law, and legs alternating knot to knot (a mode the
knot velocities do not see) propelled a jump far beyond any the motors can make. Implicit
Euler would drop
the ballistic COM by g h T / 2 (8 cm over a 0.7 s flight at 30 knots). The flight resolves the
legs' motion: its first `Flight.release_knots` steps have their own grid (the legs leave their
take-off speed, tens of rad/s, there) and a leg's velocity changes by at most
`Flight.max_velocity_step_rad_s` a step (unresolved, the optimum swung the legs at the grid's
frequency and a simulator tracking it landed far off its pitch).
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from trajopt.ocp.transcription.context import NlpContext
from trajopt.ocp.transcription.limits import posture_limits
from trajopt.ocp.transcription.variables import PhaseVariables

NOMINAL_HOLD_SHARE = 0.5  # a transcribed flight's share of knots, at its end, held nominal


def apex_posture(ctx: NlpContext):
    """Leg posture at the apex: the nominal one (paper) or a free closed posture (variables).

    With co-design the nominal posture's passive knee angles depend on the design: it is
    then a variable with the motors at the nominal angle and the closures holding."""
    f, opti = ctx.fns, ctx.opti
    q_nom = ctx.q_nominal_rel
    nominal = ctx.problem.flight_posture == "nominal"
    if nominal and ctx.design is None:
        return ca.DM(q_nom)
    if nominal:
        q_a = ctx.design_only(lambda: opti.variable(f.nq))
    else:
        q_a = opti.variable(f.nq)
    for idx in f.base_idx.values():
        opti.subject_to(q_a[idx] == 0)
    if f.nc:
        opti.subject_to(f.closure(q_a) == 0)
    posture_limits(ctx, q_a)
    if nominal:
        for i_front, i_rear in f.motor_idx:
            opti.subject_to(q_a[i_front] == q_nom[i_front])
            opti.subject_to(q_a[i_rear] == q_nom[i_rear])
    opti.set_initial(q_a, q_nom)
    return q_a


def takeoff_angle(ctx: NlpContext, vc) -> None:
    """The COM's take-off direction at `takeoff_angle_deg` from vertical (None: free)."""
    if ctx.problem.takeoff_angle_deg is not None:
        a = math.radians(ctx.problem.takeoff_angle_deg)
        ctx.opti.subject_to(vc[0] * math.cos(a) - vc[2] * math.sin(a) == 0)


def pitch_inertia(ctx: NlpContext, q_a):
    """Rotational inertia about the COM (y) of the rigid robot in posture q_a (planar)."""
    f = ctx.fns
    v = ca.DM.zeros(f.nv)
    v[f.base_idx["base_pitch"]] = 1.0
    return f.angular_momentum_about_com(q_a, v)


def closed_form_flight(ctx: NlpContext, q_to, v_to, q_start, touchdown: bool = True) -> dict:
    """Apex (and, planar, touchdown) metrics from the ballistic COM after the lift-off state
    (q_to, v_to); `q_start` the jump's first knot (the distance's origin). Returns the named
    expressions (apex_body_height, paw_clearance, ...; the apex posture's variables).

    `touchdown` False: a transcribed flight ends the jump (`flight_touchdown`); the closed
    form then gives the apex only, and the paws' clearance is the flight knots'."""
    p, f, g = ctx.problem, ctx.fns, ctx.g
    q_a = apex_posture(ctx)
    out = {}
    if isinstance(q_a, ca.MX):
        out["q_apex_free" if p.flight_posture != "nominal" else "q_apex_nominal"] = q_a
    c, vc = f.com(q_to), f.com_velocity(q_to, v_to)
    ctx.opti.subject_to(vc[2] >= 0.05)
    com_apex = c[2] + vc[2] ** 2 / (2 * g)
    com_above_body = f.com(q_a)[2] - f.body_position(q_a)[2]
    paw_below_body = f.body_position(q_a)[2] - f.paw_position(q_a)[2]
    body_apex = com_apex - com_above_body
    paw_clearance = body_apex - paw_below_body - f.paw_radius_m
    if touchdown:
        ctx.opti.subject_to(paw_clearance >= 0.0)
    out.update(
        com_takeoff=c,
        com_velocity_takeoff=vc,
        com_apex=com_apex,
        apex_body_height=body_apex,
        paw_clearance=paw_clearance,
        takeoff_speed=ca.norm_2(ca.vertcat(vc[0], vc[2])),
    )
    if "base_x" not in f.base_idx:
        return out
    if not touchdown:
        takeoff_angle(ctx, vc)
        return out
    # Touchdown: the body back at its nominal standing height, legs in the apex posture.
    stand_height = f.paw_radius_m + paw_below_body
    com_td = stand_height + com_above_body
    # A crouched lift-off leaves the COM below com_td (drop < 0): the paw then lands before
    # the COM is back at its lift-off height. paw_clearance >= 0 keeps the root real.
    drop = c[2] - com_td
    t_flight = (vc[2] + ca.sqrt(vc[2] ** 2 + 2 * g * drop + 1e-9)) / g
    com_dx = f.com(q_a)[0] - f.body_position(q_a)[0]
    body_x_td = c[0] + vc[0] * t_flight - com_dx
    distance = body_x_td - f.body_position(q_start)[0]
    if "base_pitch" in f.base_idx:
        spin = f.angular_momentum_about_com(q_to, v_to) / pitch_inertia(ctx, q_a)
        pitch_td = f.body_pitch(q_to) + spin * t_flight
        lim = math.radians(p.limits.max_landing_pitch_deg)
        ctx.bounds(-lim, pitch_td, lim)
    else:  # gantry: the body stays level
        pitch_td = ca.MX(0.0)
    takeoff_angle(ctx, vc)
    out.update(distance=distance, flight_time=t_flight, pitch_touchdown=pitch_td, apogee=body_apex)
    return out


def flight_momentum(ctx: NlpContext, ph: PhaseVariables) -> None:
    """A flight's momentum conserved exactly, in place of the base rows of its knot
    balances: the COM on the ballistic parabola from the take-off state at every knot
    (and its velocity at touchdown), and the angular momentum about the COM constant at
    every chord's midpoint (L(q_k+1/2, u_k)) and at touchdown. RNEA's base rows at Verlet's
    knot velocities do not conserve momentum: legs alternating knot to knot (a mode the
    knot velocities do not see) propelled a jump far beyond any the motors can make."""
    f, opti, g = ctx.fns, ctx.opti, ctx.g
    n = ph.knots
    q, u, v_end = ph.q, ph.extras["chords"], ph.extras["v_end"]
    q0, v0 = q[:, 0], ph.v[:, 0]
    c0, vc0 = f.com(q0), f.com_velocity(q0, v0)
    if "steps" in ph.extras:  # two grids: the knots' times are the steps' partial sums
        h = ph.steps
        tk = ca.horzcat(*[ca.sum2(h[:, : k + 1]) for k in range(n)])
    else:
        tk = ph.step * ca.DM(np.arange(1, n + 1)).T
    com = f.com.map(n)(q[:, 1:])
    vc_end = f.com_velocity(q[:, -1], v_end)
    ballistic = {0: (c0[0] + vc0[0] * tk, vc0[0]),
                 2: (c0[2] + vc0[2] * tk - 0.5 * g * tk**2, vc0[2] - g * ph.duration)}  # fmt: skip
    axes = [ax for name, ax in (("base_x", 0), ("base_z", 2)) if name in f.base_idx]
    for ax in axes:
        position, velocity = ballistic[ax]
        opti.subject_to(com[ax, :] - position == 0)
        opti.subject_to(vc_end[ax] - velocity == 0)
    if "base_pitch" in f.base_idx:
        spin = np.zeros(f.nv)
        spin[f.base_idx["base_pitch"]] = 1.0  # scaled by the nominal inertia: in rad/s
        scale = float(ctx.numeric_fns.angular_momentum_about_com(ctx.q_nominal_rel, spin))
        momentum = f.angular_momentum_about_com
        l0 = momentum(q0, v0)
        mid = 0.5 * (q[:, :-1] + q[:, 1:])
        chords = ca.horzcat(*[momentum(mid[:, k], u[:, k]) for k in range(n)])
        opti.subject_to((chords - l0) / scale == 0)
        opti.subject_to((momentum(q[:, -1], v_end) - l0) / scale == 0)


def leg_velocity_steps(ctx: NlpContext, ph: PhaseVariables, legs: list[int]) -> None:
    """Each step of a RATTLE flight resolves the legs' motion: the velocity rows `legs` change
    by at most `Flight.max_velocity_step_rad_s` from knot velocity to chord and chord to chord
    (none without it)."""
    dv = ph.spec.max_velocity_step_rad_s
    if dv is None:
        return
    u, v_end = ph.extras["chords"], ph.extras["v_end"]
    change = ca.horzcat(
        2.0 * (u[:, 0] - ph.v[:, 0]), u[:, 1:] - u[:, :-1], 2.0 * (v_end - u[:, -1])
    )
    ctx.bounds(-1.0, change[legs, :] / dv, 1.0)


def flight_ground(ctx: NlpContext, flight: PhaseVariables) -> None:
    """The paws above the ground at the flight's knots, on it at the last (touchdown)."""
    f = ctx.fns
    paws = f.paw_position.map(flight.knots + 1)(flight.q)
    for i in range(f.n_paws):
        ctx.opti.subject_to(paws[3 * i + 2, 1:-1] >= f.paw_radius_m)
        ctx.opti.subject_to(paws[3 * i + 2, -1] == f.paw_radius_m)


def flight_touchdown(
    ctx: NlpContext,
    flight: PhaseVariables,
    q_start,
    apogee=None,
    hold_share: float = NOMINAL_HOLD_SHARE,
    pitch_bound: bool = True,
) -> dict:
    """A transcribed flight's end: touchdown at its last knot (the paw on the ground,
    `flight_ground`). Planar: the distance is the body's travel from `q_start` to it and the
    body pitch there is bounded (`pitch_bound`), both at the knot (the legs move under their
    torques in flight, and the body turns with them). With the nominal flight posture the
    legs hold it, at rest, over the last `hold_share` of the knots after the release (about
    the descent, as the paper's controller holds it: the legs get there, and steer the body's
    pitch, on the way up); free, they move and land in any posture within the limits.
    Returns the named expressions (distance, flight_time, pitch_touchdown, apogee: the
    closed form's apex passed in) of a planar robot, else none."""
    p, f = ctx.problem, ctx.fns
    q_td = flight.q[:, -1]
    if p.flight_posture == "nominal":
        q_nom = ctx.q_nominal_rel
        after_release = flight.knots - flight.spec.release_knots
        first = flight.knots - int(round(hold_share * after_release))
        motors = [i for pair in f.motor_idx for i in pair]
        for i in motors:
            ctx.opti.subject_to(flight.q[i, first:] == q_nom[i])
            ctx.opti.subject_to(flight.extras["v_end"][i] == 0)
    if "base_x" not in f.base_idx:
        return {}
    distance = f.body_position(q_td)[0] - f.body_position(q_start)[0]
    if "base_pitch" in f.base_idx:
        pitch_td = f.body_pitch(q_td)
        lim = math.radians(p.limits.max_landing_pitch_deg)
        if pitch_bound:
            ctx.bounds(-lim, pitch_td, lim)
    else:
        pitch_td = ca.MX(0.0)
    return dict(
        distance=distance, flight_time=flight.duration, pitch_touchdown=pitch_td, apogee=apogee
    )
