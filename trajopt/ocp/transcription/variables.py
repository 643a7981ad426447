"""Decision variables of one transcribed phase (`PhaseVariables`), for either scheme.

Knots q_k (nq x N+1), velocities, torques, closure forces and (on the ground) paw forces, and
the phase's duration: h = T / N, or two grids of their own steps (a stance's lean then push,
`Stance.lean_knots`; a flight's release then rest, `Flight.release_knots`). A phase that
follows another shares its first knot (and velocity) with the previous one's last: no
duplicate equality constraints, which would make the constraint Jacobian rank deficient and
IPOPT crawl. Torques are scaled by the torque limit, forces by the weight.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca

from trajopt.ocp.phases import Flight, Phase, Stance
from trajopt.ocp.transcription.context import NlpContext

MIN_PUSH_S = 0.01  # shortest push after a lean (s): keeps its steps away from zero


@dataclass
class PhaseVariables:
    """Decision variables and expressions of one transcribed phase."""

    name: str
    kind: str  # stance | flight | landing
    knots: int
    duration: ca.MX
    q: ca.MX  # nq x (N+1)
    v: ca.MX  # nv x (N+1)
    tau: ca.MX  # na x N  (torque on interval k applies at knot k+1)
    lam: ca.MX  # nc x N
    force: ca.MX | None  # 2 n_paws x N (world f_x, f_z), None in flight
    extras: dict = field(default_factory=dict)
    spec: Phase | None = None  # the phase's `Stance`, `Flight` or `Landing`

    @property
    def step(self) -> ca.MX:
        """The step of a uniform grid (a stance with a lean has two: see `steps`)."""
        if "steps" in self.extras:
            raise ValueError(f"{self.name}: a stance with a lean has no single step: use steps")
        return self.duration / self.knots

    @property
    def steps(self) -> ca.MX:
        """Step of every interval (1 x N): lean steps then push steps, or the uniform step."""
        if "steps" in self.extras:
            return self.extras["steps"]
        return ca.repmat(self.duration / self.knots, 1, self.knots)

    @property
    def knot_weights(self) -> ca.MX:
        """Trapezoidal quadrature weights of knot values (1 x N+1)."""
        h = self.steps
        return 0.5 * (ca.horzcat(h, 0) + ca.horzcat(0, h))


def implicit_euler_variables(
    ctx: NlpContext, spec: Phase, kind: str, q0=None, v0=None
) -> PhaseVariables:
    """Variables of an implicit-Euler phase: knots and knot velocities (`q0`, `v0` shared with
    the previous phase), torques, closure and (not in flight) paw forces on the N intervals."""
    f, opti = ctx.fns, ctx.opti
    n = spec.knots
    lo, hi = spec.duration_s
    duration = opti.variable()
    ctx.bounds(lo, duration, hi)
    q_new = opti.variable(f.nq, n + (q0 is None))
    v_new = opti.variable(f.nv, n + (v0 is None))
    q = q_new if q0 is None else ca.horzcat(q0, q_new)
    v = v_new if v0 is None else ca.horzcat(v0, v_new)
    tau = ctx.torque_limit * opti.variable(f.na, n)
    lam = f.weight_n * opti.variable(f.nc, n)
    force = f.weight_n * opti.variable(2 * f.n_paws, n) if kind != "flight" else None
    ph = PhaseVariables(spec.name, kind, n, duration, q, v, tau, lam, force, spec=spec)
    ph.extras.update(first_new_knot=0 if q0 is None else 1, q_new=q_new, v_new=v_new)
    return ph


def _two_grids(ctx: NlpContext, first_knots: int, first_s, rest_knots: int, rest_s) -> tuple:
    """Two durations (first, rest) bounded by `first_s`, `rest_s`, and the steps of their
    grids (1 x first_knots + rest_knots)."""
    first, rest = ctx.opti.variable(), ctx.opti.variable()
    ctx.bounds(first_s[0], first, first_s[1])
    ctx.bounds(rest_s[0], rest, rest_s[1])
    steps = ca.horzcat(
        ca.repmat(first / first_knots, 1, first_knots),
        ca.repmat(rest / rest_knots, 1, rest_knots),
    )
    return first, rest, steps


def rattle_stance_variables(ctx: NlpContext, spec: Stance) -> PhaseVariables:
    """Stance variables for the RATTLE scheme: knots q_k, chord velocities u_k between
    knots, the take-off velocity v_end; forces and torques at every knot (N + 1). With
    `Stance.lean_knots` two grids: the lean's steps (its own duration), then the push's."""
    extras = {}
    if spec.lean_knots:
        push_s = (MIN_PUSH_S, spec.duration_s[1])
        lean, push, steps = _two_grids(
            ctx, spec.lean_knots, spec.lean_duration_s, spec.push_knots, push_s
        )
        duration = lean + push
        extras.update(lean_duration=lean, push_duration=push, steps=steps)
    else:
        duration = ctx.opti.variable()
    ctx.bounds(spec.duration_s[0], duration, spec.duration_s[1])
    ph = rattle_variables(ctx, spec, "stance", duration, extras.get("steps"))
    ph.extras.update(extras)
    return ph


def rattle_flight_variables(ctx: NlpContext, spec: Flight, q0, v0) -> PhaseVariables:
    """Flight variables for the RATTLE scheme, from the take-off knot q0 and velocity v0
    (shared, not repeated) to touchdown: the new knots, chords, the touchdown velocity;
    torques and closure forces at every knot. With `Flight.release_knots` two grids: the
    release's steps, then the rest's."""
    extras = {}
    if spec.release_knots:
        n_rest = spec.knots - spec.release_knots
        release, rest, steps = _two_grids(
            ctx, spec.release_knots, spec.release_duration_s, n_rest, (0.0, spec.duration_s[1])
        )
        duration = release + rest
        extras.update(release_duration=release, rest_duration=rest, steps=steps)
    else:
        duration = ctx.opti.variable()
    ctx.bounds(spec.duration_s[0], duration, spec.duration_s[1])
    ph = rattle_variables(ctx, spec, "flight", duration, extras.get("steps"), q0, v0)
    ph.extras.update(extras)
    return ph


def rattle_variables(
    ctx: NlpContext, spec: Phase, kind: str, duration, steps, q0=None, v0=None
) -> PhaseVariables:
    """Knots (q0 shared with the previous phase if given), chords, end velocity, and the
    knot torques, closure forces and (stance) paw forces of a RATTLE phase. The knot
    velocities are Verlet's: the chords' mean (weighted h_k : h_k-1 between two grids), the
    start's (rest, or v0) and the end's."""
    f, opti = ctx.fns, ctx.opti
    n = spec.knots
    q_new = opti.variable(f.nq, n + (q0 is None))
    q = q_new if q0 is None else ca.horzcat(q0, q_new)
    chords = opti.variable(f.nv, n)
    v_end = opti.variable(f.nv)
    if steps is not None:  # Verlet's knot velocity between steps h0 and h1 (see schemes)
        w0 = ca.repmat(steps[1:] / (steps[:-1] + steps[1:]), f.nv, 1)
        inner = w0 * chords[:, :-1] + (1.0 - w0) * chords[:, 1:]
    else:
        inner = 0.5 * (chords[:, :-1] + chords[:, 1:])
    start = ca.DM.zeros(f.nv, 1) if v0 is None else v0  # a stance starts at rest
    knot_v = ca.horzcat(start, inner, v_end)
    tau = ctx.torque_limit * opti.variable(f.na, n + 1)
    lam = f.weight_n * opti.variable(f.nc, n + 1)
    force = f.weight_n * opti.variable(2 * f.n_paws, n + 1) if kind == "stance" else None
    ph = PhaseVariables(spec.name, kind, n, duration, q, knot_v, tau, lam, force, spec=spec)
    ph.extras.update(
        first_new_knot=0 if q0 is None else 1,
        q_new=q_new,
        v_new=None,
        chords=chords,
        v_end=v_end,
        scheme="rattle",
    )
    return ph
