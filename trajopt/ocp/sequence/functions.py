"""A robot as a multi-contact OCP sees it: CasADi functions of any loaded robot.

Built on the CasADi twin of the robot's Pinocchio model, for any base (fixed, rail, planar,
free flyer: the configuration lives on the model's Lie group, `integrate`/`difference` are the
twin's) and any number of contact spheres with 3D world forces. The inverse-dynamics residual
is the generalised-force balance

    rnea(q, v, a) - S^T tau - J_c(q)^T lam - sum_i J_i(q)^T f_i - tau_spring(q, v) - tau_loss(v)

with `J_c` the closure Jacobian (in-plane rows of planar closures only) and `J_i` the
LOCAL_WORLD_ALIGNED translation Jacobian of contact i's frame (f_i applied at the sphere's
centre, world axes; the ground's reaction acts at the sphere's lowest point, whose lever arm
r (0, 0, -1) x f gives a moment that a point contact of a sphere rolling without slip does not
transmit to the leg about the sphere's centre: the force is applied at the centre).
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.forces import friction_torque, spring_energy, spring_generalized_force
from trajopt.dynamics.residual import dynamics_residual
from trajopt.dynamics.twin import CasadiTwin
from trajopt.model.robot import Contact, RobotModel


@dataclass(frozen=True)
class Losses:
    """Viscous (Nms/rad) and Coulomb (Nm) joint friction per velocity coordinate."""

    viscous: np.ndarray
    coulomb: np.ndarray
    coulomb_velocity_rad_s: float = 0.2

    @classmethod
    def from_urdf(cls, robot: RobotModel) -> Losses:
        """The tree's <dynamics damping friction> values."""
        return cls(np.asarray(robot.model.damping, float).copy(), np.asarray(robot.model.friction, float).copy())

    @classmethod
    def none(cls, robot: RobotModel) -> Losses:
        return cls(np.zeros(robot.nv), np.zeros(robot.nv))


def base_kind(robot: RobotModel) -> str:
    """"free_flyer" when the first joint is Pinocchio's free flyer, else the description's."""
    first = robot.model.joints[1].shortname() if robot.model.njoints > 1 else ""
    return "free_flyer" if first == "JointModelFreeFlyer" else robot.base_type


def base_axis(model: pin.Model, joint: int) -> tuple[str, np.ndarray]:
    """("prismatic" | "revolute", world axis) of a base joint whose axis is fixed in the world
    (a rail, a planar gantry: prismatic joints from the root, then one revolute)."""
    jm = model.joints[joint]
    name = jm.shortname().removeprefix("JointModel")
    axes = {"X": 0, "Y": 1, "Z": 2}
    if name[:1] in "RP" and name[1:] in axes:
        local = np.eye(3)[axes[name[1:]]]
    elif name in ("RevoluteUnaligned", "PrismaticUnaligned"):
        local = np.asarray(jm.extract().axis, float)
    else:
        raise ValueError(f"base joint {model.names[joint]!r} ({name}) is not a rail or gantry joint")
    rot = np.eye(3)
    j = joint
    while j > 0:
        rot = model.jointPlacements[j].rotation @ rot
        j = model.parents[j]
        if j > 0 and model.joints[j].shortname()[10:11] == "R":
            raise ValueError(f"base joint {model.names[joint]!r} turns with a revolute parent")
    return ("prismatic" if name.startswith("P") else "revolute"), rot @ local


def base_turns(robot: RobotModel) -> bool:
    """True when the base can turn (a free flyer, a gantry's pitch joint): the bases whose
    angular momentum a flight conserves and a take-off's spin constraint concerns."""
    from trajopt.model.posture import base_velocity_count

    if base_kind(robot) == "free_flyer":
        return True
    nb = base_velocity_count(robot)
    model = robot.model
    return any(
        base_axis(model, j)[0] == "revolute"
        for j in range(1, model.njoints)
        if model.joints[j].idx_v < nb
    )


