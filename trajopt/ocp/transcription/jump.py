"""`JumpTranscription`: the NLP of a `JumpProblem` (CasADi Opti, solved by IPOPT), assembled
phase by phase from the builders of this package.

A stance (`stance_phase`: its variables, scheme, contact and start), then the flight (its
closed form from the stance's last knot, and, transcribed, its knots to touchdown:
`transcribed_flight`, `flight.flight_touchdown`), then a landing (`landing.landing_phase`),
then the cost (`cost.objective`). Each phase shares its first knot with the previous one's
last. The variables and rows are created in the order of this assembly, which the committed
results were solved with: on these multimodal NLPs IPOPT's path, and so the local optimum,
depends on it.
"""

from __future__ import annotations

import math

import casadi as ca
import numpy as np

from trajopt.model.convention import NOMINAL_THETA
from trajopt.model.robot import RobotModel
from trajopt.ocp.phases import Flight, Stance
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.robot_functions import RobotFunctions
from trajopt.ocp.transcription import compliant
from trajopt.ocp.transcription.compliant import compliant_stance
from trajopt.ocp.transcription.contact import rigid_stance
from trajopt.ocp.transcription.context import (
    NlpContext,
    new_context,
    problem_robot,
    robot_functions,
    standing_q,
)
from trajopt.ocp.transcription.cost import objective
from trajopt.ocp.transcription.flight import closed_form_flight, flight_ground, flight_touchdown
from trajopt.ocp.transcription.landing import landing_phase
from trajopt.ocp.transcription.schemes import implicit_euler_dynamics, rattle_dynamics
from trajopt.ocp.transcription.variables import (
    PhaseVariables,
    implicit_euler_variables,
    rattle_flight_variables,
    rattle_stance_variables,
)

LEAN_GUESS_S, PUSH_GUESS_S = 0.5, 0.1  # initial guess of a stance with a lean
RELEASE_GUESS_S = 0.1  # initial guess of a transcribed flight's release (Flight.release_knots)
LANDING_SQUAT_DEG = 60.0  # the landing guess squats to this (set_initial_guess, _seed_landing)


def stance_phase(ctx: NlpContext, spec: Stance, expr: dict) -> PhaseVariables:
    """The jump's stance: its variables and scheme (`JumpProblem.scheme`), the paw anchor, the
    rigid or compliant contact from a static start (its statics, `initial_*`, into `expr`),
    the paws starting at x = 0 and (`level_start`) the body level."""
    f, opti = ctx.fns, ctx.opti
    rattle = ctx.problem.scheme == "rattle"
    if rattle:
        stance = rattle_stance_variables(ctx, spec)
    else:
        stance = implicit_euler_variables(ctx, spec, "stance")
    anchor = opti.variable(f.n_paws)
    stance.extras["anchor_x"] = anchor
    (rattle_dynamics if rattle else implicit_euler_dynamics)(ctx, stance)
    # Contact kept with a margin until the lift-off knot: a paw may sit at zero force
    # "on" the ground (rigid: any force; compliant: zero penetration, grazing), which is a
    # hop, a flight this phase does not model (the simulator sees a lift-off, a touchdown).
    # (Each contact keeps the constraint order its committed results were solved with.)
    if ctx.paw is None:
        statics = rigid_stance(ctx, stance, anchor)
    else:  # compliant paws need the RATTLE scheme (JumpProblem checks)
        statics, expr["initial_penetration"] = compliant_stance(ctx, stance, anchor)
    expr.update(statics.named("initial"))
    if "base_x" in f.base_idx:
        opti.subject_to(anchor == 0)  # the jump starts with the paws at x = 0
    if "base_pitch" in f.base_idx and ctx.problem.level_start:  # standing with the body level
        opti.subject_to(stance.q[f.base_idx["base_pitch"], 0] == 0)
    return stance


def transcribed_flight(
    ctx: NlpContext, spec: Flight, previous: PhaseVariables, rattle: bool
) -> PhaseVariables:
    """A transcribed flight from the previous phase's last knot and velocity to touchdown
    (RATTLE, or implicit Euler before a landing), the paws above the ground until then."""
    q0, v0 = previous.q[:, -1], previous.v[:, -1]
    if rattle:
        flight = rattle_flight_variables(ctx, spec, q0, v0)
        rattle_dynamics(ctx, flight)
    else:
        flight = implicit_euler_variables(ctx, spec, "flight", q0, v0)
        implicit_euler_dynamics(ctx, flight)
    flight_ground(ctx, flight)
    return flight


