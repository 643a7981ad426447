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
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

try:  # only in conda builds of Pinocchio
    import pinocchio.casadi as cpin
except ImportError:  # pragma: no cover - depends on the installation
    cpin = None

Expr = Any  # ca.SX | ca.MX | ca.DM (numpy arrays are accepted as inputs)
Transform = tuple[Expr, Expr]  # (R 3x3, p 3x1): maps child coordinates to parent coordinates

HAS_PINOCCHIO_CASADI = cpin is not None
BACKENDS = ("native", "pinocchio") if HAS_PINOCCHIO_CASADI else ("native",)

_SMALL_ANGLE_SQ = 1e-6  # below this squared angle the exponential maps use Taylor series


# ----------------------------------------------------------------------------- small algebra
def _dm(x: Any) -> Expr:
    """Numpy arrays and lists become DM columns; CasADi objects pass through."""
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        return x
    return ca.DM(np.asarray(x, dtype=float))


def _skew(w: Expr) -> Expr:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0)
    )


def _compose(a: Transform, b: Transform) -> Transform:
    return ca.mtimes(a[0], b[0]), a[1] + ca.mtimes(a[0], b[1])


def _act_motion(m: Transform, v: Expr) -> Expr:
    """Motion from child to parent coordinates (Pinocchio `SE3.act` on a Motion)."""
    w = ca.mtimes(m[0], v[3:])
    return ca.vertcat(ca.mtimes(m[0], v[:3]) + ca.cross(m[1], w), w)


def _act_inv_motion(m: Transform, v: Expr) -> Expr:
    """Motion from parent to child coordinates (Pinocchio `SE3.actInv` on a Motion)."""
    return ca.vertcat(ca.mtimes(m[0].T, v[:3] - ca.cross(m[1], v[3:])), ca.mtimes(m[0].T, v[3:]))


def _act_force(m: Transform, f: Expr) -> Expr:
    """Force from child to parent coordinates (Pinocchio `SE3.act` on a Force)."""
    lin = ca.mtimes(m[0], f[:3])
    return ca.vertcat(lin, ca.mtimes(m[0], f[3:]) + ca.cross(m[1], lin))


def _act_forces(m: Transform, f: Expr) -> Expr:
    """`_act_force` applied to each column of a 6 x k matrix."""
    lin = ca.mtimes(m[0], f[:3, :])
    return ca.vertcat(lin, ca.mtimes(m[0], f[3:, :]) + ca.mtimes(_skew(m[1]), lin))


def _cross_motion(v: Expr, m: Expr) -> Expr:
    return ca.vertcat(ca.cross(v[3:], m[:3]) + ca.cross(v[:3], m[3:]), ca.cross(v[3:], m[3:]))


def _cross_force(v: Expr, f: Expr) -> Expr:
    return ca.vertcat(ca.cross(v[3:], f[:3]), ca.cross(v[3:], f[3:]) + ca.cross(v[:3], f[:3]))


def _axis_rotation(axis: np.ndarray, c: Expr, s: Expr) -> Expr:
    """Rodrigues' formula for a constant unit axis and (cos, sin) of the angle."""
    a = ca.DM(axis)
    return c * ca.DM.eye(3) + s * _skew(a) + (1 - c) * ca.mtimes(a, a.T)


