"""Composable costs and constraints: named terms with a weight or bounds and where they apply.

A `Term` is a cost (``weight``: the NLP minimises the sum of weight x value; a negative
weight maximises) or a constraint (``lower`` <= value <= ``upper``, on every row of a vector
value), evaluated on the phase and knot it names. Built-ins are looked up by name in
`BUILTIN_TERMS` (`register_term` adds one); a user term passes `function`, a callable of a
`KnotView` that returns a CasADi expression of the state, controls and forces at a knot. Each
solved term's value is reported in the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from trajopt.ocp.sequence.transcription import PhaseVariables, SequenceTranscription

COPPER_FACTOR = 1.5  # 3-phase PMSM, amplitude-invariant dq currents: P_cu = 1.5 R I_q^2


@dataclass(frozen=True)
class Term:
    """A named cost or constraint (see the module docstring)."""

    name: str
    weight: float | None = None
    lower: float | None = None
    upper: float | None = None
    phase: str | None = None  # None: the term's default phase
    knot: int | None = None  # None: the term's default (every knot for user terms)
    params: dict = field(default_factory=dict)
    function: Callable[[KnotView], Any] | None = None
    label: str | None = None  # the key of its value in the result (default: name)

    @property
    def key(self) -> str:
        return self.label or self.name

    def __post_init__(self) -> None:
        is_cost = self.weight is not None
        is_constraint = self.lower is not None or self.upper is not None
        if is_cost == is_constraint:
            raise ValueError(f"term {self.name!r}: give a weight (cost) or bounds (constraint)")
        for key in ("weight", "lower", "upper"):
            value = getattr(self, key)
            if value is not None and not np.isfinite(value):
                raise ValueError(f"term {self.name!r}: {key} must be finite, got {value}")
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"term {self.name!r}: lower {self.lower} > upper {self.upper}")
        if self.function is None and self.name not in BUILTIN_TERMS:
            raise ValueError(
                f"unknown term {self.name!r} (built-ins: {', '.join(sorted(BUILTIN_TERMS))})"
            )

    @property
    def is_cost(self) -> bool:
        return self.weight is not None


@dataclass
class KnotView:
    """What a user term sees at one knot of one phase (forces in N, world axes)."""

    transcription: SequenceTranscription
    phase: PhaseVariables
    knot: int

    @property
    def fns(self):
        return self.transcription.fns

    @property
    def q(self) -> ca.MX:
        return self.phase.q[:, self.knot]

    @property
    def v(self) -> ca.MX:
        return self.phase.v[:, self.knot]

    @property
    def tau(self) -> ca.MX:
        """Torques of the interval that starts at this knot (the last knot: the last interval)."""
        return self.phase.tau[:, min(self.knot, self.phase.knots - 1)]

    def force(self, contact: str) -> ca.MX:
        """World force (N) on `contact` over the interval from this knot (zero if inactive)."""
        f = self.transcription.full_force(self.phase)
        i = self.fns.contact_index[contact]
        return f[3 * i : 3 * i + 3, min(self.knot, self.phase.knots - 1)]

    @property
    def time(self) -> ca.MX:
        return self.phase.knot_times()[self.knot]


BUILTIN_TERMS: dict[str, Callable[[SequenceTranscription, Term], ca.MX]] = {}
DESCRIPTIONS: dict[str, str] = {}


def register_term(name: str, description: str):
    """Decorator: add a built-in term `fn(transcription, term) -> expression`."""

    def add(fn):
        BUILTIN_TERMS[name] = fn
        DESCRIPTIONS[name] = description
        return fn

    return add


def _knot(tr: SequenceTranscription, term: Term, default_phase: PhaseVariables, knot: int):
    ph = tr.phase(term.phase) if term.phase is not None else default_phase
    k = term.knot if term.knot is not None else knot
    return ph, (k if k >= 0 else ph.knots + 1 + k)


def heading(term: Term) -> ca.DM:
    psi = np.radians(float(term.params.get("heading_deg", 0.0)))
    return ca.DM([np.cos(psi), np.sin(psi), 0.0])


@register_term("body_apex", "height of the body frame (m) at the end of the last flight")
def body_apex(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = _knot(tr, term, tr.last_flight(), -1)
    return tr.fns.base_position(ph.q[:, k])[2]


@register_term("body_height", "height of the body frame (m) at every knot of the phase (default: all)")
def body_height(tr: SequenceTranscription, term: Term) -> ca.MX:
    """A constraint on every knot (its value in the result: the lowest); as a cost, their sum."""
    heights = [tr.fns.base_position(ph.q[:, k])[2] for ph in _phases_of(tr, term) for k in range(ph.knots + 1)]
    return ca.vertcat(*heights)


@register_term("distance", "travel of the body frame (m) along heading_deg, start to the end")
def distance(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = _knot(tr, term, tr.phases[-1], -1)
    start = tr.fns.base_position(ca.DM(tr.q0))
    return ca.dot(tr.fns.base_position(ph.q[:, k]) - start, heading(term))


def _powers(tr: SequenceTranscription, ph: PhaseVariables) -> ca.MX:
    """Mechanical power tau_i w_i (W) of each actuator over each interval (na x N)."""
    idx = [a.idx_v for a in tr.fns.actuators]
    return ph.tau * ph.v_mid[idx, :]


POWER_SMOOTHING_W = 0.1  # default `smoothing_w` of the positive-power terms


def smooth_positive(x, eps: float = 1e-3):
    """max(x, 0), smoothed over eps (same units as x): above max(x, 0) by at most eps / 2
    (at x = 0), by ~eps^2 / (4 |x|) away from it."""
    return 0.5 * (x + ca.sqrt(x * x + eps * eps))


def _smoothing(term: Term) -> float:
    """The positive-power terms' smoothing (W, params `smoothing_w`). 0.1 W: with 1e-3 W the
    kink at every sign change of a motor's power stalled IPOPT on the hops and on a
    least-energy vertical jump (0.01 W too, from the 0.1 W optimum), while 0.1 W adds at most
    0.05 W per motor; the audit reports the exact (unsmoothed) energy beside it."""
    eps = float(term.params.get("smoothing_w", POWER_SMOOTHING_W))
    if not eps > 0.0:
        raise ValueError(f"term {term.name!r}: smoothing_w must be > 0 W, got {eps}")
    return eps


def _phases_of(tr: SequenceTranscription, term: Term) -> list[PhaseVariables]:
    return [tr.phase(term.phase)] if term.phase is not None else tr.phases


@register_term("motor_energy", "positive mechanical work of the motors (J)")
def motor_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    eps = _smoothing(term)
    return sum(ph.step * ca.sum2(ca.sum1(smooth_positive(_powers(tr, ph), eps))) for ph in _phases_of(tr, term))


def copper_power(tr: SequenceTranscription, ph: PhaseVariables) -> ca.MX:
    """Copper losses 1.5 R (tau / k_t)^2 (W) of each actuator over each interval."""
    rows = []
    for i, act in enumerate(tr.fns.actuators):
        if act.torque_constant_nm_per_a is None or act.phase_resistance_ohm is None:
            raise ValueError(
                f"actuator {act.name!r} has no torque_constant_nm_per_a / phase_resistance_ohm: "
                "electrical energy needs both"
            )
        current = ph.tau[i, :] / act.torque_constant_nm_per_a
        rows.append(COPPER_FACTOR * act.phase_resistance_ohm * current**2)
    return ca.vertcat(*rows)


@register_term("copper_energy", "copper losses (J) of the motors: 1.5 R (tau / k_t)^2 over time")
def copper_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    """Smooth (a sum of squares): the seed cost of the energy problems (`SequenceProblem.seed_costs`)."""
    return sum(ph.step * ca.sum2(ca.sum1(copper_power(tr, ph))) for ph in _phases_of(tr, term))


@register_term("electrical_energy", "battery energy (J): motor power plus copper losses, no regeneration")
def electrical_energy(tr: SequenceTranscription, term: Term) -> ca.MX:
    total, eps = 0, _smoothing(term)
    for ph in _phases_of(tr, term):
        power = _powers(tr, ph) + copper_power(tr, ph)
        total = total + ph.step * ca.sum2(ca.sum1(smooth_positive(power, eps)))
    return total


@register_term("torque_rate", "mean squared torque change per knot, relative to the limit")
def torque_rate(tr: SequenceTranscription, term: Term) -> ca.MX:
    bound = ca.DM(tr.torque_bounds)
    total, count = 0, 0
    for ph in _phases_of(tr, term):
        d = (ph.tau[:, 1:] - ph.tau[:, :-1]) / ca.repmat(bound, 1, ph.knots - 1)
        total = total + ca.sumsqr(d)
        count += d.numel()
    return total / max(count, 1)


@register_term(
    "joint_acceleration",
    "integral over time of the squared accelerations ((rad/s^2)^2 s) of the non-base joints",
)
def joint_acceleration(tr: SequenceTranscription, term: Term) -> ca.MX:
    """A smoothness regulariser: the implicit midpoint rule's knot velocities can alternate
    from knot to knot while its positions stay smooth (an odd-even mode, free in a cost that
    only sees the intervals' mean velocities); an energy-optimal bound's legs swung at +-5
    rad/s knot to knot, which no replay follows."""
    joints = list(range(tr.fns.base_nv, tr.fns.nv))
    total = 0
    for ph in _phases_of(tr, term):
        dv = ph.v[joints, 1:] - ph.v[joints, :-1]
        total = total + ca.sumsqr(dv) / ph.step
    return total


@register_term("peak_contact_force", "largest normal contact force (N) in the phase (default: all)")
def peak_contact_force(tr: SequenceTranscription, term: Term) -> ca.MX:
    peak = tr.opti.variable()
    tr.opti.set_initial(peak, tr.fns.weight_n)
    for ph in _phases_of(tr, term):
        if ph.spec.contacts:
            fz = tr.fns.weight_n * ph.force[2::3, :]
            tr.opti.subject_to(ca.vec(fz) <= peak)
    return peak


@register_term(
    "contact_load",
    "smallest normal force of a stance contact over its equal share of the weight (default: "
    "the quasi-static squats, phases named squat*)",
)
def contact_load(tr: SequenceTranscription, term: Term) -> ca.MX:
    """With a lower bound, no stance contact rests on the ground carrying (almost) nothing: an
    unloaded paw is a contact the rigid OCP may keep but a compliant ground lets go of. Not in
    the push, whose forces must reach zero at lift-off."""
    phases = _phases_of(tr, term) if term.phase is not None else [
        ph for ph in tr.phases if ph.spec.name.startswith("squat")
    ]
    phases = [ph for ph in phases if ph.spec.contacts]
    if not phases:
        raise ValueError("contact_load needs a stance phase (by default those named squat*)")
    rows = []
    for ph in phases:
        share = 1.0 / len(ph.spec.contacts)  # forces are in units of the weight
        rows.append(ca.vec(ph.force[2::3, :]) / share)
    return ca.vertcat(*rows)


@register_term("touchdown_attitude", "tilt of the body (rad) from level at the last touchdown")
def touchdown_attitude(tr: SequenceTranscription, term: Term) -> ca.MX:
    """By default at the last flight's last knot: the touchdown, whether a landing follows
    (its first knot, the same variables) or the sequence ends there (a forward jump, whose
    last phase's first knot is the flight's start, not its touchdown)."""
    ph, k = _knot(tr, term, tr.last_flight(), -1)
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
    f, specs, rows = tr.fns, tr.specs, []
    for ph in _phases_of(tr, term):
        if not ph.spec.contacts:
            continue
        before = specs[ph.index - 1].contacts if ph.index > 0 else ph.spec.contacts
        after = specs[ph.index + 1].contacts if ph.index + 1 < len(specs) else ()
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
    ph, k = _knot(tr, term, tr.last_flight(), -1)
    return tr.fns.com_velocity(ph.q[:, k], ph.v[:, k])[2]


def _takeoff_velocity(tr: SequenceTranscription, term: Term) -> ca.MX:
    flights = [ph for ph in tr.phases if ph.spec.flight]
    if not flights:
        raise ValueError(f"{term.name} needs a flight phase")
    ph, k = _knot(tr, term, flights[0], 0)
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
    ph, k = _knot(tr, term, tr.phases[-1], -1)
    free = ca.DM(free_coordinates(tr.fns, tr.q0, ph.spec.contacts))
    if k == 0:
        return ca.mtimes(free, ph.v[:, 0])
    # and over the interval before: its two knots' configurations equal, the robot still
    return ca.vertcat(ca.mtimes(free, ph.v[:, k]), ca.mtimes(free, ph.v_mid[:, k - 1]))


@register_term("contact_heights", "height (m) of every contact sphere's bottom at the end of the last flight")
def contact_heights(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = _knot(tr, term, tr.last_flight(), -1)
    z = tr.fns.contact_position(ph.q[:, k])[2::3]
    return z - ca.DM([c.radius_m for c in tr.fns.contacts])


@register_term(
    "contact_travel",
    "travel (m) along heading_deg of every contact from q0 to the end of the last flight (the "
    "value: the smallest)",
)
def contact_travel(tr: SequenceTranscription, term: Term) -> ca.MX:
    ph, k = _knot(tr, term, tr.last_flight(), -1)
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
        for ph in _phases_of(tr, term):
            rows += [(ph.q[i, 1:] - lo).T, (hi - ph.q[i, 1:]).T]
    return ca.vertcat(*rows)


@register_term("takeoff_spin", "angular momentum about the COM (kg m^2/s) at lift-off")
def takeoff_spin(tr: SequenceTranscription, term: Term) -> ca.MX:
    flights = [ph for ph in tr.phases if ph.spec.flight]
    if not flights:
        raise ValueError("takeoff_spin needs a flight phase")
    ph, k = _knot(tr, term, flights[0], 0)
    return tr.fns.angular_momentum(ph.q[:, k], ph.v[:, k])


def evaluate(tr: SequenceTranscription, term: Term) -> ca.MX:
    """The term's expression (a scalar for costs; any column for constraints)."""
    if term.function is None:
        return BUILTIN_TERMS[term.name](tr, term)
    phases = _phases_of(tr, term)
    values = []
    for ph in phases:
        knots = [term.knot] if term.knot is not None else range(ph.knots + 1)
        for k in knots:
            values.append(term.function(KnotView(tr, ph, k if k >= 0 else ph.knots + 1 + k)))
    return ca.vertcat(*values)


def add_terms(tr: SequenceTranscription, terms: list[Term]) -> dict[str, ca.MX]:
    """Add the terms' costs and constraints to the NLP; returns each term's expression (a
    cost's summed over its knots; a constraint's rows, whose smallest value is reported)."""
    exprs, objective = {}, 0
    for term in terms:
        if term.key in exprs:
            raise ValueError(f"two terms are labelled {term.key!r}: give one a label")
        expr = evaluate(tr, term)
        if term.is_cost:
            if expr.numel() != 1:
                expr = ca.sum1(expr)
            objective = objective + term.weight * expr
        exprs[term.key] = expr  # a cost's value is what it adds (over its weight)
        if not term.is_cost:
            if term.lower is not None and term.lower == term.upper:
                # one equality: the pair value >= c, value <= c has no interior, and IPOPT's
                # multipliers of the two grew without bound (the hops stalled at 1e5 there)
                tr.opti.subject_to(ca.vec(expr) == term.lower)
                continue
            if term.lower is not None:
                tr.opti.subject_to(ca.vec(expr) >= term.lower)
            if term.upper is not None:
                tr.opti.subject_to(ca.vec(expr) <= term.upper)
    tr.opti.minimize(objective)
    return exprs
