"""The joints of a `pinocchio.Model` as the CasADi twin sees them: kind, indices, axis and
motion subspace, and each kind's placement, `integrate` and `difference` (its Lie group)."""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.spatial import (
    Expr,
    Transform,
    axis_rotation,
    quat_conjugate,
    quat_exp,
    quat_log,
    quat_multiply,
    quat_rotation,
    se3_exp_translation,
    se3_log_translation,
    series,
)


@dataclass(frozen=True)
class Joint:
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


AXES = {"X": np.array([1.0, 0, 0]), "Y": np.array([0, 1.0, 0]), "Z": np.array([0, 0, 1.0])}


def parse_joint(model: pin.Model, i: int) -> Joint:
    jm = model.joints[i]
    name = jm.shortname().removeprefix("JointModel")
    axis = None
    if name in ("RX", "RY", "RZ", "PX", "PY", "PZ"):
        axis = AXES[name[1]]
        kind = "revolute" if name[0] == "R" else "prismatic"
    elif name in ("RUBX", "RUBY", "RUBZ"):
        axis, kind = AXES[name[3]], "revolute_unbounded"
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
    return Joint(kind, jm.idx_q, jm.idx_v, jm.nq, jm.nv, model.parents[i], axis, s)


def joint_transform(j: Joint, qj: Expr) -> Transform:
    """Placement of the joint's child frame in its rest frame, M_J(q)."""
    zero = ca.DM.zeros(3, 1)
    if j.kind == "revolute":
        return axis_rotation(j.axis, ca.cos(qj[0]), ca.sin(qj[0])), zero
    if j.kind == "revolute_unbounded":
        return axis_rotation(j.axis, qj[0], qj[1]), zero
    if j.kind == "prismatic":
        return ca.DM.eye(3), ca.DM(j.axis) * qj[0]
    if j.kind == "free_flyer":
        return quat_rotation(qj[3:7]), qj[:3]
    if j.kind == "spherical":
        return quat_rotation(qj), zero
    if j.kind == "translation":
        return ca.DM.eye(3), qj[:3]
    c, s = qj[2], qj[3]  # planar
    rot = ca.vertcat(ca.horzcat(c, -s, 0), ca.horzcat(s, c, 0), ca.horzcat(0, 0, 1))
    return rot, ca.vertcat(qj[0], qj[1], 0)


def joint_integrate(j: Joint, qj: Expr, vj: Expr) -> Expr:
    """`pin.integrate` for one joint: q (+) v on its Lie group."""
    if j.kind in ("revolute", "prismatic", "translation"):
        return qj + vj
    if j.kind == "revolute_unbounded":
        c, s = ca.cos(vj[0]), ca.sin(vj[0])
        return ca.vertcat(qj[0] * c - qj[1] * s, qj[1] * c + qj[0] * s)
    if j.kind == "spherical":
        return quat_multiply(qj, quat_exp(vj))
    if j.kind == "free_flyer":
        rot = quat_rotation(qj[3:7])
        p = qj[:3] + ca.mtimes(rot, se3_exp_translation(vj[3:], vj[:3]))
        return ca.vertcat(p, quat_multiply(qj[3:7], quat_exp(vj[3:])))
    # planar: SE(2) exponential, then compose in the current frame
    th2 = vj[2] ** 2
    sinc = series(th2, lambda t: ca.sin(t) / t, (1.0, -1 / 6, 1 / 120))
    cosc = series(th2, lambda t: (1 - ca.cos(t)) / t**2, (0.5, -1 / 24, 1 / 720)) * vj[2]
    tx = sinc * vj[0] - cosc * vj[1]
    ty = cosc * vj[0] + sinc * vj[1]
    c0, s0 = qj[2], qj[3]
    c1, s1 = ca.cos(vj[2]), ca.sin(vj[2])
    return ca.vertcat(
        qj[0] + c0 * tx - s0 * ty, qj[1] + s0 * tx + c0 * ty, c0 * c1 - s0 * s1, s0 * c1 + c0 * s1
    )


def joint_difference(j: Joint, q0: Expr, q1: Expr) -> Expr:
    """`pin.difference` for one joint: the velocity v with q0 (+) v = q1 on its Lie group."""
    if j.kind in ("revolute", "prismatic", "translation"):
        return q1 - q0
    if j.kind == "revolute_unbounded":  # angle of the rotation from (c0, s0) to (c1, s1)
        return ca.atan2(q0[0] * q1[1] - q0[1] * q1[0], q0[0] * q1[0] + q0[1] * q1[1])
    if j.kind == "spherical":
        return quat_log(quat_multiply(quat_conjugate(q0), q1))
    if j.kind == "free_flyer":
        w = quat_log(quat_multiply(quat_conjugate(q0[3:7]), q1[3:7]))
        p = ca.mtimes(quat_rotation(q0[3:7]).T, q1[:3] - q0[:3])
        return ca.vertcat(se3_log_translation(w, p), w)
    # planar: SE(2) log of M0^-1 M1
    c0, s0, c1, s1 = q0[2], q0[3], q1[2], q1[3]
    theta = ca.atan2(c0 * s1 - s0 * c1, c0 * c1 + s0 * s1)
    dx, dy = q1[0] - q0[0], q1[1] - q0[1]
    px, py = c0 * dx + s0 * dy, -s0 * dx + c0 * dy
    th2 = theta**2
    # V(theta)^-1 = [[a, b], [-b, a]] with a = (theta/2) sin / (1 - cos), b = theta / 2.
    a = series(th2, lambda t: t * ca.sin(t) / (2 * (1 - ca.cos(t))), (1.0, -1 / 12, -1 / 720))
    b = 0.5 * theta
    return ca.vertcat(a * px + b * py, -b * px + a * py, theta)