def _quat_rotation(quat: Expr) -> Expr:
    """Rotation matrix of a unit quaternion stored (x, y, z, w) like Pinocchio."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def _quat_multiply(a: Expr, b: Expr) -> Expr:
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return ca.vertcat(aw * bv + bw * av + ca.cross(av, bv), aw * bw - ca.dot(av, bv))


def _series(t2: Expr, exact: Callable[[Expr], Expr], taylor: Sequence[float]) -> Expr:
    """f(theta) from `exact(theta)`, or its even Taylor series in theta^2 near zero.

    Keeps values and derivatives finite at theta = 0 (the exact forms are 0/0 there).
    """
    small = t2 < _SMALL_ANGLE_SQ
    theta = ca.sqrt(ca.if_else(small, 1.0, t2))
    approx = sum(coef * t2**k for k, coef in enumerate(taylor))
    return ca.if_else(small, approx, exact(theta))


def _quat_exp(w: Expr) -> Expr:
    """Unit quaternion (x, y, z, w) of the rotation exp([w]) ."""
    t2 = ca.dot(w, w)
    half_sinc = _series(t2, lambda t: ca.sin(t / 2) / t, (0.5, -1 / 48, 1 / 3840))
    cos_half = _series(t2, lambda t: ca.cos(t / 2), (1.0, -1 / 8, 1 / 384))
    return ca.vertcat(half_sinc * w, cos_half)


def _se3_exp_translation(w: Expr, v: Expr) -> Expr:
    """Translation part of exp6([v; w]): V(w) v with V the left Jacobian of SO(3)."""
    t2 = ca.dot(w, w)
    a = _series(t2, lambda t: (1 - ca.cos(t)) / t**2, (0.5, -1 / 24, 1 / 720))
    b = _series(t2, lambda t: (t - ca.sin(t)) / t**3, (1 / 6, -1 / 120, 1 / 5040))
    wv = ca.cross(w, v)
    return v + a * wv + b * ca.cross(w, wv)


def _quat_log(quat: Expr) -> Expr:
    """Rotation vector w with exp([w]) = R(quat), |w| <= pi (the inverse of `_quat_exp`)."""
    sign = ca.if_else(quat[3] < 0, -1.0, 1.0)  # q and -q are one rotation: take w >= 0
    u, w = sign * quat[:3], sign * quat[3]
    n2 = ca.dot(u, u)
    small = n2 < _SMALL_ANGLE_SQ
    n = ca.sqrt(ca.if_else(small, 1.0, n2))
    # 2 atan2(n, w) / n, and its series in x = n / w near the identity (atan(x)/x).
    x2 = n2 / (w * w)
    approx = (2.0 / w) * (1.0 - x2 / 3.0 + x2 * x2 / 5.0)
    return ca.if_else(small, approx, 2.0 * ca.atan2(n, w) / n) * u


def _se3_log_translation(w: Expr, p: Expr) -> Expr:
    """Linear part v of log6(M) = [v; w] for M = (exp([w]), p): V(w)^-1 p."""
    t2 = ca.dot(w, w)
    c = _series(
        t2,
        lambda t: (1 - t * ca.sin(t) / (2 * (1 - ca.cos(t)))) / t**2,
        (1 / 12, 1 / 720, 1 / 30240),
    )
    wp = ca.cross(w, p)
    return p - 0.5 * wp + c * ca.cross(w, wp)


def _quat_conjugate(quat: Expr) -> Expr:
    return ca.vertcat(-quat[:3], quat[3])


# ----------------------------------------------------------------------------- joints
@dataclass(frozen=True)
class _Joint:
    """What the twin needs to know about one joint of the model."""

    kind: str  # revolute | revolute_unbounded | prismatic | free_flyer | spherical | planar
    #            | translation
    idx_q: int
    idx_v: int
    nq: int
    nv: int
    parent: int
    axis: np.ndarray | None
    subspace: np.ndarray  # 6 x nv motion subspace S, constant in the joint frame


_AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


def _parse_joint(model: pin.Model, i: int) -> _Joint:
    jm = model.joints[i]
    name = jm.shortname().removeprefix("JointModel")
    axis = None
    if name in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
        axis = _AXES[name[1]]
        kind = "revolute" if name[0] == "R" else "prismatic"
    elif name in ("RUBX", "RUBY", "RUBZ"):
        axis, kind = _AXES[name[3]], "revolute_unbounded"
    elif name in ("RevoluteUnaligned", "PrismaticUnaligned", "RevoluteUnboundedUnaligned"):
        axis = np.asarray(jm.extract().axis, dtype=float).copy()
        kind = {"RevoluteUnaligned": "revolute", "PrismaticUnaligned": "prismatic"}.get(
            name, "revolute_unbounded"
        )
    elif name in ("FreeFlyer", "Spherical", "Planar", "Translation"):
        kind = {
            "FreeFlyer": "free_flyer",
            "Spherical": "spherical",
            "Planar": "planar",
            "Translation": "translation",
        }[name]
    else:
        raise NotImplementedError(
            f"joint {model.names[i]!r} of type {name} is not supported by the CasADi twin"
        )
    s = np.zeros((6, jm.nv))
    if kind in ("revolute", "revolute_unbounded"):
        s[3:, 0] = axis
    elif kind == "prismatic":
        s[:3, 0] = axis
    elif kind == "free_flyer":
        s = np.eye(6)
    elif kind == "spherical":
        s[3:, :] = np.eye(3)
    elif kind == "translation":
        s[:3, :] = np.eye(3)
    else:  # planar: vx, vy, wz in the joint frame
        s[0, 0], s[1, 1], s[5, 2] = 1.0, 1.0, 1.0
    return _Joint(kind, jm.idx_q, jm.idx_v, jm.nq, jm.nv, model.parents[i], axis, s)


def _joint_transform(j: _Joint, qj: Expr) -> Transform:
    """Placement of the joint's child frame in its rest frame, M_J(q)."""
    zero = ca.DM.zeros(3, 1)
    if j.kind == "revolute":
        return _axis_rotation(j.axis, ca.cos(qj[0]), ca.sin(qj[0])), zero
    if j.kind == "revolute_unbounded":
        return _axis_rotation(j.axis, qj[0], qj[1]), zero
    if j.kind == "prismatic":
        return ca.DM.eye(3), ca.DM(j.axis) * qj[0]
    if j.kind == "free_flyer":
        return _quat_rotation(qj[3:7]), qj[:3]
    if j.kind == "spherical":
        return _quat_rotation(qj), zero
    if j.kind == "translation":
        return ca.DM.eye(3), qj[:3]
    c, s = qj[2], qj[3]  # planar
    rot = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    return rot, ca.vertcat(qj[0], qj[1], 0)


