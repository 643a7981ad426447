"""Transcription of a `JumpProblem` into an NLP (CasADi Opti, solved by IPOPT).

Two schemes, both evaluating the constrained dynamics only where the closures and contacts
hold (an explicit step with the position constraints at k+1 lets the constraint forces do
work: the notes' fake 9.8 m jump). Knots q_k satisfy phi(q_k) = 0 (closures, position level)
and, in stance, paw(q_k) = anchor (no slip); h = T / N with the duration T a decision variable.

RATTLE (default for the stance, `scheme="rattle"`): chord velocities u_k = (q_k+1 - q_k) / h;
at every interior knot the Stormer-Verlet (SHAKE) balance

    rnea(q_k, (u_k-1 + u_k) / 2, (u_k - u_k-1) / h) = S^T tau_k + J_c(q_k)^T lam_k
                                                     + J_paw(q_k)^T f_k + tau_spring + tau_loss,

and RATTLE half steps at both ends: from rest at q_0, and to the take-off velocity v_N with
J_c(q_N) v_N = 0, J_paw(q_N) v_N = 0 (the projection whose multipliers are the knot-N
forces). The constraint forces act at a knot between two chords of the constraint manifold,
so their work is O(h^3) per step; the scheme is second order and conserves energy to O(h^2)
instead of damping it. Measured: the energy residue (motor work - losses - energy gained) is
~0.1 % of the motor work at 40 knots, and a near-rigid-contact simulation reproduces the apex
within 0.2 %.

Implicit Euler (`scheme="implicit-euler"`, and always for the flight and landing of a
jump-and-land, whose impulse map takes the knot velocity before it):

    q_k+1 = q_k + h v_k+1,  rnea(q_k+1, v_k+1, (v_k+1 - v_k) / h) = forces at q_k+1.

q_k and q_k+1 both satisfy phi = 0, so J_c(q_k+1) v_k+1 = O(h |v|^2): the constraint work
vanishes with h and the scheme's own error is dissipative (~3 % of the motor work at 40
knots, a 1-2 % lower apex), so the optimiser cannot gain energy from the discretisation.

Both impose the closures at position level only: the velocity level then holds to O(h) (and
exactly at RATTLE's take-off); imposing both at every knot would over-determine the system
without a projection term.

Flight (closed form, `Flight(knots=0)`): after lift-off only gravity acts, so the COM is exactly
ballistic; the body apex is the COM apex minus the COM's height above the body in the apex
posture (the nominal posture by default, as the paper; or a free closed posture). The legs can
move to that posture while the body rises without the paw touching the ground (the leg length
can follow the body's rise), which the apex paw-clearance constraint >= 0 makes possible.
Forward jumps end at touchdown, when the body returns to its nominal standing height; the body
pitch then is bounded (constant angular momentum about the COM, rigid apex posture).

Flight transcribed to touchdown (`Flight(knots=M)` ending the jump): RATTLE from the take-off
knot and velocity (shared with the stance) to a last knot where the paw is on the ground. The
closed form turns a body free in pitch at L / I(q_apex) from lift-off, as if the legs reached
the apex posture at once; in the simulator the legs get there from their take-off speed and
the shape change turns the body further (16-40 deg at touchdown where the closed form says
6.5-20). Transcribed, the legs move under their torque limits and the body turns with them;
the distance and the pitch bound are the touchdown knot's. The legs' rows are RATTLE's; the
base's are replaced by the momentum, conserved exactly (`_flight_momentum`: the COM on the
parabola at the knots, the angular momentum at the chord midpoints): RNEA's base rows at
Verlet's knot velocities are not a discrete conservation law, and legs alternating knot to
knot (a mode the knot velocities do not see) propelled a 30-knot Earth jump to 25 m. Implicit
Euler would drop the ballistic COM by g h T / 2 (8 cm over a 0.7 s flight at 30 knots). The
flight resolves the legs' motion: its first `Flight.release_knots` steps have their own grid
(the legs leave their take-off speed of ~30 rad/s there) and a leg's velocity changes by at
most `Flight.max_velocity_step_rad_s` a step (unresolved, the optimum swung the legs at the
grid's frequency and a simulator tracking it landed up to 15 deg off its pitch).

Landing: a plastic impulse map at touchdown with the closures active,
M (v+ - v-) = J_c^T Lam + J_paw^T Pi, J_c v+ = 0, J_paw v+ = 0, Pi_z >= 0, |Pi_x| <= mu Pi_z,
then a stance phase that ends at rest (v = 0, statically held within the torque limits). At rest
q_N = q_N-1, so the closures, paw anchor and posture limits of knot N would repeat knot N-1's:
dependent rows at every feasible point (multipliers of 1e15, MUMPS reallocating, false points
of infeasibility), left out.

Compliant paw (`paw_contact="compliant"`, the default): the stance paw is the simulator's
(`trajopt.sim.contact`, parameters from the problem's `LossModel.contact`, the single source).
Per paw a penetration delta_k >= 0 at every knot where the stance forces act, with
paw_z(q_k) = r - delta_k; the normal force is the Hunt-Crossley law
f_z = k delta (1 + alpha d(delta)/dt) and the tangential force the elasto-plastic law in its
stick regime, f_x = -k_t (paw_x - anchor) - c_t d(paw_x)/dt, kept inside the friction cone (so
the simulator's paw does not slip either); the rates are the paw velocities J_paw(q_k) v_k at
the scheme's knot velocities (RATTLE: the mean of the adjacent chords). The anchor is the paw's
position at the start (where the simulator anchors its stick spring). Lift-off is the last
knot, where the clipped law's normal force is zero (no penetration left, or the paw rising
faster than 1 / alpha); before it the normal force keeps the stance's margin (a zero-force paw
on the ground would be a hop). The RATTLE end step then projects onto the closures only (the
paw is no constraint). The initial state is a static equilibrium on the compressed paw
(delta_0 = f_z / k, zero tangential deflection). The step h = T / N must resolve the paw's
contact mode (omega h <= CONTACT_MODE_RESOLUTION, omega from the paw's apparent mass), which
bounds the stance to T <= N h_max. The paw's contact work enters the energy audit.
`paw_contact="rigid"` keeps the paw at its anchor on the ground (no-slip, zero penetration).

Lean (`Stance.lean_knots` > 0, forward jumps): the stance has two time grids, the lean's
steps (its own duration variable) then the push's, so a ~1 s preparation costs 40 knots
instead of ~450 steps of 2.2 ms. RATTLE with variable steps: q_k+1 = q_k + h_k u_k and the knot
balance takes acc = (u_k - u_k-1) / ((h_k-1 + h_k) / 2) (the variational integrator of the two
grids; the same scheme where they are equal). On the lean's long steps the paw contact mode
is not resolved, so the lean does not model it: the compliant paw is held where it stands at
the start (compressed by the weight; lean knots 1..L, the junction knot too, whose force acts
over half a lean step) with its force within `Stance.lean_load_fraction` of the weight of the
standing force. The simulator's paw under such a slowly varying load is at most that share of
the static compression (0.5 x 1.5 mm on Mars) from the held one; `residuals` reports the lean's
offset from the compliant law. The push knots obey the compliant law and its step bound.

Smoothing: the tension-only spring is a softplus (`spring_smoothing_m`), Coulomb friction a tanh;
the torque-speed envelope is two linear half-planes per motor: tau <= k (w0 - w),
-tau <= k (w0 + w), k = peak / (w0 - w1), plus |tau| <= limit.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from trajopt.model.convention import NOMINAL_THETA, posture_q
from trajopt.model.olympus import build_robot
from trajopt.model.parametric import ParametricModel
from trajopt.model.robot import RobotModel
from trajopt.ocp.phases import Landing
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.robot_functions import RobotFunctions, joint_losses

POSITIVE_WORK_SMOOTHING_W = 1.0  # softplus width of the positive mechanical power (energy goal)
COPPER_FACTOR = 1.5  # 3-phase PMSM, amplitude-invariant dq currents: P_cu = 1.5 R I_q^2
# Compliant paw: the stance step h resolves the fastest paw-contact mode, omega h <= this.
# Stormer-Verlet is stable for omega h < 2 and shifts the mode's frequency by 1 % at 0.5 and
# 4.7 % at 1; an unresolved contact mode aliases (knot-to-knot alternating forces) and lets the
# optimiser gain from the discretisation: at omega h <= 1 the 40-knot Mars jump found a 0.16 s
# countermovement "worth" +1.7 % that an 80-knot grid does not have (and the simulator not).
CONTACT_MODE_RESOLUTION = 0.5
MIN_PUSH_S = 0.01  # shortest push after a lean (s): keeps its steps away from zero
LEAN_GUESS_S, PUSH_GUESS_S = 0.5, 0.1  # initial guess of a stance with a lean
NOMINAL_HOLD_SHARE = 0.5  # a transcribed flight's share of knots, at its end, held nominal
RELEASE_GUESS_S = 0.1  # initial guess of a transcribed flight's release (Flight.release_knots)
LANDING_SQUAT_DEG = 60.0  # the landing guess squats to this (set_initial_guess, _seed_landing)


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


def standing_q(robot: RobotModel, fns: RobotFunctions, theta_rad: float) -> np.ndarray:
    """Configuration at squat angle theta with the body level and the paw sphere on the ground."""
    q = posture_q(robot, theta_rad)
    paw = np.asarray(fns.paw_position(q)).ravel()
    if "base_z" in fns.base_idx:
        q[fns.base_idx["base_z"]] += fns.paw_radius_m - paw[2]
    if "base_x" in fns.base_idx:
        q[fns.base_idx["base_x"]] -= paw[0]
    return q


def problem_robot(problem: JumpProblem) -> RobotModel:
    """The robot of a problem: its OLYMPUS variant, with the pitch joint fixed for a gantry
    (the simulator's own gantry builder, so both see the same robot)."""
    if problem.lock_pitch:
        from trajopt.sim.protocol import build_sim_robot

        return build_sim_robot(problem.robot, lock_pitch=True)
    return build_robot(problem.robot)


class JumpTranscription:
    """The NLP of a `JumpProblem`: variables, constraints, objective and metric expressions."""

    def __init__(self, problem: JumpProblem, robot: RobotModel | None = None) -> None:
        self.problem = problem
        dv = problem.design_variables
        self.parametric = None if dv is None else ParametricModel(problem.robot, dv)
        if robot is None:
            robot = problem_robot(problem) if dv is None else self.parametric.robot
        self.robot = robot
        self.losses = joint_losses(self.robot, problem.losses)
        self.fns = self._functions(self.robot, self.parametric)
        self.numeric_fns = self.fns  # numbers at the initial design (guesses, statics)
        self.paw = problem.loss_model().contact if problem.paw_contact == "compliant" else None
        self.opti = ca.Opti()
        self.phases: list[PhaseVariables] = []
        self.expr: dict[str, ca.MX] = {}
        self.design = None
        self._design_only_vars: list[ca.MX] = []
        if dv is not None:  # co-design: x = lower + (upper - lower) * s, s in [0, 1]
            lo, hi = np.array(dv.lower), np.array(dv.upper)
            self.design_unit = self._design_only(lambda: self.opti.variable(dv.size))
            self._bounds(0.0, self.design_unit, 1.0)
            self.design = ca.DM(lo) + ca.DM(hi - lo) * self.design_unit
            x0 = dv.values(problem.robot)
            self.opti.set_initial(self.design_unit, (x0 - lo) / (hi - lo))
            self.numeric_fns = self.fns.at(ca.DM(x0))
            self.fns = self.fns.at(self.design)
            self.expr["design"] = self.design
        self._build()

    def _functions(self, robot: RobotModel, parametric=None) -> RobotFunctions:
        p = self.problem
        return RobotFunctions(
            robot,
            p.gravity_m_s2,
            p.spring_smoothing_m,
            p.friction_smoothing_rad_s,
            self.losses,
            design=parametric,
        )

    def _design_only(self, make):
        """Create variables that only the co-design NLP has (see `design_only_x`)."""
        var = make()
        self._design_only_vars.append(var)
        return var

    @property
    def design_only_x(self) -> list[int]:
        """Entries of the NLP's x that the fixed-design problem lacks (found by sparsity)."""
        x = self.opti.x
        cols = set()
        for var in self._design_only_vars:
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
        return problem, robot, self._functions(robot)

    # ------------------------------------------------------------------ helpers
    @property
    def g(self) -> float:
        return self.problem.gravity_m_s2

    def _bounds(self, lo, x, hi):
        self.opti.subject_to(self.opti.bounded(lo, x, hi))

    def _phase(self, spec, kind: str, q0=None, v0=None) -> PhaseVariables:
        """Variables of one phase; `q0`, `v0` share the first knot with the previous phase
        (no duplicate equality constraints, which would make the constraint Jacobian rank
        deficient and IPOPT crawl)."""
        f, opti = self.fns, self.opti
        n = spec.knots
        lo, hi = spec.duration_s
        duration = opti.variable()
        self._bounds(lo, duration, hi)
        q_new = opti.variable(f.nq, n + (q0 is None))
        v_new = opti.variable(f.nv, n + (v0 is None))
        q = q_new if q0 is None else ca.horzcat(q0, q_new)
        v = v_new if v0 is None else ca.horzcat(v0, v_new)
        tau = self.torque_limit * opti.variable(f.na, n)
        lam = f.weight_n * opti.variable(f.nc, n)
        force = f.weight_n * opti.variable(2 * f.n_paws, n) if kind != "flight" else None
        ph = PhaseVariables(spec.name, kind, n, duration, q, v, tau, lam, force)
        ph.extras.update(first_new_knot=0 if q0 is None else 1, q_new=q_new, v_new=v_new)
        return ph

    def _rattle_stance(self, spec) -> PhaseVariables:
        """Stance variables for the RATTLE scheme: knots q_k, chord velocities u_k between
        knots, the take-off velocity v_end; forces and torques at every knot (N + 1)."""
        opti = self.opti
        extras = {}
        if spec.lean_knots:  # two grids: lean steps, then push steps
            lean, push = opti.variable(), opti.variable()
            self._bounds(spec.lean_duration_s[0], lean, spec.lean_duration_s[1])
            self._bounds(MIN_PUSH_S, push, spec.duration_s[1])
            duration = lean + push
            self._bounds(spec.duration_s[0], duration, spec.duration_s[1])
            extras.update(
                lean_duration=lean,
                push_duration=push,
                steps=ca.horzcat(
                    ca.repmat(lean / spec.lean_knots, 1, spec.lean_knots),
                    ca.repmat(push / spec.push_knots, 1, spec.push_knots),
                ),
            )
        else:
            duration = opti.variable()
            self._bounds(spec.duration_s[0], duration, spec.duration_s[1])
        ph = self._rattle_variables(spec, "stance", duration, extras.get("steps"))
        ph.extras.update(extras)
        return ph

    def _rattle_flight(self, spec, q0, v0) -> PhaseVariables:
        """Flight variables for the RATTLE scheme, from the stance's take-off knot q0 and
        velocity v0 (shared, not repeated) to touchdown: the new knots, chords, the touchdown
        velocity; torques and closure forces at every knot. With `Flight.release_knots` two
        grids: the release's steps, then the rest's."""
        opti = self.opti
        extras = {}
        if spec.release_knots:
            release, rest = opti.variable(), opti.variable()
            self._bounds(spec.release_duration_s[0], release, spec.release_duration_s[1])
            self._bounds(0.0, rest, spec.duration_s[1])
            duration = release + rest
            n_rest = spec.knots - spec.release_knots
            extras.update(
                release_duration=release,
                rest_duration=rest,
                steps=ca.horzcat(
                    ca.repmat(release / spec.release_knots, 1, spec.release_knots),
                    ca.repmat(rest / n_rest, 1, n_rest),
                ),
            )
        else:
            duration = opti.variable()
        self._bounds(spec.duration_s[0], duration, spec.duration_s[1])
        ph = self._rattle_variables(spec, "flight", duration, extras.get("steps"), q0, v0)
        ph.extras.update(extras)
        return ph

    def _rattle_variables(self, spec, kind, duration, steps, q0=None, v0=None) -> PhaseVariables:
        """Knots (q0 shared with the previous phase if given), chords, end velocity, and the
        knot torques, closure forces and (stance) paw forces of a RATTLE phase."""
        f, opti = self.fns, self.opti
        n = spec.knots
        q_new = opti.variable(f.nq, n + (q0 is None))
        q = q_new if q0 is None else ca.horzcat(q0, q_new)
        chords = opti.variable(f.nv, n)
        v_end = opti.variable(f.nv)
        if steps is not None:  # Verlet's knot velocity between steps h0 and h1 (see _rattle)
            w0 = ca.repmat(steps[1:] / (steps[:-1] + steps[1:]), f.nv, 1)
            inner = w0 * chords[:, :-1] + (1.0 - w0) * chords[:, 1:]
        else:
            inner = 0.5 * (chords[:, :-1] + chords[:, 1:])
        start = ca.DM.zeros(f.nv, 1) if v0 is None else v0  # a stance starts at rest
        knot_v = ca.horzcat(start, inner, v_end)
        tau = self.torque_limit * opti.variable(f.na, n + 1)
        lam = f.weight_n * opti.variable(f.nc, n + 1)
        force = f.weight_n * opti.variable(2 * f.n_paws, n + 1) if kind == "stance" else None
        ph = PhaseVariables(spec.name, kind, n, duration, q, knot_v, tau, lam, force)
        ph.extras.update(
            first_new_knot=0 if q0 is None else 1,
            q_new=q_new,
            v_new=None,
            chords=chords,
            v_end=v_end,
            scheme="rattle",
        )
        return ph

    def _rattle_dynamics(self, ph: PhaseVariables) -> None:
        """Stormer-Verlet/SHAKE at the interior knots, RATTLE half steps at both ends.

        Interior knot k: rnea(q_k, (u_k-1 + u_k)/2, (u_k - u_k-1)/h) = forces at q_k, with
        q_k+1 = q_k + h u_k and phi(q_k) = 0: the constraint forces act at the knot between
        two chords of the constraint manifold, their work is O(h^3) per step (second order,
        not dissipative). A lean's variable steps: h is (h_k-1 + h_k)/2 and the knot velocity
        Verlet's u_k-1 + (h_k-1 / 2) a_k, the chords weighted h_k : h_k-1 (their plain mean
        would be ~0.3 rad/s off at the knees where the lean's long step meets the push's).
        Start: half step from rest, u_0 = (h/2) a(q_0) (a flight: from the take-off
        velocity, u_0 = v_0 + (h/2) a(q_0)); end: half step to the take-off (touchdown)
        velocity v_end with J_c(q_N) v_end = 0 and, for a stance, J_paw(q_N) v_end = 0 (the
        RATTLE projection; the knot-N forces are its multipliers).
        """
        f, opti = self.fns, self.opti
        n = ph.knots
        stance = ph.kind == "stance"
        q, u, v_end = ph.q, ph.extras["chords"], ph.extras["v_end"]
        if "steps" in ph.extras:  # a lean: variable steps, knot balance over (h_k-1 + h_k) / 2
            h = ph.steps
            h_first, h_last = h[0], h[-1]
            h_knot = ca.repmat(0.5 * (h[:-1] + h[1:]), f.nv, 1)
            opti.subject_to(q[:, 1:] == q[:, :-1] + ca.repmat(h, f.nq, 1) * u)
        else:
            h = h_first = h_last = h_knot = ph.step
            opti.subject_to(q[:, 1:] == q[:, :-1] + h * u)
        v0 = ca.DM.zeros(f.nv, 1) if stance else ph.v[:, 0]
        force = ph.force if stance else ca.DM.zeros(2 * f.n_paws, n + 1)  # a flight: no paw
        res0 = f.dynamics_residual(
            q[:, 0], v0, (u[:, 0] - v0) / (0.5 * h_first), ph.tau[:, 0], ph.lam[:, 0], force[:, 0]
        )
        # Verlet's knot velocities (ph.v); on a uniform grid written as the chords' mean, as
        # the committed uniform-grid results were solved with
        v_mid = ph.v[:, 1:-1] if "steps" in ph.extras else 0.5 * (u[:, :-1] + u[:, 1:])
        acc = (u[:, 1:] - u[:, :-1]) / h_knot
        res = f.dynamics_residual.map(n - 1)(
            q[:, 1:-1], v_mid, acc, ph.tau[:, 1:-1], ph.lam[:, 1:-1], force[:, 1:-1]
        )
        res_n = f.dynamics_residual(
            q[:, -1],
            v_end,
            (v_end - u[:, -1]) / (0.5 * h_last),
            ph.tau[:, -1],
            ph.lam[:, -1],
            force[:, -1],
        )
        if not stance:  # a flight: the base's rows are the momentum's, kept exactly
            legs = [i for i in range(f.nv) if i not in f.base_idx.values()]
            res0, res, res_n = res0[legs], res[legs, :], res_n[legs]
            self._flight_momentum(ph)
            dv = self.problem.flight.max_velocity_step_rad_s
            if dv is not None:  # each step resolves the legs' motion (Flight)
                change = ca.horzcat(
                    2.0 * (u[:, 0] - ph.v[:, 0]), u[:, 1:] - u[:, :-1], 2.0 * (v_end - u[:, -1])
                )
                self._bounds(-1.0, change[legs, :] / dv, 1.0)
        opti.subject_to(ca.vertcat(res0, ca.vec(res), res_n) / f.weight_n == 0)
        lean = self.problem.stance.lean_knots if stance else 0
        if lean:  # the lean is slow: its steps resolve its motion (Stance.lean_max_accel)
            a_max = self.problem.stance.lean_max_accel
            self._bounds(-1.0, ca.horzcat(u[:, 0] / (0.5 * h_first), acc[:, :lean]) / a_max, 1.0)
        if stance and self.paw is None:  # rigid paw: a constraint of the projection too
            jp = f.paw_jacobian(q[:, -1])
            jp_xz = ca.vertcat(*[jp[r, :] for i in range(f.n_paws) for r in (3 * i, 3 * i + 2)])
            opti.subject_to(ca.mtimes(jp_xz, v_end) == 0)
        k0 = ph.extras["first_new_knot"]  # a shared first knot is the previous phase's
        if f.nc:
            opti.subject_to(ca.vec(f.closure.map(n + 1 - k0)(q[:, k0:])) == 0)
            opti.subject_to(ca.mtimes(f.closure_jacobian(q[:, -1]), v_end) == 0)
        self._posture_limits(q[:, k0:])
        self._torque_limits(ph.tau, ph.v)

    def _flight_momentum(self, ph: PhaseVariables) -> None:
        """A flight's momentum conserved exactly, in place of the base rows of its knot
        balances: the COM on the ballistic parabola from the take-off state at every knot
        (and its velocity at touchdown), and the angular momentum about the COM constant at
        every chord's midpoint (L(q_k+1/2, u_k)) and at touchdown. RNEA's base rows at Verlet's
        knot velocities do not conserve momentum: legs alternating knot to knot (a mode the
        knot velocities do not see) propelled a 30-knot Earth jump to 25 m."""
        f, opti, g = self.fns, self.opti, self.g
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
            scale = float(self.numeric_fns.angular_momentum_about_com(self.q_nominal_rel, spin))
            momentum = f.angular_momentum_about_com
            l0 = momentum(q0, v0)
            mid = 0.5 * (q[:, :-1] + q[:, 1:])
            chords = ca.horzcat(*[momentum(mid[:, k], u[:, k]) for k in range(n)])
            opti.subject_to((chords - l0) / scale == 0)
            opti.subject_to((momentum(q[:, -1], v_end) - l0) / scale == 0)

    @property
    def torque_limit(self) -> float:
        return self.problem.limits.torque_limit_nm

    def _dynamics(self, ph: PhaseVariables, at_rest: bool = False) -> None:
        """Implicit Euler. `at_rest`: the phase ends at rest (v_N = 0, imposed by the caller),
        so q_N = q_N-1 and the position-level rows at knot N (closures, limits) repeat knot
        N-1's: they are left out (dependent rows, exactly so at every feasible point)."""
        f = self.fns
        n, h = ph.knots, ph.step
        q, v = ph.q, ph.v
        self.opti.subject_to(q[:, 1:] == q[:, :-1] + h * v[:, 1:])
        force = ph.force if ph.force is not None else ca.MX.zeros(2 * f.n_paws, n)
        acc = (v[:, 1:] - v[:, :-1]) / h
        res = f.dynamics_residual.map(n)(q[:, 1:], v[:, 1:], acc, ph.tau, ph.lam, force)
        self.opti.subject_to(ca.vec(res) / f.weight_n == 0)
        k0 = ph.extras["first_new_knot"]
        k1 = n if at_rest else n + 1  # knots k0 .. k1 - 1 carry the position-level rows
        if f.nc:
            self.opti.subject_to(ca.vec(f.closure.map(k1 - k0)(q[:, k0:k1])) == 0)
        self._posture_limits(q[:, k0:k1])
        self._torque_limits(ph.tau, v[:, 1:])

    def _posture_limits(self, q) -> None:
        """Joint ranges, thigh openings within [min_opening, squat], knee singularity margin."""
        lim, f = self.problem.limits, self.fns
        for jl in self.robot.joint_limits.values():
            if jl.name.startswith("base_"):
                continue
            self._bounds(jl.lower, q[jl.idx_q, :], jl.upper)
        for (i_front, i_rear), (k_front, k_rear) in zip(f.motor_idx, f.knee_idx, strict=True):
            self._bounds(lim.min_opening_rad, -q[i_front, :], lim.squat_rad)
            self._bounds(lim.min_opening_rad, q[i_rear, :], lim.squat_rad)
            m = lim.knee_margin_rad
            self._bounds(m, q[k_front, :], math.pi - m)
            self._bounds(-(math.pi - m), q[k_rear, :], -m)

    def _torque_limits(self, tau, v_end) -> None:
        lim = self.problem.limits
        self._bounds(-self.torque_limit, tau, self.torque_limit)
        if not lim.torque_speed:
            return
        for i, act in enumerate(self.fns.actuators):
            w = v_end[act.idx_v, :]
            w0, w1 = act.no_load_speed_rad_s, act.full_torque_speed_rad_s
            k = act.peak_torque_nm / (w0 - w1)
            self.opti.subject_to(tau[i, :] <= k * (w0 - w))
            self.opti.subject_to(-tau[i, :] <= k * (w0 + w))

    def _contact_cone(self, force) -> None:
        """f_z >= 0 and |f_x| <= mu_used f_z, mu_used = friction_use * friction_coefficient:
        a margin, so the compliant paw of the simulator does not slip where the rigid contact
        of the OCP would sit on the cone's edge."""
        lim = self.problem.limits
        mu = lim.friction_coefficient * lim.friction_use
        fx, fz = force[0::2, :], force[1::2, :]
        self.opti.subject_to(fz >= 0)
        self.opti.subject_to(fx <= mu * fz)
        self.opti.subject_to(-fx <= mu * fz)

    def _anchor(self, q, anchor_x) -> None:
        """Paws fixed on the ground (sphere resting on z = 0) at every knot of q."""
        f = self.fns
        paws = f.paw_position.map(q.shape[1])(q)
        for i in range(f.n_paws):
            self.opti.subject_to(paws[3 * i + 2, :] == f.paw_radius_m)
            self.opti.subject_to(paws[3 * i, :] == anchor_x[i])

    def _compliant_paw_law(self) -> ca.Function:
        """(q, v, delta, anchor) -> (gap, force): the paw height residual paw_z - (r - delta)
        and the simulator's contact force (f_x, f_z) per paw before its clip at f_z = 0, in
        the NLP's scaling (gap in units of the static compression, force in weights). With
        co-design the design vector is a last input."""
        f, c = self.fns, self.paw
        design = [] if self.design is None else [ca.SX.sym("d", self.design.numel())]
        if design:
            f = f.at(design[0])
        q, v = ca.SX.sym("q", f.nq), ca.SX.sym("v", f.nv)
        delta, anchor = ca.SX.sym("delta", f.n_paws), ca.SX.sym("anchor", f.n_paws)
        pos, vel = f.paw_position(q), ca.mtimes(f.paw_jacobian(q), v)
        gap, force = [], []
        for i in range(f.n_paws):
            x, z, vx, vz = pos[3 * i], pos[3 * i + 2], vel[3 * i], vel[3 * i + 2]
            gap.append((z - (f.paw_radius_m - delta[i])) / self.static_penetration_m)
            fz = c.stiffness_n_per_m * delta[i] * (1.0 + c.hunt_crossley_s_per_m * (-vz))
            fx = -c.tangential_stiffness_n_per_m * (x - anchor[i])
            force += [fx - c.tangential_damping_ns_per_m * vx, fz]
        return ca.Function(
            "compliant_paw",
            [q, v, delta, anchor, *design],
            [ca.vertcat(*gap), ca.vertcat(*force) / f.weight_n],
        )

    @property
    def static_penetration_m(self) -> float:
        """Compression of each paw under the robot's weight shared by its paws (m)."""
        return self.fns.weight_n / (self.fns.n_paws * self.paw.stiffness_n_per_m)

    def _compliant_paw(self, ph: PhaseVariables, anchor) -> None:
        """The simulator's compliant paw at every knot where the stance forces act (RATTLE:
        0..N, implicit Euler: 1..N); the paw starts at its anchor. Lift-off at the last knot:
        the clipped law's force is zero (no penetration left, or the paw rising faster than
        1 / alpha, where the simulator's Hunt-Crossley force lets go), and so is the friction
        (bounded by mu f_z); before it, the unclipped law holds with f_z >= 0 (a zero force
        earlier would be the lift-off)."""
        f, opti = self.fns, self.opti
        k0 = 0 if ph.extras.get("scheme") == "rattle" else 1
        lean = self.problem.stance.lean_knots
        # a lean holds the paw at knots 1..lean (the last lean knot too: its force acts over
        # half a lean step, a law-driven force there would be an impulse the push lacks)
        knots = [0, *range(lean + 1, ph.knots + 1)] if lean else list(range(k0, ph.knots + 1))
        m = len(knots)
        q, v, stance_force = ph.q[:, knots], ph.v[:, knots], ph.force[:, knots]
        delta = self.static_penetration_m * opti.variable(f.n_paws, m)
        opti.subject_to(ca.vec(delta) >= 0)
        design = [] if self.design is None else [ca.repmat(self.design, 1, m)]
        gap, force = self._compliant_paw_law().map(m)(q, v, delta, ca.repmat(anchor, 1, m), *design)
        opti.subject_to(ca.vec(gap) == 0)
        opti.subject_to(ca.vec(stance_force[:, :-1] / f.weight_n - force[:, :-1]) == 0)
        opti.subject_to(stance_force[:, -1] == 0)
        opti.subject_to(force[1::2, -1] <= 0)
        opti.subject_to(f.paw_position(ph.q[:, 0])[0::3] == anchor)
        if lean:  # lean knots 1..lean: the paw held where it stands at the start, under a
            # load near the standing one (Stance.lean_load_fraction)
            paws = f.paw_position.map(lean)(ph.q[:, 1 : lean + 1])
            start = f.paw_position(ph.q[:, 0])
            for i in range(f.n_paws):
                for r in (3 * i, 3 * i + 2):
                    opti.subject_to((paws[r, :] - start[r]) / self.static_penetration_m == 0)
            band = self.problem.stance.lean_load_fraction / f.n_paws
            load = (ph.force[:, 1 : lean + 1] - ca.repmat(ph.force[:, 0], 1, lean)) / f.weight_n
            self._bounds(-band, load, band)
        ph.extras["penetration"] = delta
        ph.extras["paw_law_knots"] = knots
        self._contact_step_limit(ph)

    def contact_mode_rad_s(self, n_postures: int = 6) -> float:
        """Fastest natural frequency of the robot on its compliant paws (rad/s): the paw's
        apparent mass (closures active, motors free) against the contact stiffnesses
        diag(k_t, k) per paw, over postures from the nominal one to the squat limit (with
        co-design: of the initial design)."""
        f, c = self.numeric_fns, self.paw
        stiff = np.diag([c.tangential_stiffness_n_per_m, c.stiffness_n_per_m] * f.n_paws)
        rows = [r for i in range(f.n_paws) for r in (3 * i, 3 * i + 2)]
        fastest = 0.0
        for theta in np.linspace(NOMINAL_THETA, self.problem.limits.squat_rad, n_postures):
            q = standing_q(self.robot, f, theta)
            m_inv = np.linalg.inv(np.asarray(f.mass_matrix(q)))
            jc = np.asarray(f.closure_jacobian(q))
            jp = np.asarray(f.paw_jacobian(q))[rows]
            if jc.size:  # M^-1 projected onto the closures' tangent space
                m_inv = m_inv - m_inv @ jc.T @ np.linalg.solve(jc @ m_inv @ jc.T, jc @ m_inv)
            mobility = jp @ m_inv @ jp.T  # inverse apparent mass at the paws
            omega2 = np.linalg.eigvals(mobility @ stiff).real.max()
            fastest = max(fastest, math.sqrt(omega2))
        return fastest

    def _contact_step_limit(self, ph: PhaseVariables) -> None:
        """h <= CONTACT_MODE_RESOLUTION / omega: the stance step resolves the paw's contact
        mode (an under-resolved stiff contact aliases: see CONTACT_MODE_RESOLUTION)."""
        spec = self.problem.stance
        h_max = CONTACT_MODE_RESOLUTION / self.contact_mode_rad_s()
        t_max = spec.push_knots * h_max
        lean_max = spec.lean_duration_s[1] if spec.lean_knots else 0.0
        lo = spec.duration_s[0] - lean_max
        if lo > t_max:
            what = "push knots" if spec.lean_knots else "knots"
            raise ValueError(
                f"{ph.name}: {what}={spec.push_knots} cannot resolve the compliant paw (step <= "
                f"{h_max * 1e3:.2f} ms) over the shortest push {lo} s: use {what} >= "
                f"{math.ceil(lo / h_max)}"
            )
        self.opti.subject_to(ph.extras.get("push_duration", ph.duration) <= t_max)
        ph.extras["max_step_s"] = h_max

    def _compliant_initial_state(self, q0) -> None:
        """The static equilibrium's forces are the compliant paw's at rest: f_z = k delta_0
        with delta_0 = r - paw_z(q_0) >= 0, f_x = 0 (the paw at its anchor). With a base free
        in x the statics already balance the paws' f_x to zero: one paw's f_x = 0 would repeat
        that row (linearly dependent constraints; their multipliers grew to 1e13 and IPOPT
        regularised every iteration), so the last paw's is left to the statics."""
        f, c = self.fns, self.paw
        delta0 = f.paw_radius_m - f.paw_position(q0)[2::3]
        self.opti.subject_to(delta0 / self.static_penetration_m >= 0)
        force = self.expr["initial_force"]
        self.opti.subject_to((force[1::2] - c.stiffness_n_per_m * delta0) / f.weight_n == 0)
        tangential = force[0::2]
        if "base_x" in f.base_idx:
            tangential = tangential[: f.n_paws - 1]
        if tangential.numel():
            self.opti.subject_to(tangential / f.weight_n == 0)
        self.expr["initial_penetration"] = delta0

    def _static(self, q, name: str):
        """Static equilibrium at q (v = a = 0) with torques within the limit: returns (tau, f)."""
        f, opti = self.fns, self.opti
        tau = self.torque_limit * opti.variable(f.na)
        lam = f.weight_n * opti.variable(f.nc)
        force = f.weight_n * opti.variable(2 * f.n_paws)
        zero = ca.DM.zeros(f.nv)
        res = f.dynamics_residual(q, zero, zero, tau, lam, force)
        opti.subject_to(res / f.weight_n == 0)
        self._bounds(-self.torque_limit, tau, self.torque_limit)
        self._contact_cone(force)
        self.expr[f"{name}_tau"], self.expr[f"{name}_force"], self.expr[f"{name}_lam"] = (
            tau,
            force,
            lam,
        )
        return tau, force

    # ------------------------------------------------------------------ build
    def _build(self) -> None:
        p, f, opti = self.problem, self.fns, self.opti
        rattle = p.scheme == "rattle"
        stance = self._rattle_stance(p.stance) if rattle else self._phase(p.stance, "stance")
        self.phases.append(stance)
        anchor = opti.variable(f.n_paws)
        stance.extras["anchor_x"] = anchor
        if rattle:
            self._rattle_dynamics(stance)
        else:
            self._dynamics(stance)
        # Contact kept with a margin until the lift-off knot: a paw may sit at zero force
        # "on" the ground (rigid: any force; compliant: zero penetration, grazing), which is a
        # hop, a flight this phase does not model (the simulator sees a lift-off, a touchdown).
        f_min = self.problem.limits.min_normal_force_fraction * f.weight_n / f.n_paws
        # (Each contact keeps the constraint order its committed results were solved with:
        # on these multimodal NLPs IPOPT's path, and so the local optimum, depends on it.)
        if self.paw is None:
            self._anchor(stance.q, anchor)
            self._contact_cone(stance.force)
            opti.subject_to(stance.force[1::2, :-1] >= f_min)
            if not rattle:  # RATTLE starts from v = 0 by construction
                opti.subject_to(stance.v[:, 0] == 0)
            self._static(stance.q[:, 0], "initial")
            # Lift-off: the normal force has reached zero at the last stance knot.
            opti.subject_to(stance.force[1::2, -1] == 0)
        else:  # compliant paws need the RATTLE scheme (JumpProblem checks)
            self._contact_cone(stance.force)
            self._static(stance.q[:, 0], "initial")
            opti.subject_to(stance.force[1::2, :-1] >= f_min)
            self._compliant_paw(stance, anchor)
            self._compliant_initial_state(stance.q[:, 0])
        if "base_x" in f.base_idx:
            opti.subject_to(anchor == 0)  # the jump starts with the paws at x = 0
        if "base_pitch" in f.base_idx and p.level_start:  # standing with the body level
            opti.subject_to(stance.q[f.base_idx["base_pitch"], 0] == 0)
        q_to, v_to = stance.q[:, -1], stance.v[:, -1]
        # a transcribed flight that ends the jump is RATTLE's, up to the touchdown
        rattle_flight = not p.flight.closed_form and p.landing is None
        self._flight_closed_form(q_to, v_to, touchdown=not rattle_flight)
        # the closed-form twin's NLP ends here: its x is this one's first entries
        self.closed_form_nx = self.opti.nx
        if not p.flight.closed_form:
            if rattle_flight:
                flight = self._rattle_flight(p.flight, q_to, v_to)
                self.phases.append(flight)
                self._rattle_dynamics(flight)
            else:
                flight = self._phase(p.flight, "flight", q_to, v_to)
                self.phases.append(flight)
                self._dynamics(flight)
            self._flight_ground(flight)
            if isinstance(p.landing, Landing):
                self._landing(flight)
            else:
                self._flight_touchdown(flight)
        self._objective()

    def _apex_posture(self):
        """Leg posture at the apex: the nominal one (paper) or a free closed posture.

        With co-design the nominal posture's passive knee angles depend on the design: it is
        then a variable with the motors at the nominal angle and the closures holding."""
        f = self.fns
        q_nom = standing_q(self.robot, self.numeric_fns, NOMINAL_THETA)
        for idx in f.base_idx.values():
            q_nom[idx] = 0.0
        self.q_nominal_rel = q_nom
        nominal = self.problem.flight_posture == "nominal"
        if nominal and self.design is None:
            return ca.DM(q_nom)
        if nominal:
            q_a = self._design_only(lambda: self.opti.variable(f.nq))
        else:
            q_a = self.opti.variable(f.nq)
        for idx in f.base_idx.values():
            self.opti.subject_to(q_a[idx] == 0)
        if f.nc:
            self.opti.subject_to(f.closure(q_a) == 0)
        self._posture_limits(q_a)
        if nominal:
            for i_front, i_rear in f.motor_idx:
                self.opti.subject_to(q_a[i_front] == q_nom[i_front])
                self.opti.subject_to(q_a[i_rear] == q_nom[i_rear])
        self.opti.set_initial(q_a, q_nom)
        self.expr["q_apex_free" if not nominal else "q_apex_nominal"] = q_a
        return q_a

    def _flight_closed_form(self, q_to, v_to, touchdown: bool = True) -> None:
        """Apex (and, planar, touchdown) metrics from the ballistic COM after lift-off.

        `touchdown` False: a transcribed flight ends the jump (`_flight_touchdown`); the
        closed form then gives the apex only, and the paws' clearance is the flight knots'."""
        p, f, g = self.problem, self.fns, self.g
        q_a = self._apex_posture()
        c, vc = f.com(q_to), f.com_velocity(q_to, v_to)
        self.opti.subject_to(vc[2] >= 0.05)
        com_apex = c[2] + vc[2] ** 2 / (2 * g)
        com_above_body = f.com(q_a)[2] - f.body_position(q_a)[2]
        paw_below_body = f.body_position(q_a)[2] - f.paw_position(q_a)[2]
        body_apex = com_apex - com_above_body
        paw_clearance = body_apex - paw_below_body - f.paw_radius_m
        if touchdown:
            self.opti.subject_to(paw_clearance >= 0.0)
        self.expr.update(
            com_takeoff=c,
            com_velocity_takeoff=vc,
            com_apex=com_apex,
            apex_body_height=body_apex,
            paw_clearance=paw_clearance,
            takeoff_speed=ca.norm_2(ca.vertcat(vc[0], vc[2])),
        )
        if "base_x" not in f.base_idx:
            return
        if not touchdown:
            self._takeoff_angle(vc)
            return
        # Touchdown: the body back at its nominal standing height, legs in the apex posture.
        stand_height = f.paw_radius_m + paw_below_body
        com_td = stand_height + com_above_body
        # A crouched lift-off leaves the COM below com_td (drop < 0): the paw then lands before
        # the COM is back at its lift-off height. paw_clearance >= 0 keeps the root real.
        drop = c[2] - com_td
        t_flight = (vc[2] + ca.sqrt(vc[2] ** 2 + 2 * g * drop + 1e-9)) / g
        com_dx = f.com(q_a)[0] - f.body_position(q_a)[0]
        body_x_td = c[0] + vc[0] * t_flight - com_dx
        q0 = self.phases[0].q[:, 0]
        distance = body_x_td - f.body_position(q0)[0]
        if "base_pitch" in f.base_idx:
            inertia = self._pitch_inertia(q_a)
            spin = f.angular_momentum_about_com(q_to, v_to) / inertia
            pitch_td = f.body_pitch(q_to) + spin * t_flight
            lim = math.radians(p.limits.max_landing_pitch_deg)
            self._bounds(-lim, pitch_td, lim)
        else:  # gantry: the body stays level
            pitch_td = ca.MX(0.0)
        self._takeoff_angle(vc)
        self.expr.update(
            distance=distance,
            flight_time=t_flight,
            pitch_touchdown=pitch_td,
            apogee=body_apex,
        )

    nominal_hold_share = NOMINAL_HOLD_SHARE  # see _flight_touchdown (a re-plan: its own)

    def _flight_ground(self, flight: PhaseVariables) -> None:
        """The paws above the ground at the flight's knots, on it at the last (touchdown)."""
        f = self.fns
        paws = f.paw_position.map(flight.knots + 1)(flight.q)
        for i in range(f.n_paws):
            self.opti.subject_to(paws[3 * i + 2, 1:-1] >= f.paw_radius_m)
            self.opti.subject_to(paws[3 * i + 2, -1] == f.paw_radius_m)

    def _takeoff_angle(self, vc) -> None:
        """The COM's take-off direction at `takeoff_angle_deg` from vertical (None: free)."""
        if self.problem.takeoff_angle_deg is not None:
            a = math.radians(self.problem.takeoff_angle_deg)
            self.opti.subject_to(vc[0] * math.cos(a) - vc[2] * math.sin(a) == 0)

    def _flight_touchdown(self, flight: PhaseVariables, pitch_bound: bool = True) -> None:
        """A transcribed flight's end: touchdown at its last knot (the paw on the ground, set
        by the caller). Planar: the distance is the body's travel from the start of the
        stance to it and the body pitch there is bounded, both at the knot (the legs move
        under their torques in flight, and the body turns with them). With the nominal flight
        posture the legs hold it, at rest, over the last `NOMINAL_HOLD_SHARE` of the knots
        after the release (about the descent, as the paper's controller holds it: the legs get
        there, and steer the body's pitch, on the way up); free, they move and land in any
        posture within the limits."""
        p, f = self.problem, self.fns
        q_td = flight.q[:, -1]
        if p.flight_posture == "nominal":
            q_nom = self.q_nominal_rel
            after_release = flight.knots - p.flight.release_knots
            first = flight.knots - int(round(self.nominal_hold_share * after_release))
            motors = [i for pair in f.motor_idx for i in pair]
            for i in motors:
                self.opti.subject_to(flight.q[i, first:] == q_nom[i])
                self.opti.subject_to(flight.extras["v_end"][i] == 0)
        if "base_x" not in f.base_idx:
            return
        q0 = self.phases[0].q[:, 0]
        distance = f.body_position(q_td)[0] - f.body_position(q0)[0]
        if "base_pitch" in f.base_idx:
            pitch_td = f.body_pitch(q_td)
            lim = math.radians(p.limits.max_landing_pitch_deg)
            if pitch_bound:
                self._bounds(-lim, pitch_td, lim)
        else:
            pitch_td = ca.MX(0.0)
        self.expr.update(
            distance=distance,
            flight_time=flight.duration,
            pitch_touchdown=pitch_td,
            apogee=self.expr.get("apex_body_height"),  # the closed form's (none: re-planning)
        )

    def _pitch_inertia(self, q_a):
        """Rotational inertia about the COM (y) of the rigid robot in posture q_a (planar)."""
        f = self.fns
        v = ca.DM.zeros(f.nv)
        v[f.base_idx["base_pitch"]] = 1.0
        return f.angular_momentum_about_com(q_a, v)

    def _landing(self, flight: PhaseVariables) -> None:
        p, f, opti = self.problem, self.fns, self.opti
        q_td, v_minus = flight.q[:, -1], flight.v[:, -1]
        v_plus = opti.variable(f.nv)
        impulse_c = f.weight_n * 0.1 * opti.variable(f.nc)
        impulse_p = f.weight_n * 0.1 * opti.variable(2 * f.n_paws)
        jp = f.paw_jacobian(q_td)
        jp_xz = ca.vertcat(*[jp[r, :] for i in range(f.n_paws) for r in (3 * i, 3 * i + 2)])
        jc = f.closure_jacobian(q_td)
        opti.subject_to(
            ca.mtimes(f.mass_matrix(q_td), v_plus - v_minus)
            - ca.mtimes(jc.T, impulse_c)
            - ca.mtimes(jp_xz.T, impulse_p)
            == 0
        )
        if f.nc:
            opti.subject_to(ca.mtimes(jc, v_plus) == 0)
        opti.subject_to(ca.mtimes(jp_xz, v_plus) == 0)
        self._contact_cone(ca.reshape(impulse_p, -1, 1))
        landing = self._phase(p.landing, "landing", q_td, v_plus)
        self.phases.append(landing)
        anchor = f.paw_position(q_td)[0::3]
        landing.extras.update(
            anchor_x=anchor, v_plus=v_plus, impulse=impulse_p, closure_impulse=impulse_c
        )
        self._dynamics(landing, at_rest=True)
        # knot 0 is the touchdown itself; the rest knot N is N-1 (v_N = 0)
        self._anchor(landing.q[:, 1:-1], anchor)
        self._contact_cone(landing.force)
        opti.subject_to(landing.v[:, -1] == 0)
        self._static(landing.q[:, -1], "rest")
        self.expr["impact_impulse"] = impulse_p

    # ------------------------------------------------------------------ objective
    def _electrical_energy(self):
        total = 0
        for ph in self.phases:
            if ph.extras.get("scheme") == "rattle":  # knot values, trapezoidal weights
                w = ph.v
                weights = np.ones(ph.knots + 1)
                weights[[0, -1]] = 0.5
            else:  # implicit Euler: interval values at the interval's end knot
                w = ph.v[:, 1:]
                weights = np.ones(ph.knots)
            for i, act in enumerate(self.fns.actuators):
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

    def _objective(self) -> None:
        p, opti = self.problem, self.opti
        e = self.expr
        e["electrical_energy"] = self._electrical_energy()
        reg = 0
        for ph in self.phases:
            du = ph.tau[:, 1:] - ph.tau[:, :-1]
            reg = reg + ca.sumsqr(du) / (self.torque_limit**2)
        e["regularisation"] = p.regularisation * reg / max(1, sum(ph.knots for ph in self.phases))
        if p.landing_effort_weight > 0.0 and len(self.phases) > 1:
            # After lift-off the torques do not change the apex: a small effort cost makes the
            # flight and landing motion unique instead of a flat valley for IPOPT.
            effort = sum(
                ph.step * ca.sumsqr(ph.tau) / self.torque_limit**2 for ph in self.phases[1:]
            )
            e["regularisation"] = e["regularisation"] + p.landing_effort_weight * effort
        if p.objective == "body-apex":
            goal = -e["apex_body_height"]
        elif p.objective == "paw-clearance":
            goal = -e["paw_clearance"]
        elif p.objective == "distance":
            goal = -e["distance"]
        else:  # energy, reaching a target
            if p.target_height_m is not None:
                opti.subject_to(e["apex_body_height"] >= p.target_height_m)
            else:
                opti.subject_to(e["distance"] >= p.target_distance_m)
            goal = e["electrical_energy"] / 100.0
        e["goal"] = goal
        opti.minimize(goal + e["regularisation"])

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
        q0 = qs[:, 0]
        opti.set_initial(self.expr["initial_force"][1::2], f.weight_n / f.n_paws)
        if "q_apex_free" in self.expr:
            opti.set_initial(self.expr["q_apex_free"], self.q_nominal_rel)
        del q0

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


__all__ = ["JumpTranscription", "PhaseVariables", "problem_robot", "standing_q"]
