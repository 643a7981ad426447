"""The robot as the OCP sees it: compiled CasADi functions built on the CasADi twin.

One `RobotFunctions` per (robot, gravity, smoothing, losses): the constrained inverse-dynamics
residual, loop closures, paw kinematics, centre of mass, body placement and momentum. All are
SX functions (common subexpressions eliminated) so that the transcription can `map` them over
knots and IPOPT sees sparse, fast derivatives.

The inverse-dynamics residual is the generalised-force balance

    rnea(q, v, a) - S^T tau - J_c(q)^T lam - sum_p J_p(q)^T f_p - tau_spring(q, v) - tau_loss(v)

(rnea includes gravity and the motor armature). `J_c` is the closure Jacobian of the in-plane
rows only: the out-of-plane row of a planar 3D point constraint is identically zero.
Contact forces f_p are (f_x, f_z) in the world (sagittal plane).
"""

from __future__ import annotations

import copy
from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.forces import friction_torque, spring_generalized_force
from trajopt.dynamics.residual import dynamics_residual
from trajopt.dynamics.twin import CasadiTwin
from trajopt.model.parametric import ParametricModel
from trajopt.model.robot import RobotModel


@dataclass(frozen=True)
class JointLosses:
    """Viscous (Nms/rad) and Coulomb (Nm) friction per velocity coordinate, and their source."""

    viscous: np.ndarray
    coulomb: np.ndarray
    source: str
    coulomb_velocity_rad_s: float | None = None  # tanh width of the source, if it has one


def joint_losses(robot: RobotModel, source="urdf") -> JointLosses:
    """Joint damping/friction per velocity coordinate, from one of three sources.

    "urdf": the URDF's <dynamics> (model.damping / model.friction); "calibrated": the
    simulator's loss model fitted to the paper's experiments (`LossModel.calibrated()`, which
    raises if the fit is missing: no silent fallback); or a `trajopt.sim.losses.LossModel`
    instance, so that the OCP and the simulator describe the same robot.
    """
    if isinstance(source, str) and source == "urdf":
        return JointLosses(
            np.asarray(robot.model.damping, dtype=float).copy(),
            np.asarray(robot.model.friction, dtype=float).copy(),
            "urdf",
        )
    from trajopt.sim.losses import LossModel

    if isinstance(source, str):
        if source != "calibrated":
            raise ValueError(f"losses must be 'urdf', 'calibrated' or a LossModel, got {source!r}")
        loss, name = LossModel.calibrated(), "calibrated"
    elif isinstance(source, LossModel):
        loss, name = source, "loss_model"
    else:
        raise ValueError(f"losses must be 'urdf', 'calibrated' or a LossModel, got {source!r}")
    viscous, coulomb = np.zeros(robot.nv), np.zeros(robot.nv)
    for leg in robot.legs:
        for role, kind in (
            ("motor_front", "motor"),
            ("motor_rear", "motor"),
            ("knee_front", "knee"),
            ("knee_rear", "knee"),
        ):
            i = robot.idx_v(leg[role])
            viscous[i] = getattr(loss, f"{kind}_damping_nms_per_rad")
            coulomb[i] = getattr(loss, f"{kind}_friction_nm")
    return JointLosses(viscous, coulomb, name, loss.coulomb_velocity_rad_s)


def with_gravity(model: pin.Model, gravity_m_s2: float) -> pin.Model:
    """A copy of `model` with gravity (0, 0, -g)."""
    out = pin.Model(model)
    out.gravity = pin.Motion(np.array([0.0, 0.0, -gravity_m_s2]), np.zeros(3))
    return out


class AtDesign:
    """A compiled function of (..., d) with its design input bound: `f(*args) = fn(*args, d)`.

    Keeps the call signature of a design-free function, so the transcription reads the same
    with and without co-design; `map(n)` maps over knots with the same design at every knot.
    """

    def __init__(self, fn: ca.Function, design) -> None:
        self.fn, self.design = fn, design

    def __call__(self, *args):
        return self.fn(*args, self.design)

    def map(self, n: int):
        mapped = self.fn.map(n)
        return lambda *args: mapped(*args, ca.repmat(self.design, 1, n))


