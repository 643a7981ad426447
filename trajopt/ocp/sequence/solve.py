"""A contact-sequence problem for any robot, its initial guess, its IPOPT solve and result.

`SequenceProblem` is declarative (bioptim's style): a robot, a gravity, a list of phases, a
list of terms and the limits. `solve` transcribes it, seeds it, runs IPOPT (MUMPS) and returns
a `SequenceResult` with the knots, every term's value, IPOPT's status and the energy audit. A
solve that did not converge says so (`success` False, its status); callers must not save it
as a success.

A problem whose cost is hard to start from the static guess (the electrical energy without
regeneration: a motor's braking is free, so its torque is undetermined there and IPOPT, from a
robot standing still, ran to the iteration limit even on one vertical jump) names smooth
`seed_costs`: `solve` first solves the same constraints with those costs (copper losses, a sum
of squares) and starts the problem's own cost from that optimum. Both stages are reported.
"""

from __future__ import annotations

import os
import shutil
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.model.posture import nominal_configuration
from trajopt.model.robot import RobotModel
from trajopt.ocp.sequence.derivatives import structured_nlp
from trajopt.ocp.sequence.functions import ContactFunctions, Losses
from trajopt.ocp.sequence.phases import ContactPhase
from trajopt.ocp.sequence.terms import Term, add_terms
from trajopt.ocp.sequence.transcription import SequenceLimits, SequenceTranscription
from trajopt.units import gravity_m_s2

CONVERGED = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


@dataclass
class SequenceProblem:
    """What to solve: robot, gravity, phases, terms, limits; q0 None = the nominal stance."""

    robot: RobotModel
    phases: list[ContactPhase]
    terms: list[Term]
    gravity: str | float = "earth"
    limits: SequenceLimits = field(default_factory=SequenceLimits)
    q0: np.ndarray | None = None
    losses: Losses | None = None
    name: str = "sequence"
    takeoff_speed_guess_m_s: float = 2.0
    heading_deg: float = 0.0
    takeoff_angle_guess_deg: float = 0.0
    seed_costs: tuple[Term, ...] = ()  # solved first (same constraints); its optimum seeds the cost
    # the seed lets lifting contacts go with load (a continuation: from a cold start, the three
    # hops' zero-force lift-offs led IPOPT to a local optimum far above the one it reaches from
    # the released solution, problems/hop_study.py)
    seed_releases_liftoff: bool = False

    @property
    def gravity_m_s2(self) -> float:
        return gravity_m_s2(self.gravity)

    def initial_q(self) -> np.ndarray:
        return nominal_configuration(self.robot) if self.q0 is None else np.asarray(self.q0, float)

    def seed_problem(self) -> SequenceProblem:
        """The same phases, variables and constraints with `seed_costs` in place of the costs
        (the problem's own costs kept at weight 0, so that the two NLPs have the same
        variables)."""
        from dataclasses import replace

        own = [replace(t, weight=0.0) if t.is_cost else t for t in self.terms]
        seeds = [replace(t, label=f"seed_{t.key}") for t in self.seed_costs]
        limits = replace(self.limits, zero_force_liftoff=False) if self.seed_releases_liftoff else self.limits
        return replace(self, terms=[*own, *seeds], seed_costs=(), name=f"{self.name}_seed", limits=limits)


@dataclass
class PhaseResult:
    name: str
    contacts: tuple[str, ...]
    t: np.ndarray  # knot times (N+1)
    q: np.ndarray  # (N+1, nq)
    v: np.ndarray  # (N+1, nv)
    tau: np.ndarray  # (N, na)
    force: np.ndarray  # (N, n_contacts, 3) world forces (N), zero where inactive
    v_minus: np.ndarray | None  # velocity before a touchdown impact at the phase's start


@dataclass
class SequenceResult:
    """Knots of every phase, term values, IPOPT's status and timing."""

    problem: SequenceProblem
    phases: list[PhaseResult]
    terms: dict[str, float]
    status: str
    success: bool
    iterations: int
    solve_time_s: float
    wall_time_s: float
    x: np.ndarray  # the NLP's primal solution (a warm start)
    stages: list[dict] = field(default_factory=list)  # each IPOPT run: problem, status, iterations, time

    def phase(self, name: str) -> PhaseResult:
        for ph in self.phases:
            if ph.name == name:
                return ph
        raise KeyError(f"no phase {name!r}")


