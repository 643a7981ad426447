"""A CasADi twin of a `pinocchio.Model`: kinematics and dynamics as symbolic expressions.

The PyPI `pin` wheel has no `pinocchio.casadi`, so :class:`CasadiTwin` reads the model (joint
types and axes, joint placements, parents, inertias, frames, gravity, armature) and rebuilds the
recursive algorithms in spatial algebra with CasADi operations. Every method accepts SX, MX, DM
or numpy inputs and returns an expression of the same kind. Joint placements, body inertias and
frame placements can be overridden by CasADi expressions, so link lengths and masses can be
decision variables (co-design).

Conventions follow Pinocchio: spatial motions and forces are 6-vectors [linear; angular], joint
velocities are expressed in the child joint frame (free-flyer: local frame), Jacobians are
LOCAL_WORLD_ALIGNED (origin of the frame, world axes).

When `pinocchio.casadi` is importable (a conda build), :func:`make_twin` with
``backend="pinocchio"`` returns :class:`PinocchioCasadiTwin`, the same interface on Pinocchio's
own templated algorithms.
"""

from __future__ import annotations

import inspect
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.joints import (
    Joint,
    joint_difference,
    joint_integrate,
    joint_transform,
    parse_joint,
)
from trajopt.dynamics.spatial import (
    Expr,
    Transform,
    act_force,
    act_forces,
    act_inv_motion,
    compose,
    cross_force,
    cross_motion,
    dm,
    inertia_about_origin,
    inertia_times,
    inertia_to_parent,
    se3,
    skew,
)

try:  # only in conda builds of Pinocchio
    import pinocchio.casadi as cpin
except ImportError:  # pragma: no cover - depends on the installation
    cpin = None  # trajopt.dynamics.pinocchio_twin then refuses to build


HAS_PINOCCHIO_CASADI = cpin is not None
BACKENDS = ("native", "pinocchio") if HAS_PINOCCHIO_CASADI else ("native",)

