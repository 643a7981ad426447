"""Transcription of a contact sequence into an NLP (CasADi Opti), for any robot.

Scheme: the implicit midpoint rule on the configuration's Lie group. Per interval k of a
phase, with the step h = T / N (T a decision variable),

    v_m = (v_k + v_k+1) / 2,   q_m = q_k (+) (h/2) v_m,   q_k+1 = q_k (+) h v_m,
    rnea(q_m, v_m, (v_k+1 - v_k) / h) = S^T tau_k + J_c(q_m)^T lam_k + sum J_i(q_m)^T f_i,k
                                        + tau_spring(q_m, v_m) + tau_loss(v_m).

Closures and stance contacts hold at the knots (phi(q_k) = 0, p_i(q_k) = anchor), so
J(q_m) v_m = (phi(q_k+1) - phi(q_k)) / h + O(h^2) = O(h^2): the constraint forces, applied at
the midpoint, do work O(h^3) per step. The scheme is symplectic and second order, so the
energy balance (motor work - losses = energy gained) closes to O(h^2) instead of the implicit
Euler's first-order numerical damping; `energy_audit` measures it on every solve.

Flight: the base's rows are replaced by its momentum, conserved exactly at every knot: the
COM velocity that of the take-off minus g t along each direction the base translates in (all
three for a free flyer, z on a rail, x and z on a gantry) and the angular momentum about the
COM about each axis the base turns about equal to its take-off value. RNEA's base rows at
midpoint velocities are no discrete conservation law of a shape-changing body (a flight's legs
moving on long steps gained energy from them); imposed at the midpoints instead of the knots,
the invariants leave the knots' base velocities an alternating mode that nothing pins. The COM
is also on its parabola at every knot, in place of the base translations' configuration
updates (through the midpoint rule the COM drifted by centimetres where the legs brake hard).

Transitions: a contact leaving lifts off (its normal force, hence by the pyramid its whole
force, is zero over the phase's last interval: a rigid contact could let go of any load at
once, a compliant paw or a real ground cannot); a contact arriving touches down
at the previous phase's last knot (its sphere on the ground there) through a plastic impulse
map, M(q) (v+ - v-) = J_c^T L_c + sum_i J_i^T L_i with J_c v+ = 0 and J_i v+ = 0 for every
contact of the new phase, the impulses inside the friction pyramid.

Actuators: |tau| within the peak (or the problem's lower limit), and within the torque-speed
envelope at both knots of its interval, so that a motor never needs more than it has at the
speed it reaches (the simulator applies the envelope at the instantaneous speed).

Friction: a linearised pyramid |f_x|, |f_y| <= mu' f_z, mu' = friction_use * mu. Linear rows
keep IPOPT's constraint Jacobian constant there, and unlike the second-order cone they stay
smooth at f = 0, where every lift-off puts the force.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.ocp.sequence.derivatives import KnotBlock, add_knot_block
from trajopt.ocp.sequence.functions import ContactFunctions
from trajopt.ocp.sequence.phases import ContactPhase, check_sequence


@dataclass(frozen=True)
class SequenceLimits:
    """Hardware and contact limits of a sequence problem."""

    torque_limit_nm: float | None = None  # None: each actuator's peak; else min(peak, this)
    torque_speed: bool = True  # the actuators' torque-speed envelope
    friction_coefficient: float = 0.8
    friction_use: float = 0.8  # the cone actually used: a margin for the simulator's paw
    joint_limit_margin_rad: float = 0.0
    zero_force_liftoff: bool = True  # a lifting contact's force zero over its last interval


@dataclass
class PhaseVariables:
    """The decision variables (and derived expressions) of one phase."""

    spec: ContactPhase
    index: int
    duration: ca.MX
    q: ca.MX  # nq x (N+1), first column shared with the previous phase
    v: ca.MX  # nv x (N+1)
    tau: ca.MX  # na x N (per interval)
    lam: ca.MX  # nc x N, in units of the robot's weight
    force: ca.MX  # 3 n_active x N, in units of the robot's weight
    t0: ca.MX  # start time
    v_mid: ca.MX = None
    impulse: ca.MX | None = None  # touchdown impulses at the phase's start (N s)
    v_minus: ca.MX | None = None  # velocity before the touchdown impact
    extras: dict = field(default_factory=dict)

    @property
    def knots(self) -> int:
        return self.spec.knots

    @property
    def step(self) -> ca.MX:
        return self.duration / self.spec.knots

    def knot_times(self) -> ca.MX:
        return self.t0 + self.step * ca.DM(np.arange(self.knots + 1)).T


def check_initial_state(fns: ContactFunctions, first: ContactPhase, q0: np.ndarray, tol=1e-6):
    """Raise ValueError unless q0 closes the loops and puts the first phase's contacts on the
    ground (their spheres touching z = 0) and every other contact above it."""
    if q0.shape != (fns.nq,) or not np.all(np.isfinite(q0)):
        raise ValueError(f"q0 must be {fns.nq} finite numbers, got shape {q0.shape}")
    if fns.nc:
        r = float(np.max(np.abs(np.asarray(fns.closure(q0)))))
        if r > tol:
            raise ValueError(f"q0 does not close the loops (residual {r:.3g} m)")
    z = np.asarray(fns.contact_position(q0)).reshape(-1, 3)[:, 2]
    for c, zc in zip(fns.contacts, z, strict=True):
        low = zc - c.radius_m
        if c.name in first.contacts and abs(low) > tol:
            raise ValueError(f"contact {c.name!r} is {low:.3g} m above the ground at q0, not on it")
        if c.name not in first.contacts and low < -tol:
            raise ValueError(f"contact {c.name!r} is {-low:.3g} m below the ground at q0")


class SequenceTranscription:
    """Variables, dynamics and limits of a contact sequence; terms add costs on top."""

    def __init__(
        self,
        fns: ContactFunctions,
        phases: list[ContactPhase],
        q0: np.ndarray,
        v0: np.ndarray | None = None,
        limits: SequenceLimits | None = None,
    ) -> None:
        check_sequence(phases, list(fns.contact_index))
        check_initial_state(fns, phases[0], np.asarray(q0, dtype=float))
        self.fns, self.specs = fns, list(phases)
        self.limits = limits or SequenceLimits()
        self.q0 = np.asarray(q0, dtype=float)
        self.v0 = np.zeros(fns.nv) if v0 is None else np.asarray(v0, dtype=float)
        self.opti = ca.Opti()
        self.blocks: list[KnotBlock] = []  # rows whose derivatives are built knot by knot
        self.phases: list[PhaseVariables] = []
        self.torque_bounds = self._torque_bounds()
        t0 = ca.MX(0.0)
        for i, spec in enumerate(self.specs):
            ph = self._variables(i, spec, t0)
            self.phases.append(ph)
            t0 = t0 + ph.duration
        for ph in self.phases:
            self._dynamics(ph)
            self._contacts(ph)
            self._limits(ph)

    # ------------------------------------------------------------------ variables
    def _torque_bounds(self) -> np.ndarray:
        peak = np.array([a.peak_torque_nm for a in self.fns.actuators])
        lim = self.limits.torque_limit_nm
        if lim is not None:
            if not lim > 0.0:
                raise ValueError(f"torque_limit_nm must be > 0, got {lim}")
            peak = np.minimum(peak, lim)
        return peak

    def _variables(self, i: int, spec: ContactPhase, t0) -> PhaseVariables:
        f, opti, n = self.fns, self.opti, spec.knots
        duration = opti.variable()
        opti.subject_to(opti.bounded(spec.min_duration_s, duration, spec.max_duration_s))
        if i == 0:
            q_first, v_first = ca.DM(self.q0), ca.DM(self.v0)
        else:
            prev = self.phases[-1]
            q_first, v_first = prev.q[:, -1], prev.v[:, -1]
        q = ca.horzcat(q_first, opti.variable(f.nq, n))
        new = [c for c in spec.contacts if i > 0 and c not in self.specs[i - 1].contacts]
        impulse = v_minus = None
        if new:  # touchdown: the velocity after the impact is a variable
            v_plus = opti.variable(f.nv)
            impulse = opti.variable(3 * len(spec.contacts) + f.nc)
            v_minus, v_first = v_first, v_plus
        v = ca.horzcat(v_first, opti.variable(f.nv, n))
        ph = PhaseVariables(
            spec=spec,
            index=i,
            duration=duration,
            q=q,
            v=v,
            tau=opti.variable(f.na, n),
            lam=opti.variable(f.nc, n) if f.nc else ca.MX(0, n),
            force=opti.variable(3 * len(spec.contacts), n) if spec.contacts else ca.MX(0, n),
            t0=t0,
            impulse=impulse,
            v_minus=v_minus,
        )
        ph.v_mid = 0.5 * (v[:, :-1] + v[:, 1:])
        rows = tuple(range(f.nq))
        if spec.flight:  # the base's translations follow the COM's parabola instead
            rows = tuple(r for r in rows if r not in f.translation_q)
        step = f.midpoint_step(rows)
        add_knot_block(opti, self.blocks, step, (q[:, :-1], q[:, 1:], v[:, :-1], v[:, 1:], ph.step))
        return ph

    def full_force(self, ph: PhaseVariables) -> ca.MX:
        """3 n_contacts x N world forces (N) of every contact, zero where inactive."""
        f = self.fns
        rows = []
        active = {c: j for j, c in enumerate(ph.spec.contacts)}
        for c in f.contacts:
            j = active.get(c.name)
            rows.append(
                f.weight_n * ph.force[3 * j : 3 * j + 3, :] if j is not None else ca.MX.zeros(3, ph.knots)
            )
        return ca.vertcat(*rows)

    # ------------------------------------------------------------------ dynamics
    def _dynamics(self, ph: PhaseVariables) -> None:
        f, opti = self.fns, self.opti
        rows = None
        if ph.spec.flight and f.base_nv:
            rows = tuple(range(f.base_nv, f.nv))
            self._flight_momentum(ph)
        inputs = (ph.q[:, :-1], ph.v[:, :-1], ph.v[:, 1:], ph.step, ph.tau, ph.lam, self.full_force(ph))
        add_knot_block(opti, self.blocks, f.midpoint_residual(rows), inputs)
        if f.nc:
            add_knot_block(opti, self.blocks, f.closure, (ph.q[:, 1:],))
        if ph.impulse is not None:
            self._impact(ph)

    def _flight_momentum(self, ph: PhaseVariables) -> None:
        """At every knot: the COM on the parabola of its take-off state (these rows replace the
        base translations' configuration updates), its velocity that of the take-off minus
        g t, the angular momentum about the COM that of the take-off (along the directions the
        base moves in)."""
        n = ph.knots
        inputs = (ph.q[:, 1:], ph.v[:, 1:], ph.q[:, 0], ph.v[:, 0], ph.step, ca.DM(np.arange(1, n + 1)).T)
        add_knot_block(self.opti, self.blocks, self.fns.flight_invariants(), inputs)

    def _impact(self, ph: PhaseVariables) -> None:
        """Plastic touchdown at the phase's first knot (see the module docstring)."""
        f, opti = self.fns, self.opti
        q = ph.q[:, 0]
        rows = f.contact_rows(ph.spec.contacts)
        jp = f.contact_jacobian(q)[rows, :]
        jac = ca.vertcat(jp, f.closure_jacobian(q)) if f.nc else jp
        dv = ph.v[:, 0] - ph.v_minus
        opti.subject_to(
            (ca.mtimes(f.mass_matrix(q), dv) - ca.mtimes(jac.T, ph.impulse)) / f.total_mass_kg == 0
        )
        opti.subject_to(ca.mtimes(jac, ph.v[:, 0]) == 0)
        self._cone(ph.impulse[: 3 * len(ph.spec.contacts)])

    # ------------------------------------------------------------------ contacts and limits
    def _cone(self, force: ca.MX) -> None:
        mu = self.limits.friction_coefficient * self.limits.friction_use
        fx, fy, fz = force[0::3, :], force[1::3, :], force[2::3, :]
        opti = self.opti
        opti.subject_to(ca.vec(fz) >= 0)
        for ft in (fx, fy):
            opti.subject_to(ca.vec(ft - mu * fz) <= 0)
            opti.subject_to(ca.vec(-ft - mu * fz) <= 0)

    def _contacts(self, ph: PhaseVariables) -> None:
        f, opti, n = self.fns, self.opti, ph.knots
        before, after = self.adjacent_contacts(ph)
        for c in f.contacts:
            r = f.contact_rows([c.name])
            if c.name in ph.spec.contacts:  # on the ground where the phase starts, no slip
                if c.name not in before:  # a touchdown (the first phase's q0 is checked)
                    opti.subject_to(f.contact_position(ph.q[:, 0])[r[2]] == c.radius_m)
                add_knot_block(opti, self.blocks, f.contact_offset(tuple(r)), (ph.q[:, 1:], ph.q[:, 0]))
            else:
                # above the ground; at a touchdown's knot the next phase's equality holds
                # instead (an inequality that an equality keeps active has no interior, and
                # IPOPT's multipliers of the pair grew without bound there)
                last = n if c.name in after else n + 1
                if last > 1:
                    add_knot_block(opti, self.blocks, f.contact_height(r[2]), (ph.q[:, 1:last],),
                                   lower=c.radius_m, upper=ca.inf)
        if ph.spec.contacts:
            self._cone(ph.force)
        if self.limits.zero_force_liftoff and ph.index + 1 < len(self.specs):  # lift-off
            for j, name in enumerate(ph.spec.contacts):
                if name not in after:
                    opti.subject_to(ph.force[3 * j + 2, -1] == 0)

    def _limits(self, ph: PhaseVariables) -> None:
        f, opti, lim = self.fns, self.opti, self.limits
        bound = ca.repmat(ca.DM(self.torque_bounds), 1, ph.knots)
        opti.subject_to(opti.bounded(-ca.vec(bound), ca.vec(ph.tau), ca.vec(bound)))
        for i, act in enumerate(f.actuators):
            w0 = act.no_load_speed_rad_s
            for w in (ph.v[act.idx_v, :-1], ph.v[act.idx_v, 1:]):  # both ends of the interval
                if lim.torque_speed and act.tapered:
                    k = act.peak_torque_nm / (w0 - act.full_torque_speed_rad_s)
                    opti.subject_to(ph.tau[i, :] <= k * (w0 - w))
                    opti.subject_to(-ph.tau[i, :] <= k * (w0 + w))
                else:
                    opti.subject_to(opti.bounded(-w0, w, w0))
        joints = list(range(f.base_nv, f.nv))
        if ph.spec.max_joint_accel is not None:
            acc = (ph.v[joints, 1:] - ph.v[joints, :-1]) / ph.step
            opti.subject_to(opti.bounded(-1.0, ca.vec(acc) / ph.spec.max_joint_accel, 1.0))
        if ph.spec.max_joint_speed is not None:
            w = ph.spec.max_joint_speed
            opti.subject_to(opti.bounded(-w, ca.vec(ph.v[joints, 1:]), w))
        m = lim.joint_limit_margin_rad
        for jl in f.robot.joint_limits.values():
            lo, hi = jl.lower + m, jl.upper - m
            if not (math.isfinite(lo) and math.isfinite(hi)) or hi - lo > 100.0:
                continue  # an unbounded joint (a base rail, a continuous wheel)
            opti.subject_to(opti.bounded(lo, ph.q[jl.idx_q, 1:], hi))

    # ------------------------------------------------------------------ views for terms
    def adjacent_contacts(self, ph: PhaseVariables) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """The contacts of the phases before and after `ph` (the first phase's own before it:
        its start is checked on the ground; none after the last)."""
        before = self.specs[ph.index - 1].contacts if ph.index > 0 else ph.spec.contacts
        after = self.specs[ph.index + 1].contacts if ph.index + 1 < len(self.specs) else ()
        return before, after

    def phase(self, name: str | None) -> PhaseVariables:
        """The phase named `name`; None: the last phase."""
        if name is None:
            return self.phases[-1]
        for ph in self.phases:
            if ph.spec.name == name:
                return ph
        raise KeyError(f"no phase {name!r} (phases: {[p.spec.name for p in self.phases]})")

    def last_flight(self) -> PhaseVariables:
        flights = [ph for ph in self.phases if ph.spec.flight]
        if not flights:
            raise ValueError("the sequence has no flight phase")
        return flights[-1]

    @property
    def total_duration(self) -> ca.MX:
        return sum(ph.duration for ph in self.phases)