# ----------------------------------------------------------------------------- guess
def static_support(fns: ContactFunctions, q: np.ndarray, contacts) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(tau, lam, f) holding the robot still at q on `contacts`: the least-norm solution of
    g(q) = S^T tau + J_c^T lam + J_p^T f (forces and lam in units of the weight)."""
    g = np.asarray(fns.residual(q, np.zeros(fns.nv), np.zeros(fns.nv), np.zeros(fns.na),
                                np.zeros(fns.nc), np.zeros(3 * fns.n_contacts))).ravel()
    w = fns.weight_n
    blocks = [fns.selection.T]
    if fns.nc:
        blocks.append(w * np.asarray(fns.closure_jacobian(q)).T)
    rows = fns.contact_rows(contacts)
    if rows:
        blocks.append(w * np.asarray(fns.contact_jacobian(q))[rows, :].T)
    A = np.hstack(blocks)
    x = np.linalg.lstsq(A, g, rcond=None)[0]
    na, nc = fns.na, fns.nc
    return x[:na], x[na : na + nc], x[na + nc :]


def _ballistic_guess(tr: SequenceTranscription, problem: SequenceProblem) -> None:
    """Every knot at q0 (flights: the base on a parabola from the take-off speed guess),
    velocities zero (flights: the base's), stance torques and forces holding the robot still
    at q0, durations mid-range."""
    from trajopt.model.posture import vertical_base_index

    f, opti = tr.fns, tr.opti
    q0 = tr.q0
    g = f.gravity_m_s2
    speed = problem.takeoff_speed_guess_m_s
    angle = np.radians(problem.takeoff_angle_guess_deg)
    psi = np.radians(problem.heading_deg)
    vel = speed * np.array([np.sin(angle) * np.cos(psi), np.sin(angle) * np.sin(psi), np.cos(angle)])
    free = f.base == "free_flyer"
    iz = vertical_base_index(f.robot)
    offset = np.zeros(3)
    for ph in tr.phases:
        spec = ph.spec
        ends_on_ground = ph.index + 1 < len(tr.phases)
        if spec.flight:
            t_f = (2.0 if ends_on_ground else 1.0) * vel[2] / g
            duration = float(np.clip(t_f, spec.min_duration_s, spec.max_duration_s))
        else:
            duration = float(np.clip(0.3, spec.min_duration_s, spec.max_duration_s))
        opti.set_initial(ph.duration, duration)
        t = np.linspace(0.0, duration, spec.knots + 1)
        q = np.tile(q0, (spec.knots + 1, 1))
        v = np.zeros((spec.knots + 1, f.nv))
        if free:
            q[:, :3] += offset
        if spec.flight and iz is not None:
            rise = vel[2] * t - 0.5 * g * t**2
            if free:
                q[:, :3] += np.outer(t, [vel[0], vel[1], 0.0])
                q[:, 2] += rise
                rot = _quat_matrix(q0[3:7])
                v[:, :3] = (vel + np.outer(t, [0, 0, -g])) @ rot  # local frame
                if ends_on_ground:
                    offset = offset + np.array([vel[0], vel[1], 0.0]) * duration
            else:
                q[:, iz] += np.maximum(rise, 0.0)
                v[:, iz] = vel[2] - g * t
        pushes = not spec.flight and ends_on_ground and tr.phases[ph.index + 1].spec.flight
        if pushes and iz is not None:  # a push: the base reaches the take-off velocity guess
            ramp = np.linspace(0.0, 1.0, spec.knots + 1)[:, None]
            if free:
                v[:, :3] = ramp * (vel @ _quat_matrix(q0[3:7]))
            else:
                v[:, iz] = ramp[:, 0] * vel[2]
        opti.set_initial(ph.q[:, 1:], q[1:].T)
        opti.set_initial(ph.v[:, 1:], v[1:].T)
        if ph.impulse is not None:
            opti.set_initial(ph.v[:, 0], v[0])
        tau, lam, force = static_support(f, q0, spec.contacts)
        opti.set_initial(ph.tau, np.tile(tau, (spec.knots, 1)).T)
        if f.nc:
            opti.set_initial(ph.lam, np.tile(lam, (spec.knots, 1)).T)
        if spec.contacts:
            opti.set_initial(ph.force, np.tile(force, (spec.knots, 1)).T)


def _quat_matrix(quat: np.ndarray) -> np.ndarray:
    import pinocchio as pin

    return pin.Quaternion(np.asarray(quat, float)).toRotationMatrix()


def ipopt_options(max_iter: int, verbose: bool) -> tuple[dict, dict]:
    # Variables' bounds (torques, joint ranges) go to IPOPT as bounds, not as general rows.
    plugin = {"expand": True, "print_time": verbose, "record_time": True,
              "detect_simple_bounds": True}
    solver = {
        "max_iter": max_iter,
        "print_level": 5 if verbose else 0,
        "sb": "yes",
        "tol": 1e-6,
        "acceptable_tol": 1e-4,
        "acceptable_iter": 0,  # no early stop at a merely acceptable point: it can be no jump
        "mu_strategy": "adaptive",
        "linear_solver": "mumps",
        "mumps_pivot_order": 2,  # AMF
        "nlp_scaling_method": "gradient-based",
    }
    return plugin, solver


def compile_min_nodes() -> int | None:
    """Knot derivatives this large (SX nodes) are compiled to C when gcc is on the PATH: a
    12-motor free flyer's Hessian evaluates ~15x faster compiled; a small robot's is not worth
    the compiler's seconds. `TRAJOPT_COMPILE=0` turns compiling off."""
    if os.environ.get("TRAJOPT_COMPILE", "1") == "0" or shutil.which("gcc") is None:
        return None
    return 20_000


def run_ipopt(tr: SequenceTranscription, max_iter: int, verbose: bool) -> tuple[np.ndarray, dict]:
    """IPOPT on the transcription's NLP, its knot blocks differentiated knot by knot
    (trajopt.ocp.sequence.derivatives); the initial point is the Opti's. Returns (x, stats)."""
    nlp = structured_nlp(tr.opti, tr.blocks, compile_min_nodes())
    plugin, solver = ipopt_options(max_iter, verbose)
    plugin.pop("detect_simple_bounds")  # done by structured_nlp, before its derivatives
    ipopt = ca.nlpsol("sequence", "ipopt", nlp.nlp, {**plugin, **nlp.options, "ipopt": solver})
    x0 = np.asarray(tr.opti.value(tr.opti.x, tr.opti.initial()), float).ravel()
    sol = ipopt(x0=x0, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
    return np.asarray(sol["x"]).ravel(), ipopt.stats()


# ----------------------------------------------------------------------------- solve
def build(problem: SequenceProblem) -> tuple[SequenceTranscription, dict[str, ca.MX]]:
    """The transcription of `problem` with its terms added and the initial guess set."""
    robot = problem.robot
    fns = ContactFunctions(robot, problem.gravity_m_s2, problem.losses)
    tr = SequenceTranscription(fns, problem.phases, problem.initial_q(), limits=problem.limits)
    exprs = add_terms(tr, problem.terms)
    _ballistic_guess(tr, problem)
    return tr, exprs


def solve(
    problem: SequenceProblem,
    max_iter: int = 1000,
    verbose: bool = False,
    warm_start: SequenceResult | None = None,
) -> SequenceResult:
    """Transcribe, seed (or warm-start from a result of the same problem shape), solve.

    With `seed_costs` and no warm start, the seed problem is solved first and starts this one
    (its status is in `stages`; `iterations` and `solve_time_s` are the sum of both runs,
    `status` and `success` this problem's own)."""
    if problem.seed_costs and warm_start is None:
        seed = solve(problem.seed_problem(), max_iter, verbose)
        result = _solve_once(problem, max_iter, verbose, seed)
        result.stages = seed.stages + result.stages
        result.iterations += seed.iterations
        result.solve_time_s += seed.solve_time_s
        result.wall_time_s += seed.wall_time_s
        return result
    return _solve_once(problem, max_iter, verbose, warm_start)


def _solve_once(problem: SequenceProblem, max_iter: int, verbose: bool, warm_start) -> SequenceResult:
    start = time.perf_counter()
    tr, exprs = build(problem)
    if warm_start is not None:
        if warm_start.x.size != tr.opti.nx:
            raise ValueError(
                f"warm start of {warm_start.x.size} variables for a problem of {tr.opti.nx}: "
                "not the same problem shape"
            )
        tr.opti.set_initial(tr.opti.x, warm_start.x)
    x, stats = run_ipopt(tr, max_iter, verbose)
    status = str(stats.get("return_status", "unknown"))
    success = bool(stats.get("success", False)) and status in CONVERGED
    tr.opti.set_initial(tr.opti.x, x)

    def value(expr):
        return tr.opti.value(expr, tr.opti.initial())

    phases = []
    for ph in tr.phases:
        n = ph.knots
        force = np.asarray(value(tr.full_force(ph))).reshape(-1, n) if n else np.zeros((0, 0))
        phases.append(
            PhaseResult(
                name=ph.spec.name,
                contacts=ph.spec.contacts,
                t=np.asarray(value(ph.knot_times())).ravel(),
                q=np.asarray(value(ph.q)).T,
                v=np.asarray(value(ph.v)).T,
                tau=np.atleast_2d(np.asarray(value(ph.tau)).reshape(-1, n)).T,
                force=force.reshape(tr.fns.n_contacts, 3, n).transpose(2, 0, 1),
                v_minus=None if ph.v_minus is None else np.asarray(value(ph.v_minus)).ravel(),
            )
        )
    terms = {}
    for name, expr in exprs.items():
        val = np.asarray(value(expr)).ravel()
        terms[name] = float(val[0]) if val.size == 1 else float(np.min(val))
    return SequenceResult(
        problem=problem,
        phases=phases,
        terms=terms,
        status=status,
        success=success,
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=float(stats["t_wall_total"]),  # recorded: plugin option record_time
        wall_time_s=time.perf_counter() - start,
        x=np.asarray(x).ravel(),
        stages=[{"problem": problem.name, "status": status, "iterations": int(stats.get("iter_count", -1)),
                 "solve_time_s": float(stats["t_wall_total"])}],
    )