# ----------------------------------------------------------------------------- the twin
class CasadiTwin:
    """CasADi expressions for the kinematics and dynamics of a `pinocchio.Model`.

    `placements` maps a joint (id or name) to `(R, p)` replacing its placement in the parent
    joint frame; `inertias` maps a joint to `(mass, lever, I3)` (inertia about the centre of
    mass, joint frame) replacing its body inertia; `spatial_inertias` maps a joint to
    `(mass, h, J)` (first moment h = mass * lever and rotational inertia J about the joint
    origin: linear in the body's parts, so polynomial where the parts' sizes are);
    `frame_placements` maps a frame (id or name) to `(R, p)` in its parent joint frame. Any
    entry of `placements`, `inertias` and `frame_placements` may be None to keep the model's
    value.
    Free CasADi symbols in these overrides become the design parameters `p` of the compiled
    functions (order: `parameters` if given, else order of appearance).
    """

    backend = "native"

    def __init__(
        self,
        model: pin.Model,
        placements: Mapping[int | str, tuple] | None = None,
        inertias: Mapping[int | str, tuple] | None = None,
        frame_placements: Mapping[int | str, tuple] | None = None,
        parameters: Expr | None = None,
        spatial_inertias: Mapping[int | str, tuple] | None = None,
    ) -> None:
        self.model = model
        self.nq, self.nv = model.nq, model.nv
        self.joints: list[Joint | None] = [None] + [
            parse_joint(model, i) for i in range(1, model.njoints)
        ]
        self._placements = [se3(model.jointPlacements[i]) for i in range(model.njoints)]
        for key, (rot, pos) in (placements or {}).items():
            i = self._joint_index(key)
            self._placements[i] = self._override(self._placements[i], rot, pos)
        self._inertias = []
        for i in range(model.njoints):
            nominal = model.inertias[i]
            mass, lever, rot_inertia = nominal.mass, nominal.lever, nominal.inertia
            if inertias and (key := self._find_key(inertias, i, model.names[i])) is not None:
                over = inertias[key]
                mass = mass if over[0] is None else over[0]
                lever = lever if over[1] is None else over[1]
                rot_inertia = rot_inertia if over[2] is None else over[2]
            spatial = self._find_key(spatial_inertias or {}, i, model.names[i])
            if spatial is not None:
                if inertias and self._find_key(inertias, i, model.names[i]) is not None:
                    raise ValueError(
                        f"joint {model.names[i]!r}: override inertias or spatial_inertias"
                    )
                self._inertias.append(tuple(dm(x) for x in spatial_inertias[spatial]))
            else:
                self._inertias.append(
                    inertia_about_origin(dm(mass), dm(lever), dm(rot_inertia))
                )
        self._frame_placements = [se3(f.placement) for f in model.frames]
        for key, (rot, pos) in (frame_placements or {}).items():
            k = self.frame_index(key)
            self._frame_placements[k] = self._override(self._frame_placements[k], rot, pos)
        self.gravity = ca.DM(np.asarray(model.gravity.vector, dtype=float))
        self.armature = np.asarray(model.armature, dtype=float)
        overrides = [x for pair in self._placements + self._frame_placements for x in pair]
        overrides += [x for triple in self._inertias for x in triple]
        self._sym = ca.MX if any(isinstance(x, ca.MX) for x in overrides) else ca.SX
        if parameters is None:
            symbolic = [x for x in overrides if not isinstance(x, ca.DM)]
            if symbolic and self._sym is ca.SX:
                parameters = ca.vertcat(*ca.symvar(ca.vertcat(*[ca.vec(x) for x in symbolic])))
            elif symbolic:
                raise ValueError("MX overrides need an explicit `parameters` vector")
        self.parameters = parameters if parameters is not None else self._sym(0, 1)

    # -- indices
    @staticmethod
    def _find_key(mapping: Mapping, index: int, name: str) -> int | str | None:
        return index if index in mapping else name if name in mapping else None

    @staticmethod
    def _override(nominal: Transform, rot: Expr | None, pos: Expr | None) -> Transform:
        return (nominal[0] if rot is None else dm(rot), nominal[1] if pos is None else dm(pos))

    def _joint_index(self, key: int | str) -> int:
        if isinstance(key, str):
            if not self.model.existJointName(key):
                raise KeyError(f"model has no joint {key!r}")
            return self.model.getJointId(key)
        return int(key)

    def frame_index(self, frame: int | str) -> int:
        """Frame id from an id or a name."""
        if isinstance(frame, str):
            if not self.model.existFrame(frame):
                raise KeyError(f"model has no frame {frame!r}")
            return self.model.getFrameId(frame)
        return int(frame)

    # -- recursive passes
    def _local(self, i: int, q: Expr) -> Transform:
        j = self.joints[i]
        return compose(self._placements[i], joint_transform(j, q[j.idx_q : j.idx_q + j.nq]))

    def _forward(
        self, q: Expr, v: Expr | None = None, a: Expr | None = None, a0: Expr | None = None
    ) -> tuple[list[Transform], list[Transform], list[Expr], list[Expr]]:
        """One forward pass: local and world placements, body velocities and accelerations.

        Velocities and accelerations are spatial, in each joint frame; the root acceleration is
        `a0` (e.g. minus gravity for RNEA), zero by default.
        """
        q = dm(q)
        n = self.model.njoints
        local: list = [None] * n
        world: list = [(ca.DM.eye(3), ca.DM.zeros(3, 1))] + [None] * (n - 1)
        vel: list = [ca.DM.zeros(6, 1)] + [None] * (n - 1)
        acc: list = [ca.DM.zeros(6, 1) if a0 is None else a0] + [None] * (n - 1)
        for i in range(1, n):
            jt = self.joints[i]
            local[i] = self._local(i, q)
            world[i] = compose(world[jt.parent], local[i])
            if v is None:
                continue
            s = ca.DM(jt.subspace)
            vj = ca.mtimes(s, dm(v)[jt.idx_v : jt.idx_v + jt.nv])
            vel[i] = act_inv_motion(local[i], vel[jt.parent]) + vj
            acc[i] = act_inv_motion(local[i], acc[jt.parent]) + cross_motion(vel[i], vj)
            if a is not None:
                acc[i] += ca.mtimes(s, dm(a)[jt.idx_v : jt.idx_v + jt.nv])
        return local, world, vel, acc

    def _frame_in_joint(self, frame: int | str) -> tuple[int, Transform]:
        k = self.frame_index(frame)
        return self.model.frames[k].parentJoint, self._frame_placements[k]

    # -- kinematics
    def joint_placement(self, q: Expr, joint: int | str) -> Transform:
        """World placement (R, p) of a joint frame."""
        return self._forward(q)[1][self._joint_index(joint)]

    def frame_placement(self, q: Expr, frame: int | str) -> Transform:
        """World placement (R, p) of a frame, like `data.oMf` after `updateFramePlacements`."""
        i, fmi = self._frame_in_joint(frame)
        return compose(self._forward(q)[1][i], fmi)

    def frame_position(self, q: Expr, frame: int | str) -> Expr:
        """World position of a frame origin."""
        return self.frame_placement(q, frame)[1]

    def frame_jacobian(self, q: Expr, frame: int | str) -> Expr:
        """6 x nv Jacobian [linear; angular] of a frame, LOCAL_WORLD_ALIGNED."""
        i, fmi = self._frame_in_joint(frame)
        world = self._forward(q)[1]
        p_frame = compose(world[i], fmi)[1]
        blocks: dict[int, Expr] = {}
        while i > 0:
            jt = self.joints[i]
            rot, pos = world[i]
            s = ca.DM(jt.subspace)
            ang = ca.mtimes(rot, s[3:, :])
            lin = ca.mtimes(rot, s[:3, :]) - ca.mtimes(skew(p_frame - pos), ang)
            blocks[jt.idx_v] = ca.vertcat(lin, ang)
            i = jt.parent
        return self._assemble_columns(blocks)

    def _assemble_columns(self, blocks: dict[int, Expr]) -> Expr:
        cols, col = [], 0
        for start in sorted(blocks):
            if start > col:
                cols.append(ca.DM.zeros(6, start - col))
            cols.append(blocks[start])
            col = start + blocks[start].shape[1]
        if col < self.nv:
            cols.append(ca.DM.zeros(6, self.nv - col))
        return ca.horzcat(*cols)

    def _frame_motion(self, q: Expr, v: Expr, a: Expr | None, frame: int | str):
        """Velocity and acceleration of a frame origin, joint frame axes, and joint rotation."""
        i, fmi = self._frame_in_joint(frame)
        _, world, vel, acc = self._forward(q, v, a)
        r = fmi[1]
        vf = ca.vertcat(vel[i][:3] + ca.cross(vel[i][3:], r), vel[i][3:])
        af = ca.vertcat(acc[i][:3] + ca.cross(acc[i][3:], r), acc[i][3:])
        return vf, af, world[i][0]

    def frame_velocity(self, q: Expr, v: Expr, frame: int | str) -> Expr:
        """World-aligned linear velocity of a frame origin (= J[:3] v)."""
        vf, _, rot = self._frame_motion(q, v, None, frame)
        return ca.mtimes(rot, vf[:3])

    def frame_acceleration(self, q: Expr, v: Expr, frame: int | str, a: Expr | None = None) -> Expr:
        """Spatial acceleration [linear; angular] of a frame, LOCAL_WORLD_ALIGNED (a=0 default).

        Matches `pin.getFrameAcceleration(..., LOCAL_WORLD_ALIGNED)`; the angular part is the
        angular acceleration of the frame in world axes.
        """
        _, af, rot = self._frame_motion(q, v, a, frame)
        return ca.vertcat(ca.mtimes(rot, af[:3]), ca.mtimes(rot, af[3:]))

    def frame_classical_acceleration(
        self, q: Expr, v: Expr, frame: int | str, a: Expr | None = None
    ) -> Expr:
        """World-aligned linear acceleration of a frame origin, d2p/dt2 (a=0 default).

        At a = 0 this is the drift dJ/dt v of a point constraint J a + dJ/dt v = 0; matches
        `pin.getFrameClassicalAcceleration(..., LOCAL_WORLD_ALIGNED)[:3]`.
        """
        vf, af, rot = self._frame_motion(q, v, a, frame)
        return ca.mtimes(rot, af[:3] + ca.cross(vf[3:], vf[:3]))

    def com(self, q: Expr) -> Expr:
        """Centre of mass in the world frame, like `pin.centerOfMass`.

        Sums the bodies of joints 1..n: mass lumped on the universe (links welded to the world)
        does not move and is left out, as Pinocchio does.
        """
        world = self._forward(q)[1]
        total, moment = 0, 0
        for i in range(1, self.model.njoints):
            mass, first_moment, _ = self._inertias[i]
            rot, pos = world[i]
            total = total + mass
            moment = moment + mass * pos + ca.mtimes(rot, first_moment)
        return moment / total

    def integrate(self, q: Expr, v_dt: Expr) -> Expr:
        """Configuration reached from q along the constant velocity v_dt for unit time."""
        q, v_dt = dm(q), dm(v_dt)
        parts = []
        for jt in self.joints[1:]:
            parts.append(
                joint_integrate(
                    jt, q[jt.idx_q : jt.idx_q + jt.nq], v_dt[jt.idx_v : jt.idx_v + jt.nv]
                )
            )
        return ca.vertcat(*parts)

    def difference(self, q0: Expr, q1: Expr) -> Expr:
        """Velocity v (over unit time) that takes q0 to q1: `integrate(q0, v) = q1`, as
        `pin.difference` (joint by joint on its Lie group; rotations of at most pi)."""
        q0, q1 = dm(q0), dm(q1)
        parts = []
        for jt in self.joints[1:]:
            sl = slice(jt.idx_q, jt.idx_q + jt.nq)
            parts.append(joint_difference(jt, q0[sl], q1[sl]))
        return ca.vertcat(*parts)

    # -- dynamics
    def rnea(
        self,
        q: Expr,
        v: Expr,
        a: Expr,
        point_forces: Iterable[tuple[int | str, Expr]] = (),
    ) -> Expr:
        """Joint forces for accelerations a (gravity and armature included), like `pin.rnea`.

        `point_forces` are (frame, f) pairs: a world-axes force f applied at a frame origin on
        the robot; the result is then tau = rnea(q, v, a) - sum J_frame[:3]^T f.
        """
        local, world, vel, acc = self._forward(q, v, a, a0=-self.gravity)
        n = self.model.njoints
        force = []
        for i in range(n):
            if i == 0:
                force.append(ca.DM.zeros(6, 1))
                continue
            inertia = self._inertias[i]
            h = inertia_times(inertia, vel[i])
            force.append(inertia_times(inertia, acc[i]) + cross_force(vel[i], h))
        for frame, f_world in point_forces:
            i, fmi = self._frame_in_joint(frame)
            f_local = ca.mtimes(world[i][0].T, dm(f_world))
            force[i] = force[i] - ca.vertcat(f_local, ca.cross(fmi[1], f_local))
        tau = [None] * n
        a = dm(a)
        for i in range(n - 1, 0, -1):
            jt = self.joints[i]
            tj = ca.mtimes(ca.DM(jt.subspace).T, force[i])
            arm = self.armature[jt.idx_v : jt.idx_v + jt.nv]
            if np.any(arm):
                tj = tj + ca.DM(arm) * a[jt.idx_v : jt.idx_v + jt.nv]
            tau[i] = tj
            if jt.parent > 0:
                force[jt.parent] = force[jt.parent] + act_force(local[i], force[i])
        order = sorted(range(1, n), key=lambda i: self.joints[i].idx_v)
        return ca.vertcat(*[tau[i] for i in order])

    def nonlinear_effects(self, q: Expr, v: Expr) -> Expr:
        """Coriolis, centrifugal and gravity terms C(q, v) v + g(q) = rnea(q, v, 0)."""
        return self.rnea(q, v, ca.DM.zeros(self.nv, 1))

    def gravity_torque(self, q: Expr) -> Expr:
        """Generalised gravity g(q) = rnea(q, 0, 0)."""
        zero = ca.DM.zeros(self.nv, 1)
        return self.rnea(q, zero, zero)

    def mass_matrix(self, q: Expr) -> Expr:
        """Full symmetric joint-space inertia matrix (CRBA, armature on the diagonal)."""
        local = self._forward(q)[0]
        n = self.model.njoints
        composite = [None] + [self._inertias[i] for i in range(1, n)]
        for i in range(n - 1, 0, -1):
            parent = self.joints[i].parent
            if parent > 0:
                moved = inertia_to_parent(local[i], composite[i])
                composite[parent] = tuple(
                    a + b for a, b in zip(composite[parent], moved, strict=True)
                )
        blocks: dict[tuple[int, int], Expr] = {}
        for i in range(1, n):
            ji = self.joints[i]
            f = inertia_times(composite[i], ca.DM(ji.subspace))
            j = i
            while j > 0:
                jj = self.joints[j]
                blocks[jj.idx_v, ji.idx_v] = ca.mtimes(ca.DM(jj.subspace).T, f)
                if jj.parent > 0:
                    f = act_forces(local[j], f)
                j = jj.parent
        order = sorted((jt.idx_v, jt.nv) for jt in self.joints[1:])
        rows = []
        for r, nr in order:
            row = []
            for c, nc in order:
                if (r, c) in blocks:
                    row.append(blocks[r, c])
                elif (c, r) in blocks:
                    row.append(blocks[c, r].T)
                else:
                    row.append(ca.DM.zeros(nr, nc))
            rows.append(ca.horzcat(*row))
        return ca.vertcat(*rows) + ca.diag(ca.DM(self.armature))

    # -- loop closures (backend-independent, built on the frame methods)
    def _closure_frames(self, closure) -> tuple[int, int, int | None]:
        f1 = closure.frame1_id if closure.frame1_id >= 0 else self.frame_index(closure.frame1)
        f2 = closure.frame2_id if closure.frame2_id >= 0 else self.frame_index(closure.frame2)
        plane = None
        if closure.plane_frame is not None:
            plane = (
                closure.plane_frame_id
                if closure.plane_frame_id >= 0
                else self.frame_index(closure.plane_frame)
            )
        return f1, f2, plane

    @staticmethod
    def _rows(expr: Expr, plane: int | None) -> Expr:
        """Keep the in-plane x and z rows of a plane-frame vector (all 3 rows without plane)."""
        return expr if plane is None else ca.vertcat(expr[0, :], expr[2, :])

    def closure_residual(self, q: Expr, closures: Sequence) -> Expr:
        """Stacked closure residuals R_plane^T (p1 - p2) (x, z rows) or p1 - p2 (world)."""
        out = []
        for c in closures:
            f1, f2, plane = self._closure_frames(c)
            d = self.frame_position(q, f1) - self.frame_position(q, f2)
            if plane is not None:
                d = ca.mtimes(self.frame_placement(q, plane)[0].T, d)
            out.append(self._rows(d, plane))
        return ca.vertcat(*out)

    def closure_jacobian(self, q: Expr, closures: Sequence) -> Expr:
        """J with d(residual)/dt = J v (rows x nv), including the rotation of the plane frame."""
        out = []
        for c in closures:
            f1, f2, plane = self._closure_frames(c)
            jac = self.frame_jacobian(q, f1)[:3, :] - self.frame_jacobian(q, f2)[:3, :]
            if plane is not None:
                d = self.frame_position(q, f1) - self.frame_position(q, f2)
                jac_w = self.frame_jacobian(q, plane)[3:, :]
                rot = self.frame_placement(q, plane)[0]
                jac = ca.mtimes(rot.T, jac + ca.mtimes(skew(d), jac_w))
            out.append(self._rows(jac, plane))
        return ca.vertcat(*out)

    def closure_drift(self, q: Expr, v: Expr, closures: Sequence) -> Expr:
        """dJ/dt v, so that the acceleration-level closure reads J a + dJ/dt v = 0."""
        out = []
        for c in closures:
            f1, f2, plane = self._closure_frames(c)
            acc = self.frame_classical_acceleration(q, v, f1) - self.frame_classical_acceleration(
                q, v, f2
            )
            if plane is not None:
                d = self.frame_position(q, f1) - self.frame_position(q, f2)
                dv = self.frame_velocity(q, v, f1) - self.frame_velocity(q, v, f2)
                w = ca.mtimes(self.frame_jacobian(q, plane)[3:, :], dm(v))
                w_dot = self.frame_acceleration(q, v, plane)[3:]
                u = dv + ca.cross(d, w)
                acc = acc + ca.cross(dv, w) + ca.cross(d, w_dot) - ca.cross(w, u)
                acc = ca.mtimes(self.frame_placement(q, plane)[0].T, acc)
            out.append(self._rows(acc, plane))
        return ca.vertcat(*out)

    # -- compiled functions
    _ALIASES = {"M": "mass_matrix", "nle": "nonlinear_effects", "g": "gravity_torque"}
    _STATE_ARGS = {"q": "nq", "v": "nv", "a": "nv", "v_dt": "nv", "q0": "nq", "q1": "nq"}

    def function(self, name: str, *args: Any, **kwargs: Any) -> ca.Function:
        """Compile a method into a `ca.Function` of its state arguments (q, v, a, v_dt).

        State arguments with a default (a=None of the frame accelerations) keep it. Other
        arguments (frame, closures, ...) are fixed from `args`/`kwargs`; the design
        parameters, if any, are a last input `p`. Aliases: "M", "nle", "g".
        Example: ``twin.function("frame_position", "foot")(q)``.
        """
        method_name = self._ALIASES.get(name, name)
        method = getattr(self, method_name)
        inputs, names, call_args = [], [], []
        fixed = list(args)
        for pname, param in inspect.signature(method).parameters.items():
            if pname in self._STATE_ARGS and param.default is inspect.Parameter.empty:
                sym = self._sym.sym(pname, getattr(self, self._STATE_ARGS[pname]))
                inputs.append(sym)
                names.append(pname)
                call_args.append(sym)
            elif pname in kwargs:
                call_args.append(kwargs[pname])
            elif fixed:
                call_args.append(fixed.pop(0))
            elif param.default is not inspect.Parameter.empty:
                call_args.append(param.default)
            else:
                raise TypeError(f"{method_name} needs argument {pname!r}")
        out = method(*call_args)
        outs = list(out) if isinstance(out, tuple) else [out]
        if self.parameters.numel() > 0:
            inputs.append(self.parameters)
            names.append("p")
        out_names = [method_name] if len(outs) == 1 else [f"out{k}" for k in range(len(outs))]
        opts = {"cse": True} if self._sym is ca.SX else {}
        return ca.Function(method_name, inputs, outs, names, out_names, opts)

    def functions(self) -> dict[str, ca.Function]:
        """The frame-independent functions: M, rnea, nle, g, com, integrate, difference."""
        return {
            "M": self.function("M"),
            "rnea": self.function("rnea"),
            "nle": self.function("nle"),
            "g": self.function("g"),
            "com": self.function("com"),
            "integrate": self.function("integrate"),
            "difference": self.function("difference"),
        }


def make_twin(model: pin.Model, backend: str = "native", **overrides: Any) -> CasadiTwin:
    """A twin on the requested backend: "native" (always) or "pinocchio" (conda builds)."""
    if backend == "native":
        return CasadiTwin(model, **overrides)
    if backend == "pinocchio":
        from trajopt.dynamics.pinocchio_twin import PinocchioCasadiTwin

        return PinocchioCasadiTwin(model, **overrides)
    raise ValueError(f"unknown backend {backend!r}; available: {BACKENDS}")