def base_translates_along(robot: RobotModel, direction) -> bool:
    """True when the base can translate along the world `direction` (a free flyer, or a rail
    or gantry with a prismatic base joint not orthogonal to it): a constraint on the COM's
    velocity along a direction the base cannot move in is the row 0 = 0, whose gradient is
    zero (a planar biped's lateral take-off velocity)."""
    from trajopt.model.posture import base_velocity_count

    if base_kind(robot) == "free_flyer":
        return True
    d = np.asarray(direction, float)
    nb = base_velocity_count(robot)
    model = robot.model
    for j in range(1, model.njoints):
        if model.joints[j].idx_v < nb:
            kind, axis = base_axis(model, j)
            if kind == "prismatic" and abs(float(np.dot(axis, d))) > 1e-9:
                return True
    return False


class ContactFunctions:
    """SX functions (common subexpressions eliminated) of one robot, gravity and contact set."""

    def __init__(
        self,
        robot: RobotModel,
        gravity_m_s2: float,
        losses: Losses | None = None,
        spring_smoothing_m: float = 0.002,
    ) -> None:
        self.robot = robot
        self.gravity_m_s2 = float(gravity_m_s2)
        model = pin.Model(robot.model)
        model.gravity = pin.Motion(np.array([0.0, 0.0, -self.gravity_m_s2]), np.zeros(3))
        self.model = model
        self.twin = tw = CasadiTwin(model)
        self.losses = losses or Losses.from_urdf(robot)
        self.nq, self.nv = model.nq, model.nv
        self.contacts: list[Contact] = list(robot.contacts)
        if not self.contacts:
            raise ValueError(f"robot {robot.name!r} declares no contacts: it cannot push off")
        self.contact_index = {c.name: i for i, c in enumerate(self.contacts)}
        self.n_contacts = len(self.contacts)
        self.actuators = list(robot.actuators)
        self.na = len(self.actuators)
        self.selection = np.zeros((self.na, self.nv))
        for i, act in enumerate(self.actuators):
            self.selection[i, act.idx_v] = 1.0
        self.nc = sum(c.rows for c in robot.closures)
        self.base = base_kind(robot)
        from trajopt.model.posture import base_velocity_count

        self.base_nv = base_velocity_count(robot)
        self.total_mass_kg = float(sum(i.mass for i in model.inertias))

        nq, nv = self.nq, self.nv
        q, v, a = ca.SX.sym("q", nq), ca.SX.sym("v", nv), ca.SX.sym("a", nv)
        tau, lam = ca.SX.sym("tau", self.na), ca.SX.sym("lam", self.nc)
        f = ca.SX.sym("f", 3 * self.n_contacts)
        q1, dq, eps = ca.SX.sym("q1", nq), ca.SX.sym("dq", nv), ca.SX.sym("eps")
        forces = [(c.frame_id, f[3 * i : 3 * i + 3]) for i, c in enumerate(self.contacts)]
        jc = tw.closure_jacobian(q, robot.closures)
        passive = ca.DM.zeros(nv, 1)
        for s in robot.springs:
            passive = passive + spring_generalized_force(tw, q, v, s, spring_smoothing_m)
        loss = friction_torque(
            v, ca.DM(self.losses.viscous), ca.DM(self.losses.coulomb),
            self.losses.coulomb_velocity_rad_s, ca,
        )
        residual = dynamics_residual(tw, q, v, a, forces, self.selection, tau, jc, lam, passive + loss)
        contact_pos = ca.vertcat(*[tw.frame_position(q, c.frame_id) for c in self.contacts])
        contact_jac = ca.vertcat(*[tw.frame_jacobian(q, c.frame_id)[:3, :] for c in self.contacts])
        com = tw.com(q)
        # d/dt of a function of q along v on the Lie group: derivative at eps = 0 of q (+) eps v
        along = tw.integrate(q, eps * v)
        com_velocity = ca.substitute(ca.jacobian(tw.com(along), eps), eps, 0)
        base_rot, base_pos = tw.frame_placement(q, robot.base_frame_id)
        base_velocity = ca.substitute(
            ca.jacobian(tw.frame_position(along, robot.base_frame_id), eps), eps, 0
        )
        mass_matrix = tw.mass_matrix(q)
        potential = -self.total_mass_kg * ca.dot(ca.DM(model.gravity.linear), com)
        for s in robot.springs:
            potential = potential + spring_energy(tw, q, s, spring_smoothing_m)
        kinetic = 0.5 * ca.dot(v, ca.mtimes(mass_matrix, v))
        self.functions: dict[str, ca.Function] = {}
        self._cache: dict = {}
        sym = {"q": q, "v": v, "a": a, "tau": tau, "lam": lam, "f": f, "q1": q1, "dq": dq}
        for name, names, out in (
            ("residual", ["q", "v", "a", "tau", "lam", "f"], residual),
            ("passive_force", ["q", "v"], passive + loss),
            ("loss_force", ["v"], loss),
            ("closure", ["q"], tw.closure_residual(q, robot.closures)),
            ("closure_jacobian", ["q"], jc),
            ("contact_position", ["q"], contact_pos),
            ("contact_jacobian", ["q"], contact_jac),
            ("com", ["q"], com),
            ("com_velocity", ["q", "v"], com_velocity),
            ("base_position", ["q"], base_pos),
            ("base_rotation", ["q"], ca.reshape(base_rot, 9, 1)),
            ("base_velocity", ["q", "v"], base_velocity),
            ("mass_matrix", ["q"], mass_matrix),
            ("energy", ["q", "v"], kinetic + potential),
            ("kinetic_energy", ["q", "v"], kinetic),
            ("integrate", ["q", "dq"], tw.integrate(q, dq)),
            ("difference", ["q", "q1"], tw.difference(q, q1)),
        ):
            self.functions[name] = ca.Function(
                name, [sym[n] for n in names], [out], names, ["out"], {"cse": True}
            )
            setattr(self, name, self.functions[name])
        momentum = ca.mtimes(mass_matrix, v)
        self.com_axes, angular = [], []
        self.translation_q: list[int] = []  # q rows of the base's translations
        if self.base == "free_flyer":
            self.translation_q = [model.joints[1].idx_q + i for i in range(3)]
            rot = ca.reshape(tw.joint_placement(q, 1)[0], 3, 3)
            origin = tw.joint_placement(q, 1)[1]
            linear, about_origin = ca.mtimes(rot, momentum[:3]), ca.mtimes(rot, momentum[3:6])
            angular = [about_origin - ca.cross(com - origin, linear)]
            self.com_axes = [np.eye(3)[i] for i in range(3)]
        else:
            m = self.total_mass_kg
            for j in range(1, model.njoints):
                jm = model.joints[j]
                if jm.idx_v >= self.base_nv:
                    continue
                kind, axis = base_axis(model, j)
                if kind == "prismatic":
                    self.com_axes.append(axis)
                    self.translation_q.append(jm.idx_q)
                else:  # momentum about the joint's axis through its origin, moved to the COM
                    origin = tw.joint_placement(q, j)[1]
                    moment = ca.dot(ca.DM(axis), ca.cross(com - origin, m * com_velocity))
                    angular.append(momentum[jm.idx_v] - moment)
        self.angular_momentum = ca.Function(
            "angular_momentum", [q, v], [ca.vertcat(*angular) if angular else ca.DM(0, 1)],
            ["q", "v"], ["out"], {"cse": True},
        )

    # one knot's rows of the transcription, as functions of that knot's variables (the NLP's
    # derivatives are built from these once per function: trajopt.ocp.sequence.derivatives)
    def _knot_function(self, key, build) -> ca.Function:
        if key not in self._cache:
            names, inputs, out = build()
            self._cache[key] = ca.Function(key[0], inputs, [out], names, ["out"], {"cse": True})
        return self._cache[key]

    def midpoint_residual(self, rows: tuple[int, ...] | None = None) -> ca.Function:
        """One interval's balance `residual(q_k (+) h/2 v_m, v_m, (v_k+1 - v_k) / h, tau,
        W lam, f) / W` (v_m the mean velocity, `lam` in units of the weight W, `f` in N);
        `rows` picks rows of it (None: all)."""

        def build():
            q, v0, v1 = ca.SX.sym("q", self.nq), ca.SX.sym("v0", self.nv), ca.SX.sym("v1", self.nv)
            h, tau = ca.SX.sym("h"), ca.SX.sym("tau", self.na)
            lam, f = ca.SX.sym("lam", self.nc), ca.SX.sym("f", 3 * self.n_contacts)
            vm = 0.5 * (v0 + v1)
            res = self.residual(self.integrate(q, 0.5 * h * vm), vm, (v1 - v0) / h, tau, self.weight_n * lam, f)
            res = res / self.weight_n
            res = res if rows is None else res[list(rows)]
            return ["q", "v0", "v1", "h", "tau", "lam", "f"], [q, v0, v1, h, tau, lam, f], res

        return self._knot_function(("midpoint_residual", rows), build)

    def midpoint_step(self, rows: tuple[int, ...]) -> ca.Function:
        """One interval's configuration update `(q_k+1 - q_k (+) h v_m)[rows]`."""

        def build():
            q0, q1 = ca.SX.sym("q0", self.nq), ca.SX.sym("q1", self.nq)
            v0, v1, h = ca.SX.sym("v0", self.nv), ca.SX.sym("v1", self.nv), ca.SX.sym("h")
            out = (q1 - self.integrate(q0, h * 0.5 * (v0 + v1)))[list(rows)]
            return ["q0", "q1", "v0", "v1", "h"], [q0, q1, v0, v1, h], out

        return self._knot_function(("midpoint_step", rows), build)

    def contact_offset(self, rows: tuple[int, ...]) -> ca.Function:
        """Rows of the stacked contact positions at q minus those at an anchor configuration."""

        def build():
            q, anchor = ca.SX.sym("q", self.nq), ca.SX.sym("anchor", self.nq)
            out = (self.contact_position(q) - self.contact_position(anchor))[list(rows)]
            return ["q", "anchor"], [q, anchor], out

        return self._knot_function(("contact_offset", rows), build)

    def contact_height(self, row: int) -> ca.Function:
        """Row `row` of the stacked contact positions (a contact's height)."""

        def build():
            q = ca.SX.sym("q", self.nq)
            return ["q"], [q], self.contact_position(q)[row]

        return self._knot_function(("contact_height", row), build)

    def flight_invariants(self) -> ca.Function:
        """At a flight knot t = k h after the take-off state (q0, v0): the COM's velocity
        minus that of the take-off's ballistic line, its position minus the parabola (both
        along the directions the base translates in), and the angular momentum about the COM
        minus the take-off's (in units of a body turning at 1 rad/s)."""

        def build():
            q, v = ca.SX.sym("q", self.nq), ca.SX.sym("v", self.nv)
            q0, v0 = ca.SX.sym("q0", self.nq), ca.SX.sym("v0", self.nv)
            h, k = ca.SX.sym("h"), ca.SX.sym("k")
            t = h * k
            g = ca.DM([0.0, 0.0, -self.gravity_m_s2])
            c0, cd0 = self.com(q0), self.com_velocity(q0, v0)
            axes = ca.DM(np.array(self.com_axes).reshape(-1, 3))
            rows = [
                ca.mtimes(axes, self.com_velocity(q, v) - (cd0 + g * t)),
                ca.mtimes(axes, self.com(q) - (c0 + cd0 * t + 0.5 * g * t**2)),
            ]
            if self.angular_momentum.numel_out(0):
                scale = self.total_mass_kg * 0.1  # ~ kg m^2/s of a body turning at 1 rad/s
                rows.append((self.angular_momentum(q, v) - self.angular_momentum(q0, v0)) / scale)
            return ["q", "v", "q0", "v0", "h", "k"], [q, v, q0, v0, h, k], ca.vertcat(*rows)

        return self._knot_function(("flight_invariants",), build)

    @property
    def weight_n(self) -> float:
        return self.total_mass_kg * self.gravity_m_s2

    def contact_rows(self, names) -> list[int]:
        """Rows of the stacked 3D contact vectors that belong to the named contacts."""
        return [3 * self.contact_index[n] + r for n in names for r in range(3)]
