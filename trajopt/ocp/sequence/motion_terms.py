"""Built-in terms of motion: the body's apex, height, travel and attitude, the take-off, the
contacts' heights, clearances and rest (registered in `terms.BUILTIN_TERMS`)."""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.ocp.sequence.terms import Term, heading, knot_of, phases_of, register_term
from trajopt.ocp.sequence.transcription import SequenceTranscription


@register_term("body_apex", "height of the body frame (m) at the end of the last flight")
def body_apex(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = knot_of(tr, term, tr.last_flight(), -1)
    return tr.fns.base_position(ph.q[:, k])[2]


@register_term("body_height", "height of the body frame (m) at every knot of the phase (default: all)")
def body_height(tr: SequenceTranscription, term: Term) -> ca.MX:
    """A constraint on every knot (its value in the result: the lowest); as a cost, their sum."""
    heights = [tr.fns.base_position(ph.q[:, k])[2] for ph in phases_of(tr, term) for k in range(ph.knots + 1)]
    return ca.vertcat(*heights)


@register_term("distance", "travel of the body frame (m) along heading_deg, start to the end")
def distance(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = knot_of(tr, term, tr.phases[-1], -1)
    start = tr.fns.base_position(ca.DM(tr.q0))
    return ca.dot(tr.fns.base_position(ph.q[:, k]) - start, heading(term))


@register_term("touchdown_attitude", "tilt of the body (rad) from level at the last touchdown")
def touchdown_attitude(tr: SequenceTranscription, term: Term) -> ca.MX:
    """By default at the last flight's last knot: the touchdown, whether a landing follows
    (its first knot, the same variables) or the sequence ends there (a forward jump, whose
    last phase's first knot is the flight's start, not its touchdown)."""
    ph, k = knot_of(tr, term, tr.last_flight(), -1)
    rot = ca.reshape(tr.fns.base_rotation(ph.q[:, k]), 3, 3)
    return ca.atan2(ca.sqrt(rot[0, 2] ** 2 + rot[1, 2] ** 2 + 1e-12), rot[2, 2])


WALL_EDGE_M = 0.01  # the clearance wall's edges smoothed over a centimetre
WALL_EDGE_WIDTHS = 5.0  # and widened by this many edge widths (and the sphere's radius)


def wall_reach_m(width_m: float, radius_m: float) -> float:
    """How far from the wall's centre the `clearance` term's smoothed wall reaches for a
    sphere of `radius_m` (m): a touchdown beyond it is past the wall."""
    return 0.5 * width_m + radius_m + WALL_EDGE_WIDTHS * WALL_EDGE_M


@register_term(
    "clearance",
    "height (m) of every contact sphere's bottom over a wall of height_m at distance_m "
    "(width_m, along heading_deg) at every flight knot in the air (a constraint: lower 0)",
)
def clearance(tr: SequenceTranscription, term: Term) -> ca.MX:
    """The wall's edges are smoothed over WALL_EDGE_M, and the smoothed wall is widened by
    each sphere's radius and WALL_EDGE_WIDTHS edge widths, so that it is within 0.7 % of its
    full height wherever the sphere's centre is over the real wall: unwidened, the least-energy
    hop put a knot 1-2 cm inside the wall's near face, where the smoothed wall was lower,
    and its paw was 9.8 cm below the wall's top there."""
    d = float(term.params["distance_m"])
    height = float(term.params["height_m"])
    half = 0.5 * float(term.params.get("width_m", 0.1))
    edge = WALL_EDGE_M
    f = tr.fns
    start = f.base_position(ca.DM(tr.q0))
    rows = []
    for ph in tr.phases:
        if not ph.spec.flight:
            continue
        # the knots in the air: not the take-off knot (the push's last) nor a touchdown knot
        # (on the ground, where any wall height left by the smoothed edge would contradict
        # the contact's height 0 there: the hop over the wall was infeasible), the last knot
        # of a sequence that ends in flight included (its touchdown: a margin over the wall
        # made the hop over it infeasible, and without one it landed 14 cm further than
        # needed, where the smoothed wall's height fell below IPOPT's tolerance)
        last = ph.index + 1 == len(tr.phases)
        lands = last or not tr.phases[ph.index + 1].spec.flight
        q = ph.q[:, 1 : ph.knots if lands else ph.knots + 1]
        n = q.shape[1]
        pos = f.contact_position.map(n)(q)
        for j, c in enumerate(f.contacts):
            p = pos[3 * j : 3 * j + 3, :]
            x = ca.mtimes(heading(term).T, p - ca.repmat(start, 1, n))
            w = half + c.radius_m + WALL_EDGE_WIDTHS * edge
            inside = 1 / (1 + ca.exp(-(x - (d - w)) / edge)) / (1 + ca.exp(-((d + w) - x) / edge))
            rows.append((p[2, :] - c.radius_m - height * inside).T)
    if not rows:
        raise ValueError("clearance needs a flight phase")
    return ca.vertcat(*rows)


def swing_profile(knots: int, lifted_at_start: bool, lands_at_end: bool, ramp_knots: int) -> np.ndarray:
    """The fraction of the swing clearance required at each of a phase's knots 0..knots:
    rising linearly over `ramp_knots` knots from a lift-off at the phase's start and falling
    over as many to a touchdown at its end (0 there: the contact is on the ground), 1 between."""
    k = np.arange(knots + 1, dtype=float)
    profile = np.ones(knots + 1)
    if lifted_at_start:
        profile = np.minimum(profile, k / ramp_knots)
    if lands_at_end:
        profile = np.minimum(profile, (knots - k) / ramp_knots)
    return profile


@register_term(
    "swing_clearance",
    "height (m) of every swinging contact sphere's bottom over height_m (default 0.03) at every "
    "knot of a stance it is not part of, ramped over ramp_knots (default 3) from its lift-off "
    "and to its touchdown (a constraint: lower 0)",
)
def swing_clearance(tr: SequenceTranscription, term: Term) -> ca.MX:
    """Without it, the quadruped's least-energy bound skimmed its swinging paws along the
    ground (at most 1.5 cm up, mostly at 0), and every replay scuffed them and fell."""
    height = float(term.params.get("height_m", 0.03))
    ramp = int(term.params.get("ramp_knots", 3))
    if not height >= 0.0 or ramp < 1:
        raise ValueError(f"swing_clearance: height_m must be >= 0 and ramp_knots >= 1, got {height}, {ramp}")
    f, rows = tr.fns, []
    for ph in phases_of(tr, term):
        if not ph.spec.contacts:
            continue
        before, after = tr.adjacent_contacts(ph)
        for c in f.contacts:
            if c.name in ph.spec.contacts:
                continue
            profile = swing_profile(ph.knots, c.name in before, c.name in after, ramp)
            knots = np.flatnonzero(profile > 0)
            z = f.contact_height(f.contact_rows([c.name])[2]).map(len(knots))(ph.q[:, knots.tolist()])
            rows.append((z - c.radius_m - height * ca.DM(profile[knots]).T).T)
    if not rows:
        raise ValueError("swing_clearance needs a stance phase with a contact in the air")
    return ca.vertcat(*rows)


@register_term("com_vertical_velocity", "vertical COM velocity (m/s) at the end of the last flight")
def com_vertical_velocity(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = knot_of(tr, term, tr.last_flight(), -1)
    return tr.fns.com_velocity(ph.q[:, k], ph.v[:, k])[2]


def _takeoff_velocity(tr: SequenceTranscription, term: Term) -> ca.MX:
    flights = [ph for ph in tr.phases if ph.spec.flight]
    if not flights:
        raise ValueError(f"{term.name} needs a flight phase")
    ph, k = knot_of(tr, term, flights[0], 0)
    return tr.fns.com_velocity(ph.q[:, k], ph.v[:, k])


@register_term("takeoff_angle", "COM velocity's angle from vertical (rad) toward heading_deg at lift-off")
def takeoff_angle(tr: SequenceTranscription, term: Term) -> ca.MX:
    vc = _takeoff_velocity(tr, term)
    return ca.atan2(ca.dot(vc, heading(term)), vc[2])


@register_term("lateral_takeoff_velocity", "COM velocity (m/s) across heading_deg at lift-off")
def lateral_takeoff_velocity(tr: SequenceTranscription, term: Term) -> ca.MX:
    vc = _takeoff_velocity(tr, term)
    psi = np.radians(float(term.params.get("heading_deg", 0.0)))
    return ca.dot(vc, ca.DM([-np.sin(psi), np.cos(psi), 0.0]))


def free_coordinates(fns, q: np.ndarray, contacts) -> np.ndarray:
    """Rows of the identity that complete the closure and `contacts`' Jacobian at q to full
    rank (picked greedily: base, actuated joints, then the others): the velocities that the
    closures and contacts leave free."""
    rows = [np.asarray(fns.closure_jacobian(q))] if fns.nc else []
    if contacts:
        rows.append(np.asarray(fns.contact_jacobian(q))[fns.contact_rows(contacts), :])
    jac = np.vstack(rows) if rows else np.zeros((0, fns.nv))
    rank = np.linalg.matrix_rank(jac, tol=1e-8) if jac.size else 0
    actuated = [a.idx_v for a in fns.actuators]
    order = [*range(fns.base_nv), *actuated, *(i for i in range(fns.base_nv, fns.nv) if i not in actuated)]
    picked = []
    for i in order:
        if rank == fns.nv:
            break
        r = np.linalg.matrix_rank(np.vstack([jac, np.eye(fns.nv)[[*picked, i]]]), tol=1e-8)
        if r > rank:
            picked.append(i)
            rank = r
    return np.eye(fns.nv)[sorted(picked)]


@register_term(
    "rest",
    "the velocities (m/s, rad/s) the last phase's closures and contacts leave free, at its end "
    "and over its last interval (a constraint: 0)",
)
def rest(tr: SequenceTranscription, term: Term) -> ca.MX:
    """With every closure and contact holding at the knots, the knot velocity's components
    along their Jacobian follow from the phase's first knot (the midpoint rule), so zeroing
    all nv of them repeats those rows to O(h^2): IPOPT's multipliers of the closure rows grew
    to ~1e5 with alternating signs and the hops stalled. Only the free ones are set, picked
    at q0 (the nominal stance a landing returns near)."""
    ph, k = knot_of(tr, term, tr.phases[-1], -1)
    free = ca.DM(free_coordinates(tr.fns, tr.q0, ph.spec.contacts))
    if k == 0:
        return ca.mtimes(free, ph.v[:, 0])
    # and over the interval before: its two knots' configurations equal, the robot still
    return ca.vertcat(ca.mtimes(free, ph.v[:, k]), ca.mtimes(free, ph.v_mid[:, k - 1]))


@register_term("contact_heights", "height (m) of every contact sphere's bottom at the end of the last flight")
def contact_heights(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = knot_of(tr, term, tr.last_flight(), -1)
    z = tr.fns.contact_position(ph.q[:, k])[2::3]
    return z - ca.DM([c.radius_m for c in tr.fns.contacts])


@register_term(
    "contact_travel",
    "travel (m) along heading_deg of every contact from q0 to the end of the last flight (the "
    "value: the smallest)",
)
def contact_travel(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = knot_of(tr, term, tr.last_flight(), -1)
    n = tr.fns.n_contacts
    start = ca.reshape(tr.fns.contact_position(ca.DM(tr.q0)), 3, n)
    end = ca.reshape(tr.fns.contact_position(ph.q[:, k]), 3, n)
    return ca.mtimes(heading(term).T, end - start).T


@register_term(
    "joint_range",
    "joint angles (rad) inside params {joint: [lower, upper]} at every knot (a constraint: "
    "give lower 0; the value is the smallest margin to a bound)",
)
def joint_range(tr: SequenceTranscription, term: Term) -> ca.MX:
    rows = []
    for name, (lo, hi) in term.params["ranges"].items():
        i = tr.fns.robot.idx_q(name)
        for ph in phases_of(tr, term):
            rows += [(ph.q[i, 1:] - lo).T, (hi - ph.q[i, 1:]).T]
    return ca.vertcat(*rows)


@register_term("takeoff_spin", "angular momentum about the COM (kg m^2/s) at lift-off")
def takeoff_spin(tr: SequenceTranscription, term: Term) -> ca.MX:
    flights = [ph for ph in tr.phases if ph.spec.flight]
    if not flights:
        raise ValueError("takeoff_spin needs a flight phase")
    ph, k = knot_of(tr, term, flights[0], 0)
    return tr.fns.angular_momentum(ph.q[:, k], ph.v[:, k])