def _joint_integrate(j: _Joint, qj: Expr, vj: Expr) -> Expr:
    """`pin.integrate` for one joint: q (+) v on its Lie group."""
    if j.kind in ("revolute", "prismatic", "translation"):
        return qj + vj
    if j.kind == "revolute_unbounded":
        c, s = ca.cos(vj[0]), ca.sin(vj[0])
        return ca.vertcat(qj[0] * c - qj[1] * s, qj[1] * c + qj[0] * s)
    if j.kind == "spherical":
        return _quat_multiply(qj, _quat_exp(vj))
    if j.kind == "free_flyer":
        rot = _quat_rotation(qj[3:7])
        p = qj[:3] + ca.mtimes(rot, _se3_exp_translation(vj[3:], vj[:3]))
        return ca.vertcat(p, _quat_multiply(qj[3:7], _quat_exp(vj[3:])))
    # planar: SE(2) exponential, then compose in the current frame
    th2 = vj[2] ** 2
    sinc = _series(th2, lambda t: ca.sin(t) / t, (1.0, -1 / 6, 1 / 120))
    cosc = _series(th2, lambda t: (1 - ca.cos(t)) / t**2, (0.5, -1 / 24, 1 / 720)) * vj[2]
    tx = sinc * vj[0] - cosc * vj[1]
    ty = cosc * vj[0] + sinc * vj[1]
    c0, s0 = qj[2], qj[3]
    c1, s1 = ca.cos(vj[2]), ca.sin(vj[2])
    return ca.vertcat(
        qj[0] + c0 * tx - s0 * ty, qj[1] + s0 * tx + c0 * ty, c0 * c1 - s0 * s1, s0 * c1 + c0 * s1
    )


def _joint_difference(j: _Joint, q0: Expr, q1: Expr) -> Expr:
    """`pin.difference` for one joint: the velocity v with q0 (+) v = q1 on its Lie group."""
    if j.kind in ("revolute", "prismatic", "translation"):
        return q1 - q0
    if j.kind == "revolute_unbounded":  # angle of the rotation from (c0, s0) to (c1, s1)
        return ca.atan2(q0[0] * q1[1] - q0[1] * q1[0], q0[0] * q1[0] + q0[1] * q1[1])
    if j.kind == "spherical":
        return _quat_log(_quat_multiply(_quat_conjugate(q0), q1))
    if j.kind == "free_flyer":
        w = _quat_log(_quat_multiply(_quat_conjugate(q0[3:7]), q1[3:7]))
        p = ca.mtimes(_quat_rotation(q0[3:7]).T, q1[:3] - q0[:3])
        return ca.vertcat(_se3_log_translation(w, p), w)
    # planar: SE(2) log of M0^-1 M1
    c0, s0, c1, s1 = q0[2], q0[3], q1[2], q1[3]
    theta = ca.atan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
    dx, dy = q1[0] - q0[0], q1[1] - q0[1]
    px, py = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    th2 = theta**2
    # V(theta)^-1 = [[a, b], [-b, a]] with a = (theta/2) sin / (1 - cos), b = theta / 2.
    a = _series(th2, lambda t: t * ca.sin(t) / (2 * (1 - ca.cos(t))), (1.0, -1 / 12, -1 / 720))
    b = 0.5 * theta
    return ca.vertcat(a * px + b * py, -b * px + a * py, theta)