class JumpTranscription:
    """The NLP of a `JumpProblem`: variables, constraints, objective and metric expressions.

    `phases`: the transcribed phases' variables; `expr`: named expressions (metrics, statics,
    the goal); `closed_form_nx`: the variables of the closed-form twin's NLP, this one's
    first (`library.closed_form_twin`, `set_flight_seed`)."""

    def __init__(self, problem: JumpProblem, robot: RobotModel | None = None) -> None:
        ctx = self.ctx = new_context(problem, robot)
        self.problem, self.robot, self.parametric = problem, ctx.robot, ctx.parametric
        self.losses, self.fns, self.numeric_fns = ctx.losses, ctx.fns, ctx.numeric_fns
        self.paw, self.opti, self.design = ctx.paw, ctx.opti, ctx.design
        self.q_nominal_rel = ctx.q_nominal_rel
        self.phases: list[PhaseVariables] = []
        self.expr: dict = {} if ctx.design is None else {"design": ctx.design}
        self.closed_form_nx: int | None = None
        self._build()

    def _build(self) -> None:
        ctx, expr, specs = self.ctx, self.expr, self.problem.phases
        q_start = None
        for i, spec in enumerate(specs):
            ends_jump = i == len(specs) - 1
            if isinstance(spec, Stance):
                ph = stance_phase(ctx, spec, expr)
                q_start = ph.q[:, 0]
            elif isinstance(spec, Flight):
                prev = self.phases[-1]
                # a transcribed flight that ends the jump is RATTLE's, up to the touchdown
                rattle = not spec.closed_form and ends_jump
                expr.update(
                    closed_form_flight(
                        ctx, prev.q[:, -1], prev.v[:, -1], q_start, touchdown=not rattle
                    )
                )
                self.closed_form_nx = self.opti.nx  # the closed-form twin's NLP ends here
                if spec.closed_form:
                    continue
                ph = transcribed_flight(ctx, spec, prev, rattle)
                if ends_jump:
                    apex = expr.get("apex_body_height")
                    expr.update(flight_touchdown(ctx, ph, q_start, apogee=apex))
            else:  # a Landing
                ph, rest = landing_phase(ctx, spec, self.phases[-1])
                expr.update(rest.named("rest"), impact_impulse=ph.extras["impulse"])
            self.phases.append(ph)
        objective(ctx, self.phases, expr)

    @property
    def design_only_x(self) -> list[int]:
        """Entries of the NLP's x that the fixed-design problem lacks (found by sparsity)."""
        x = self.opti.x
        cols = set()
        for var in self.ctx.design_only_vars:
            cols.update(ca.jacobian(ca.vec(var), x).sparsity().get_col())
        return sorted(cols)

    def solved_design(self, value) -> tuple[JumpProblem, RobotModel, RobotFunctions]:
        """The problem, robot and (numeric) functions at the solution's design: the problem
        itself without co-design; with it, the fixed-design problem at the optimal design."""
        if self.design is None:
            return self.problem, self.robot, self.fns
        dv = self.problem.design_variables
        x = np.asarray(value(self.design), dtype=float).ravel()
        problem = self.problem.with_(robot=dv.apply(self.problem.robot, x), design_variables=None)
        robot = problem_robot(problem)
        return problem, robot, robot_functions(problem, robot, self.losses)

    @property
    def g(self) -> float:
        return self.problem.gravity_m_s2

    @property
    def torque_limit(self) -> float:
        return self.problem.limits.torque_limit_nm

    @property
    def static_penetration_m(self) -> float:
        """Compression of each compliant paw under the robot's weight shared by its paws (m)."""
        return compliant.static_penetration_m(self.ctx)

    def contact_mode_rad_s(self, n_postures: int = 6) -> float:
        """Fastest natural frequency of the robot on its compliant paws (rad/s)."""
        return compliant.contact_mode_rad_s(self.ctx, n_postures)

    # ------------------------------------------------------------------ initial guess
    def set_initial_guess(self, duration_s: float | None = None) -> None:
        """Closed-form kinematic guess: thighs open from the squat to the nominal posture."""
        p, f, opti = self.problem, self.numeric_fns, self.opti
        stance = self.phases[0]
        n = stance.knots
        t_s = duration_s or float(np.clip(0.2, *p.stance.duration_s))
        theta0 = min(p.limits.squat_rad, math.radians(110.0))
        lean = p.stance.lean_knots
        if lean:  # a countermovement: the lean squats from standing, the push opens it
            t_lean = float(np.clip(LEAN_GUESS_S, *p.stance.lean_duration_s))
            t_push = PUSH_GUESS_S
            push = p.stance.push_knots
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
        qs = np.column_stack([standing_q(self.robot, f, th) for th in thetas])
        if self.paw is not None:  # standing on the paw compressed by the weight
            qs[f.base_idx["base_z"], :] -= self.static_penetration_m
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
            opti.set_initial(stance.extras["penetration"][:, :-1], self.static_penetration_m)
        last_q, last_v = qs[:, -1], vs[:, -1]
        q_land = standing_q(self.robot, f, math.radians(30.0))
        for ph in self.phases[1:]:
            m = ph.knots
            if ph.kind == "flight":
                # legs held at the take-off posture, the body ballistic, touchdown at the end
                iz = f.base_idx["base_z"]
                vz = last_v[iz]
                t_f = float(np.clip(2 * max(vz, 1.0) / self.g, *p.flight.duration_s))
                tt = np.linspace(0, t_f, m + 1)
                qf = np.repeat(last_q[:, None], m + 1, axis=1)
                qf[iz, :] = last_q[iz] + vz * tt - 0.5 * self.g * tt**2
                qf[iz, -1] = q_land[iz]
                vf = np.zeros_like(qf)
                vf[:, 1:] = np.diff(qf, axis=1) / (t_f / m)
                self.set_flight_duration(ph, tt)
                self._set_knots(ph, qf, vf)
                last_q = qf[:, -1]
            else:
                theta_l = np.linspace(math.radians(30.0), math.radians(LANDING_SQUAT_DEG), m + 1)
                ql = np.column_stack([standing_q(self.robot, f, th) for th in theta_l])
                opti.set_initial(ph.duration, float(np.mean(p.landing.duration_s)))
                self._set_knots(ph, ql, None)
                opti.set_initial(ph.force[1::2, :], f.weight_n / f.n_paws)
        opti.set_initial(self.expr["initial_force"][1::2], f.weight_n / f.n_paws)
        if "q_apex_free" in self.expr:
            opti.set_initial(self.expr["q_apex_free"], self.q_nominal_rel)

    def _set_knots(self, ph: PhaseVariables, q: np.ndarray, v: np.ndarray | None) -> None:
        """Initial knots q (and velocities v, v[:, k+1] the chord from knot k to k+1)."""
        k0 = ph.extras["first_new_knot"]
        self.opti.set_initial(ph.extras["q_new"], q[:, k0:])
        if v is None:
            return
        if ph.extras.get("scheme") == "rattle":
            self.opti.set_initial(ph.extras["chords"], v[:, 1:])
            self.opti.set_initial(ph.extras["v_end"], v[:, -1])
        else:
            self.opti.set_initial(ph.extras["v_new"], v[:, k0:])

    def set_flight_seed(self, closed) -> None:
        """Initial guess from an `OcpResult` of this problem with the closed-form flight
        (`Flight()`, and no Landing): its values for all its variables, which this NLP creates
        first and in the same order (the stance, its contact and the closed-form apex; checked
        by their count, `closed_form_nx`), the transcribed flight's knots sampled from its
        interpolated closed-form flight (the legs blend to the apex posture, the body turns at
        L / I). With a Landing (an implicit-Euler flight) the flight's torques by inverse
        dynamics and the landing from the sampled touchdown (`_seed_landing`); a flight that
        ends the jump keeps `set_initial_guess`'s torques and forces."""
        p = self.problem
        if len(self.phases) < 2 or self.phases[1].kind != "flight":
            raise ValueError(
                f"{p.name}: a flight seed needs a transcribed flight (Flight(knots=N))"
            )
        flight = self.phases[1]
        x_closed = np.asarray(closed.raw["x"], dtype=float).ravel()
        twin = closed.problem
        if (
            not twin.flight.closed_form
            or twin.stance != p.stance
            or x_closed.size != self.closed_form_nx
        ):
            raise ValueError(
                f"{p.name}: the flight seed must be a solution of the same problem with the "
                f"closed-form flight and the same stance ({self.closed_form_nx} variables), got "
                f"{twin.name} with {[type(ph).__name__ for ph in twin.phases]} and "
                f"{x_closed.size} variables"
            )
        x = np.asarray(self.opti.debug.value(self.opti.x, self.opti.initial())).ravel()
        x[: x_closed.size] = x_closed
        self.opti.set_initial(self.opti.x, x)
        traj, n_s = closed.trajectory, twin.stance.knots
        t0, t1 = float(traj.t[n_s]), float(traj.events["touchdown"])
        spec = self.problem.flight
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
        vf = self._set_flight_knots(flight, grid, qf)
        if p.landing is not None:
            self._inverse_dynamics_guess(flight, qf, vf, t1 - t0)
            self._seed_landing(qf[:, -1], vf[:, -1])

    def _seed_landing(self, q_touchdown: np.ndarray, v_minus: np.ndarray) -> None:
        """The landing's guess from the seeded touchdown (q_touchdown, v_minus): the plastic
        impact's v+ and impulses (the impulse map solved at the guess), then the body braked
        from v+ at a constant rate with the paw where it touched down, over the time it takes
        to stop within LANDING_SQUAT_DEG (at least the shortest landing); the torques and
        forces of every knot and of the rest by inverse dynamics (`_least_forces`)."""
        f, opti, landing = self.numeric_fns, self.opti, self.phases[2]
        m = np.asarray(f.mass_matrix(q_touchdown))
        jc = np.asarray(f.closure_jacobian(q_touchdown)).reshape(f.nc, f.nv)
        jp = np.asarray(f.paw_jacobian(q_touchdown))
        jp = jp[[r for i in range(f.n_paws) for r in (3 * i, 3 * i + 2)]]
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
        thetas = np.linspace(theta_td, self.problem.limits.squat_rad, 41)
        postures = np.column_stack([standing_q(self.robot, f, th) for th in thetas])
        for name in ("base_x", "base_z"):  # the paw where the seeded flight puts it down
            if name in f.base_idx:
                i = f.base_idx[name]
                postures[i, :] += q_touchdown[i] - postures[i, 0]
        iz = f.base_idx["base_z"]
        z0, vz0 = postures[iz, 0], min(v_plus[iz], -1e-3)
        squat_z = float(np.interp(-math.radians(LANDING_SQUAT_DEG), -thetas, postures[iz]))
        duration = float(np.clip(2.0 * (z0 - squat_z) / -vz0, *self.problem.landing.duration_s))
        # braked at a constant rate over the duration (the last chord is not zero: a guess
        # with q_N = q_N-1 would satisfy the landing's dependent rows exactly: rest v_N = 0,
        # closures and anchor at both knots)
        t = np.linspace(0.0, duration, landing.knots + 1)
        z = np.maximum(z0 + vz0 * t - 0.5 * vz0 / duration * t**2, postures[iz, -1])
        ql = np.column_stack(
            [
                [np.interp(zk, postures[iz, ::-1], postures[i, ::-1]) for i in range(f.nq)]
                for zk in z
            ]
        )
        ql[:, 0] = q_touchdown
        vl = np.zeros_like(ql)
        vl[:, 0] = v_plus
        vl[:, 1:] = np.diff(ql, axis=1) / (duration / landing.knots)
        opti.set_initial(landing.duration, duration)
        self._set_knots(landing, ql, vl)
        self._inverse_dynamics_guess(landing, ql, vl, duration)
        self._statics_guess(ql[:, -1], "rest")

    def _least_forces(self, q, v, a, force: bool) -> np.ndarray:
        """The least-squares (tau, lam[, paw forces]) of the balance at (q, v, a), in the NLP's
        scaled units (torques / limit, forces / weight): the guess's inverse dynamics."""
        f = self.numeric_fns
        n_f = 2 * f.n_paws
        zeros = [np.zeros(f.na), np.zeros(f.nc), np.zeros(n_f)]
        scales = [self.torque_limit, f.weight_n, f.weight_n]
        r0 = np.asarray(f.dynamics_residual(q, v, a, *zeros)).ravel()
        cols = []
        for block, scale in enumerate(scales[: 3 if force else 2]):
            for i in range(zeros[block].size):
                unit = [z.copy() for z in zeros]
                unit[block][i] = scale
                cols.append(np.asarray(f.dynamics_residual(q, v, a, *unit)).ravel() - r0)
        return np.linalg.lstsq(np.column_stack(cols), -r0, rcond=None)[0]

    def _inverse_dynamics_guess(self, ph, q, v, duration) -> None:
        """Torques, closure and paw forces of an implicit-Euler phase's guess at its knots
        1..N (the torques within the limit)."""
        f, n = self.numeric_fns, ph.knots
        h = duration / n
        stance = ph.force is not None
        sol = np.column_stack(
            [
                self._least_forces(q[:, k], v[:, k], (v[:, k] - v[:, k - 1]) / h, stance)
                for k in range(1, n + 1)
            ]
        )
        self.opti.set_initial(ph.tau, self.torque_limit * np.clip(sol[: f.na], -1.0, 1.0))
        if f.nc:
            self.opti.set_initial(ph.lam, f.weight_n * sol[f.na : f.na + f.nc])
        if stance:
            self.opti.set_initial(ph.force, f.weight_n * sol[f.na + f.nc :])

    def _statics_guess(self, q, name: str) -> None:
        """The static equilibrium's torques and forces at q (`_static`) by least squares."""
        f = self.numeric_fns
        zero = np.zeros(f.nv)
        sol = self._least_forces(q, zero, zero, True)
        self.opti.set_initial(self.expr[f"{name}_tau"], self.torque_limit * sol[: f.na])
        if f.nc:
            self.opti.set_initial(self.expr[f"{name}_lam"], f.weight_n * sol[f.na : f.na + f.nc])
        self.opti.set_initial(self.expr[f"{name}_force"], f.weight_n * sol[f.na + f.nc :])

    def _set_flight_knots(self, flight: PhaseVariables, t: np.ndarray, q: np.ndarray):
        """Initial knots q (nq x N+1) of a transcribed flight at times t, its duration(s) and
        its chords, the knot-to-knot differences; returns the velocities (v[:, k+1] the chord
        from knot k to k+1)."""
        v = np.zeros_like(q)
        v[:, 1:] = np.diff(q, axis=1) / np.diff(t)
        self.set_flight_duration(flight, t - t[0])
        self._set_knots(flight, q, v)
        return v

    def set_flight_duration(self, flight: PhaseVariables, t: np.ndarray) -> None:
        """Initial duration(s) of a transcribed flight whose knots are at times `t` (from 0)."""
        if "release_duration" in flight.extras:
            release = float(t[self.problem.flight.release_knots])
            self.opti.set_initial(flight.extras["release_duration"], release)
            self.opti.set_initial(flight.extras["rest_duration"], float(t[-1]) - release)
        else:
            self.opti.set_initial(flight.duration, float(t[-1]))

    def lean_refined_x(self, coarse) -> np.ndarray:
        """Primal values for this NLP from `coarse`, an `OcpResult` of the same problem with
        fewer lean knots (`Stance.lean_knots`): every variable copied, but the stance's, whose
        lean columns (knots, or intervals at their midpoints) are interpolated onto this lean's
        uniform grid and whose push columns are copied. The lean's optimum hardly moves with
        its resolution, so the fine problem starts next to it (see `library.continuation`)."""
        fine, cp = self.problem, coarse.problem
        l0, l1 = cp.stance.lean_knots, fine.stance.lean_knots
        same_otherwise = cp.with_(phases=(fine.stance, *cp.phases[1:])) == fine
        if not (0 < l0 and 0 < l1 and same_otherwise and cp.design_variables is None):
            raise ValueError(
                f"{fine.name}: a lean refinement needs a solution of the same problem (no design "
                f"variables) at another lean resolution, got lean knots {l0} -> {l1}"
            )
        other = JumpTranscription(cp)
        old_vars = other.opti.advanced.symvar(other.opti.x)
        new_vars = self.opti.advanced.symvar(self.opti.x)
        values = ca.Function("values", [other.opti.x], old_vars)(coarse.raw["x"])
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

    def set_warm_start(self, values: dict[str, np.ndarray]) -> None:
        """Initial guess from a previous solution's raw variable values (same problem shape)."""
        self.opti.set_initial(self.opti.x, values["x"])
        if "lam_g" in values and values["lam_g"].shape[0] == self.opti.lam_g.shape[0]:
            self.opti.set_initial(self.opti.lam_g, values["lam_g"])
