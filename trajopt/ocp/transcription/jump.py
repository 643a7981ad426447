"""`JumpTranscription`: the NLP of a `JumpProblem` (CasADi Opti, solved by IPOPT), assembled
phase by phase from the builders of this package.

A stance (`stance_phase`: its variables, scheme, contact and start), then the flight (its
closed form from the stance's last knot, and, transcribed, its knots to touchdown:
`transcribed_flight`, `flight.flight_touchdown`), then a landing (`landing.landing_phase`),
then the cost (`cost.objective`). Each phase shares its first knot with the previous one's
last. The variables and rows are created in the order of this assembly; on these multimodal
NLPs IPOPT's path, and so the local optimum, can depend on that order, which is why results are
guarded by physical tolerances (tests) rather than by bitwise equality with a stored run.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from trajopt.model.robot import RobotModel
from trajopt.ocp.phases import Flight, Stance
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.robot_functions import RobotFunctions
from trajopt.ocp.transcription import compliant, seeds
from trajopt.ocp.transcription.compliant import compliant_stance
from trajopt.ocp.transcription.contact import rigid_stance
from trajopt.ocp.transcription.context import (
    NlpContext,
    new_context,
    problem_robot,
    robot_functions,
)
from trajopt.ocp.transcription.cost import objective
from trajopt.ocp.transcription.flight import closed_form_flight, flight_ground, flight_touchdown
from trajopt.ocp.transcription.guess import initial_guess
from trajopt.ocp.transcription.landing import landing_phase
from trajopt.ocp.transcription.schemes import implicit_euler_dynamics, rattle_dynamics
from trajopt.ocp.transcription.variables import (
    PhaseVariables,
    implicit_euler_variables,
    rattle_flight_variables,
    rattle_stance_variables,
)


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
    def static_penetration_m(self) -> float:
        """Compression of each compliant paw under the robot's weight shared by its paws (m)."""
        return compliant.static_penetration_m(self.ctx)

    def contact_mode_rad_s(self, n_postures: int = 6) -> float:
        """Fastest natural frequency of the robot on its compliant paws (rad/s)."""
        return compliant.contact_mode_rad_s(self.ctx, n_postures)

    def set_initial_guess(self, duration_s: float | None = None) -> None:
        """Closed-form kinematic guess: thighs open from the squat to the nominal posture."""
        initial_guess(self.ctx, self.phases, self.expr, duration_s)

    def set_flight_seed(self, closed) -> None:
        """Initial guess from an `OcpResult` of this problem with the closed-form flight
        (`seeds.flight_seed`; call `set_initial_guess` first)."""
        seeds.flight_seed(self.ctx, self.phases, self.expr, closed, self.closed_form_nx)

    def lean_refined_x(self, coarse) -> np.ndarray:
        """Primal values for this NLP from `coarse`, an `OcpResult` of the same problem with
        fewer lean knots (`seeds.lean_refined_x`)."""
        seeds.check_lean_refinement(self.problem, coarse.problem)
        other = JumpTranscription(coarse.problem)
        return seeds.lean_refined_x(self.problem, self.opti, other.opti, coarse)

    def set_warm_start(self, values: dict[str, np.ndarray]) -> None:
        """Initial guess from a previous solution's raw variable values (same problem shape)."""
        self.opti.set_initial(self.opti.x, values["x"])
        if "lam_g" in values and values["lam_g"].shape[0] == self.opti.lam_g.shape[0]:
            self.opti.set_initial(self.opti.lam_g, values["lam_g"])