# A spatial inertia is kept as (m, h, J): mass, first moment h = m c and rotational inertia J
# about the frame origin (J = I_c - m [c]x [c]x), i.e. the 6x6 matrix [[m, -[h]x], [[h]x, J]].
# This is linear in the bodies, so composite inertias are sums, and cheaper than 6x6 products.
def _inertia_about_origin(mass: Expr, lever: Expr, inertia: Expr) -> tuple[Expr, Expr, Expr]:
    cx = _skew(lever)
    return mass, mass * lever, inertia - mass * ca.mtimes(cx, cx)


def _inertia_times(y: tuple[Expr, Expr, Expr], m: Expr) -> Expr:
    """Spatial inertia times motion(s) (6 x k): the momentum / force [m v - h x w; h x v + J w]."""
    mass, h, rot_inertia = y
    hx = _skew(h)
    return ca.vertcat(
        mass * m[:3, :] - ca.mtimes(hx, m[3:, :]),
        ca.mtimes(hx, m[:3, :]) + ca.mtimes(rot_inertia, m[3:, :]),
    )


def _inertia_to_parent(t: Transform, y: tuple[Expr, Expr, Expr]) -> tuple[Expr, Expr, Expr]:
    """Express a spatial inertia in the parent frame of transform t (Pinocchio `SE3.act`)."""
    mass, h, rot_inertia = y
    rot, p = t
    rh = ca.mtimes(rot, h)
    px, rhx = _skew(p), _skew(rh)
    j = ca.mtimes([rot, rot_inertia, rot.T]) - ca.mtimes(rhx, px) - ca.mtimes(px, rhx)
    return mass, rh + mass * p, j - mass * ca.mtimes(px, px)


