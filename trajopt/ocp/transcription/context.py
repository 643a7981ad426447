"""What every builder of the jump NLP works on: the problem, its robot and CasADi functions,
and the Opti stack the rows go into (`NlpContext`, made by `new_context`).

The builders of this package are functions of a context: they declare variables and write
constraints into `ctx.opti` and return what they created. A second NLP over the same robot
(the stage-wise one of `trajopt.crosscheck.backends`) writes the same rows into its own Opti
through `ctx.with_opti(opti)`.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from trajopt.model.convention import NOMINAL_THETA, posture_q
from trajopt.model.olympus import build_robot
from trajopt.model.parametric import ParametricModel
from trajopt.model.robot import RobotModel
from trajopt.ocp.problem import JumpProblem
from trajopt.ocp.robot_functions import RobotFunctions, joint_losses


@dataclass
class NlpContext:
    """The problem, robot and functions of one NLP, and the Opti it is written into."""

    problem: JumpProblem
    robot: RobotModel
    losses: object  # the joint losses of `robot` (`robot_functions.joint_losses`)
    fns: RobotFunctions  # symbolic in the design with co-design
    numeric_fns: RobotFunctions  # numbers at the initial design (guesses, statics)
    opti: ca.Opti
    paw: object | None  # the compliant stance paw's `ContactModel`; None: the rigid paw
    q_nominal_rel: np.ndarray  # the nominal posture, base coordinates zero (the apex posture)
    parametric: ParametricModel | None = None
    design: ca.MX | None = None  # co-design: the design vector (None: a fixed design)
    design_unit: ca.MX | None = None  # its variables, scaled to [0, 1]
    design_only_vars: list = field(default_factory=list)

    @property
    def g(self) -> float:
        return self.problem.gravity_m_s2

    @property
    def torque_limit(self) -> float:
        return self.problem.limits.torque_limit_nm

    def bounds(self, lo, x, hi) -> None:
        """lo <= x <= hi, element-wise."""
        self.opti.subject_to(self.opti.bounded(lo, x, hi))

    def design_only(self, make):
        """Create variables that only the co-design NLP has (see `JumpTranscription.
        design_only_x`)."""
        var = make()
        self.design_only_vars.append(var)
        return var

    def with_opti(self, opti: ca.Opti) -> NlpContext:
        """This context writing into another Opti (same robot, functions and problem)."""
        return replace(self, opti=opti, design_only_vars=[])


def standing_q(robot: RobotModel, fns: RobotFunctions, theta_rad: float) -> np.ndarray:
    """Configuration at squat angle theta with the body level and the paw sphere on the ground."""
    q = posture_q(robot, theta_rad)
    paw = np.asarray(fns.paw_position(q)).ravel()
    if "base_z" in fns.base_idx:
        q[fns.base_idx["base_z"]] += fns.paw_radius_m - paw[2]
    if "base_x" in fns.base_idx:
        q[fns.base_idx["base_x"]] -= paw[0]
    return q


def nominal_posture(robot: RobotModel, fns: RobotFunctions) -> np.ndarray:
    """The nominal standing posture with the base coordinates zero (the flight's posture)."""
    q = standing_q(robot, fns, NOMINAL_THETA)
    for idx in fns.base_idx.values():
        q[idx] = 0.0
    return q


def problem_robot(problem: JumpProblem) -> RobotModel:
    """The robot of a problem: its OLYMPUS variant, with the pitch joint fixed for a gantry
    (the simulator's own gantry builder, so both see the same robot)."""
    if problem.lock_pitch:
        from trajopt.sim.protocol import build_sim_robot

        return build_sim_robot(problem.robot, lock_pitch=True)
    return build_robot(problem.robot)


def robot_functions(
    problem: JumpProblem, robot: RobotModel, losses, parametric: ParametricModel | None = None
) -> RobotFunctions:
    """The OCP's functions of `robot` under `problem`'s gravity and smoothing."""
    return RobotFunctions(
        robot,
        problem.gravity_m_s2,
        problem.spring_smoothing_m,
        problem.friction_smoothing_rad_s,
        losses,
        design=parametric,
    )


def new_context(problem: JumpProblem, robot: RobotModel | None = None) -> NlpContext:
    """A fresh Opti for `problem` (its robot by default). With co-design the design variables
    x = lower + (upper - lower) s, s in [0, 1], are its first variables, at the robot's
    values."""
    dv = problem.design_variables
    parametric = None if dv is None else ParametricModel(problem.robot, dv)
    if robot is None:
        robot = problem_robot(problem) if dv is None else parametric.robot
    losses = joint_losses(robot, problem.losses)
    fns = robot_functions(problem, robot, losses, parametric)
    paw = problem.loss_model().contact if problem.paw_contact == "compliant" else None
    ctx = NlpContext(problem, robot, losses, fns, fns, ca.Opti(), paw, None, parametric)
    if dv is not None:
        lo, hi = np.array(dv.lower), np.array(dv.upper)
        ctx.design_unit = ctx.design_only(lambda: ctx.opti.variable(dv.size))
        ctx.bounds(0.0, ctx.design_unit, 1.0)
        ctx.design = ca.DM(lo) + ca.DM(hi - lo) * ctx.design_unit
        x0 = dv.values(problem.robot)
        ctx.opti.set_initial(ctx.design_unit, (x0 - lo) / (hi - lo))
        ctx.numeric_fns = fns.at(ca.DM(x0))
        ctx.fns = fns.at(ctx.design)
    ctx.q_nominal_rel = nominal_posture(robot, ctx.numeric_fns)
    return ctx