class RobotFunctions:
    """Compiled SX functions of one robot for the OCP (see the module docstring)."""

    def __init__(
        self,
        robot: RobotModel,
        gravity_m_s2: float,
        spring_smoothing_m: float = 0.002,
        friction_smoothing_rad_s: float = 0.05,
        losses: JointLosses | None = None,
        design: ParametricModel | None = None,
    ) -> None:
        if robot.nq != robot.nv:
            raise ValueError(
                f"the OCP needs nq == nv (rail or planar base), robot {robot.name!r} has "
                f"nq={robot.nq}, nv={robot.nv}"
            )
        self.robot = robot
        self.gravity_m_s2 = float(gravity_m_s2)
        self.model = with_gravity(robot.model, gravity_m_s2)
        self.data = self.model.createData()
        self.design = design
        springs = list(robot.springs)
        if design is None:
            self.twin = CasadiTwin(self.model)
            d = ca.SX(0, 1)
        else:  # co-design: every function takes the design vector d as its last input
            d = ca.SX.sym("d", design.variables.size)
            numbers = design.expressions(d)
            springs = numbers.pop("springs")
            self.twin = CasadiTwin(self.model, parameters=d, **numbers)
        self.losses = losses or joint_losses(robot, "urdf")
        nq, nv = robot.nq, robot.nv
        self.nq, self.nv = nq, nv
        self.actuators = list(robot.actuators)
        self.na = len(self.actuators)
        self.selection = np.zeros((self.na, nv))
        for i, act in enumerate(self.actuators):
            self.selection[i, act.idx_v] = 1.0
        self.paw_frames = [leg["paw_frame"] for leg in robot.legs]
        self.paw_radius_m = float(robot.legs[0]["paw_radius_m"])
        self.nc = sum(c.rows for c in robot.closures)
        self.n_paws = len(self.paw_frames)

        q, v, a = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
        tau, lam = ca.SX.sym("tau", self.na), ca.SX.sym("lam", self.nc)
        f = ca.SX.sym("f", 2 * self.n_paws)
        tw = self.twin
        forces = [
            (frame, ca.vertcat(f[2 * i], 0, f[2 * i + 1]))
            for i, frame in enumerate(self.paw_frames)
        ]
        jc = tw.closure_jacobian(q, robot.closures)
        passive = sum(
            (spring_generalized_force(tw, q, v, s, spring_smoothing_m) for s in springs),
            ca.DM.zeros(nv, 1),
        )
        eps = self.losses.coulomb_velocity_rad_s or friction_smoothing_rad_s
        loss = friction_torque(v, ca.DM(self.losses.viscous), ca.DM(self.losses.coulomb), eps, ca)
        residual = dynamics_residual(tw, q, v, a, forces, self.selection, tau, jc, lam, passive + loss)
        paw = ca.vertcat(*[tw.frame_position(q, fr) for fr in self.paw_frames])
        paw_jac = ca.vertcat(*[tw.frame_jacobian(q, fr)[:3, :] for fr in self.paw_frames])
        com = tw.com(q)
        body_rot, body_pos = tw.frame_placement(q, "body")
        mass_matrix = tw.mass_matrix(q)
        body_pitch = ca.atan2(body_rot[0, 2], body_rot[0, 0])
        self._functions: dict[str, ca.Function] = {}
        symbols = {"q": q, "v": v, "a": a, "tau": tau, "lam": lam, "f": f}
        for name, names, output in (
            ("dynamics_residual", ["q", "v", "a", "tau", "lam", "f"], residual),
            ("passive_force", ["q", "v"], passive + loss),
            ("spring_force", ["q", "v"], passive),
            ("closure", ["q"], tw.closure_residual(q, robot.closures)),
            ("closure_jacobian", ["q"], jc),
            ("paw_position", ["q"], paw),
            ("paw_jacobian", ["q"], paw_jac),
            ("com", ["q"], com),
            ("com_velocity", ["q", "v"], ca.mtimes(ca.jacobian(com, q), v)),
            ("body_position", ["q"], body_pos),
            ("body_pitch", ["q"], body_pitch),
            ("mass_matrix", ["q"], mass_matrix),
            ("momentum", ["q", "v"], ca.mtimes(mass_matrix, v)),
        ):
            inputs = [symbols[n] for n in names]
            if design is not None:
                inputs, names = (*inputs, d), [*names, "d"]
            self._functions[name] = ca.Function(
                name, list(inputs), [output], names, ["out"], {"cse": True}
            )
        self.design_value = None if design is None else design.variables.values(design.params)
        self._bind(self.design_value)
        self.total_mass_kg = float(sum(i.mass for i in self.model.inertias))
        knee_names = [(leg["knee_front"], leg["knee_rear"]) for leg in robot.legs]
        motor_names = [(leg["motor_front"], leg["motor_rear"]) for leg in robot.legs]
        self.knee_idx = [(robot.idx_q(a), robot.idx_q(b)) for a, b in knee_names]
        self.motor_idx = [(robot.idx_q(a), robot.idx_q(b)) for a, b in motor_names]
        self.base_idx = {
            name: robot.idx_q(name)
            for name in ("base_x", "base_z", "base_pitch")
            if robot.model.existJointName(name)
        }

    def _bind(self, design_value) -> None:
        for name, fn in self._functions.items():
            setattr(self, name, fn if self.design is None else AtDesign(fn, design_value))

    def at(self, design_value) -> RobotFunctions:
        """These functions with the design vector bound to `design_value` (numbers, or the
        NLP's design variable); without a parametric design, `self`."""
        if self.design is None:
            return self
        out = copy.copy(self)
        out.design_value = design_value
        out._bind(design_value)
        return out

    @property
    def weight_n(self) -> float:
        return self.total_mass_kg * self.gravity_m_s2

    def angular_momentum_about_com(self, q, v):
        """Pitch angular momentum about the COM (planar base): L_origin - (c - o) x P."""
        p = self.momentum(q, v)
        ix, iz, ip = self.base_idx["base_x"], self.base_idx["base_z"], self.base_idx["base_pitch"]
        c = self.com(q)
        o = self.body_position(q)
        r = c - o
        return p[ip] - (r[2] * p[ix] - r[0] * p[iz])