def _se3(m: pin.SE3) -> Transform:
    return ca.DM(m.rotation), ca.DM(m.translation)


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
        self.joints: list[_Joint | None] = [None] + [
            _parse_joint(model, i) for i in range(1, model.njoints)
        ]
        self._placements = [_se3(model.jointPlacements[i]) for i in range(model.njoints)]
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
                self._inertias.append(tuple(_dm(x) for x in spatial_inertias[spatial]))
            else:
                self._inertias.append(
                    _inertia_about_origin(_dm(mass), _dm(lever), _dm(rot_inertia))
                )
        self._frame_placements = [_se3(f.placement) for f in model.frames]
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
        return (nominal[0] if rot is None else _dm(rot), nominal[1] if pos is None else _dm(pos))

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
        return _compose(self._placements[i], _joint_transform(j, q[j.idx_q : j.idx_q + j.nq]))

    def _forward(
        self, q: Expr, v: Expr | None = None, a: Expr | None = None, a0: Expr | None = None
    ) -> tuple[list[Transform], list[Transform], list[Expr], list[Expr]]:
        """One forward pass: local and world placements, body velocities and accelerations.

        Velocities and accelerations are spatial, in each joint frame; the root acceleration is
        `a0` (e.g. minus gravity for RNEA), zero by default.
        """
        q = _dm(q)
        n = self.model.njoints
        local: list = [None] * n
        world: list = [(ca.DM.eye(3), ca.DM.zeros(3, 1))] + [None] * (n - 1)
        vel: list = [ca.DM.zeros(6, 1)] + [None] * (n - 1)
        acc: list = [ca.DM.zeros(6, 1) if a0 is None else a0] + [None] * (n - 1)
        for i in range(1, n):
            jt = self.joints[i]
            local[i] = self._local(i, q)
            world[i] = _compose(world[jt.parent], local[i])
            if v is None:
                continue
            s = ca.DM(jt.subspace)
            vj = ca.mtimes(s, _dm(v)[jt.idx_v : jt.idx_v + jt.nv])
            vel[i] = _act_inv_motion(local[i], vel[jt.parent]) + vj
            acc[i] = _act_inv_motion(local[i], acc[jt.parent]) + _cross_motion(vel[i], vj)
            if a is not None:
                acc[i] += ca.mtimes(s, _dm(a)[jt.idx_v : jt.idx_v + jt.nv])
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
        return _compose(self._forward(q)[1][i], fmi)

    def frame_position(self, q: Expr, frame: int | str) -> Expr:
        """World position of a frame origin."""
        return self.frame_placement(q, frame)[1]

    def frame_jacobian(self, q: Expr, frame: int | str) -> Expr:
        """6 x nv Jacobian [linear; angular] of a frame, LOCAL_WORLD_ALIGNED."""
        i, fmi = self._frame_in_joint(frame)
        world = self._forward(q)[1]
        p_frame = _compose(world[i], fmi)[1]
        blocks: dict[int, Expr] = {}
        while i > 0:
            jt = self.joints[i]
            rot, pos = world[i]
            s = ca.DM(jt.subspace)
            ang = ca.mtimes(rot, s[3:, :])
            lin = ca.mtimes(rot, s[:3, :]) - ca.mtimes(_skew(p_frame - pos), ang)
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
        q, v_dt = _dm(q), _dm(v_dt)
        parts = []
        for jt in self.joints[1:]:
            parts.append(
                _joint_integrate(
                    jt, q[jt.idx_q : jt.idx_q + jt.nq], v_dt[jt.idx_v : jt.idx_v + jt.nv]
                )
            )
        return ca.vertcat(*parts)

    def difference(self, q0: Expr, q1: Expr) -> Expr:
        """Velocity v (over unit time) that takes q0 to q1: `integrate(q0, v) = q1`, as
        `pin.difference` (joint by joint on its Lie group; rotations of at most pi)."""
        q0, q1 = _dm(q0), _dm(q1)
        parts = []
        for jt in self.joints[1:]:
            sl = slice(jt.idx_q, jt.idx_q + jt.nq)
            parts.append(_joint_difference(jt, q0[sl], q1[sl]))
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
            h = _inertia_times(inertia, vel[i])
            force.append(_inertia_times(inertia, acc[i]) + _cross_force(vel[i], h))
        for frame, f_world in point_forces:
            i, fmi = self._frame_in_joint(frame)
            f_local = ca.mtimes(world[i][0].T, _dm(f_world))
            force[i] = force[i] - ca.vertcat(f_local, ca.cross(fmi[1], f_local))
        tau = [None] * n
        a = _dm(a)
        for i in range(n - 1, 0, -1):
            jt = self.joints[i]
            tj = ca.mtimes(ca.DM(jt.subspace).T, force[i])
            arm = self.armature[jt.idx_v : jt.idx_v + jt.nv]
            if np.any(arm):
                tj = tj + ca.DM(arm) * a[jt.idx_v : jt.idx_v + jt.nv]
            tau[i] = tj
            if jt.parent > 0:
                force[jt.parent] = force[jt.parent] + _act_force(local[i], force[i])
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
                moved = _inertia_to_parent(local[i], composite[i])
                composite[parent] = tuple(
                    a + b for a, b in zip(composite[parent], moved, strict=True)
                )
        blocks: dict[tuple[int, int], Expr] = {}
        for i in range(1, n):
            ji = self.joints[i]
            f = _inertia_times(composite[i], ca.DM(ji.subspace))
            j = i
            while j > 0:
                jj = self.joints[j]
                blocks[jj.idx_v, ji.idx_v] = ca.mtimes(ca.DM(jj.subspace).T, f)
                if jj.parent > 0:
                    f = _act_forces(local[j], f)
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
                jac = ca.mtimes(rot.T, jac + ca.mtimes(_skew(d), jac_w))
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
                w = ca.mtimes(self.frame_jacobian(q, plane)[3:, :], _dm(v))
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


# ----------------------------------------------------------------------------- pinocchio.casadi
class PinocchioCasadiTwin(CasadiTwin):
    """Same interface on `pinocchio.casadi` (conda builds); no design-parameter overrides.

    Each primitive is compiled once from SX symbols with Pinocchio's algorithms and then called
    on the inputs, so SX, MX and DM inputs all work; the closure methods are inherited.
    """

    backend = "pinocchio"

    def __init__(self, model: pin.Model, **overrides: Any) -> None:  # pragma: no cover
        if cpin is None:
            raise ImportError("pinocchio.casadi is not available in this installation")
        if any(overrides.values()):
            raise NotImplementedError(
                "the pinocchio.casadi backend has no design-parameter overrides; "
                "use CasadiTwin (backend='native')"
            )
        super().__init__(model)
        self._cmodel = cpin.Model(model)
        self._cdata = self._cmodel.createData()
        self._cache: dict[tuple, ca.Function] = {}

    def _call(self, key: tuple, build: Callable[..., Any], *inputs: Expr):  # pragma: no cover
        """Compile `build(*SX symbols)` once per key, then evaluate it on `inputs`."""
        if key not in self._cache:
            syms = [ca.SX.sym(f"x{k}", _dm(x).shape[0]) for k, x in enumerate(inputs)]
            out = build(*syms)
            outs = list(out) if isinstance(out, tuple) else [out]
            self._cache[key] = ca.Function(key[0], syms, [ca.SX(o) for o in outs])
        res = self._cache[key](*[_dm(x) for x in inputs])
        return tuple(res) if isinstance(res, tuple) else res

    def _fk(self, q, v=None, a=None):  # pragma: no cover
        m, d = self._cmodel, self._cdata
        if v is None:
            cpin.forwardKinematics(m, d, q)
        else:
            cpin.forwardKinematics(m, d, q, v, a if a is not None else ca.SX.zeros(self.nv))
        cpin.updateFramePlacements(m, d)
        return d

    def frame_placement(self, q, frame):  # pragma: no cover
        k = self.frame_index(frame)

        def build(qs):
            om = self._fk(qs).oMf[k]
            return om.rotation, om.translation

        return self._call(("frame_placement", k), build, q)

    def joint_placement(self, q, joint):  # pragma: no cover
        i = self._joint_index(joint)

        def build(qs):
            om = self._fk(qs).oMi[i]
            return om.rotation, om.translation

        return self._call(("joint_placement", i), build, q)

    def frame_jacobian(self, q, frame):  # pragma: no cover
        k = self.frame_index(frame)

        def build(qs):
            cpin.computeJointJacobians(self._cmodel, self._cdata, qs)
            cpin.updateFramePlacements(self._cmodel, self._cdata)
            return cpin.getFrameJacobian(
                self._cmodel, self._cdata, k, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
            )

        return self._call(("frame_jacobian", k), build, q)

    def _frame_kin(self, name, getter, q, v, frame, a):  # pragma: no cover
        k = self.frame_index(frame)
        a = ca.DM.zeros(self.nv) if a is None else a

        def build(qs, vs, as_):
            d = self._fk(qs, vs, as_)
            mo = getter(self._cmodel, d, k, pin.ReferenceFrame.LOCAL_WORLD_ALIGNED)
            return ca.vertcat(mo.linear, mo.angular)

        return self._call((name, k), build, q, v, a)

    def frame_velocity(self, q, v, frame):  # pragma: no cover
        return self._frame_kin("frame_velocity", cpin.getFrameVelocity, q, v, frame, None)[:3]

    def frame_acceleration(self, q, v, frame, a=None):  # pragma: no cover
        return self._frame_kin("frame_acceleration", cpin.getFrameAcceleration, q, v, frame, a)

    def frame_classical_acceleration(self, q, v, frame, a=None):  # pragma: no cover
        return self._frame_kin(
            "frame_classical_acceleration", cpin.getFrameClassicalAcceleration, q, v, frame, a
        )[:3]

    def com(self, q):  # pragma: no cover
        return self._call(
            ("com",), lambda qs: cpin.centerOfMass(self._cmodel, self._cdata, qs, False), q
        )

    def integrate(self, q, v_dt):  # pragma: no cover
        return self._call(
            ("integrate",), lambda qs, vs: cpin.integrate(self._cmodel, qs, vs), q, v_dt
        )

    def rnea(self, q, v, a, point_forces=()):  # pragma: no cover
        tau = self._call(
            ("rnea",),
            lambda qs, vs, as_: cpin.rnea(self._cmodel, self._cdata, qs, vs, as_),
            q,
            v,
            a,
        )
        for frame, f_world in point_forces:
            tau = tau - ca.mtimes(self.frame_jacobian(q, frame)[:3, :].T, _dm(f_world))
        return tau

    def mass_matrix(self, q):  # pragma: no cover
        def build(qs):
            m = cpin.crba(self._cmodel, self._cdata, qs)
            upper = ca.triu(ca.SX(m))
            return upper + upper.T - ca.diag(ca.diag(upper))

        return self._call(("mass_matrix",), build, q)


def make_twin(model: pin.Model, backend: str = "native", **overrides: Any) -> CasadiTwin:
    """A twin on the requested backend: "native" (always) or "pinocchio" (conda builds)."""
    if backend == "native":
        return CasadiTwin(model, **overrides)
    if backend == "pinocchio":
        return PinocchioCasadiTwin(model, **overrides)
    raise ValueError(f"unknown backend {backend!r}; available: {BACKENDS}")
