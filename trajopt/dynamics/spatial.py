"""Spatial algebra for the CasADi twin: rigid transforms, motion and force actions,
quaternions with their exponential and logarithm maps, and spatial inertias, as CasADi
expressions in Pinocchio's conventions (6-vectors [linear; angular], transforms (R, p) mapping
child coordinates to parent coordinates)."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

Expr = Any  # ca.SX | ca.MX | ca.DM (numpy arrays are accepted as inputs)
Transform = tuple[Expr, Expr]  # (R 3x3, p 3x1): maps child coordinates to parent coordinates

SMALL_ANGLE_SQ = 1e-6  # below this squared angle the exponential maps use Taylor series

def dm(x: Any) -> Expr:
    """Numpy arrays and lists become DM columns; CasADi objects pass through."""
    if isinstance(x, (ca.SX, ca.MX, ca.DM)):
        return x
    return ca.DM(np.asarray(x, dtype=float))


def skew(w: Expr) -> Expr:
    return ca.vertcat(
        ca.horzcat(0, -w[2], w[1]), ca.horzcat(w[2], 0, -w[0]), ca.horzcat(-w[1], w[0], 0)
    )


def compose(a: Transform, b: Transform) -> Transform:
    return ca.mtimes(a[0], b[0]), a[1] + ca.mtimes(a[0], b[1])


def act_motion(m: Transform, v: Expr) -> Expr:
    """Motion from child to parent coordinates (Pinocchio `SE3.act` on a Motion)."""
    w = ca.mtimes(m[0], v[3:])
    return ca.vertcat(ca.mtimes(m[0], v[:3]) + ca.cross(m[1], w), w)


def act_inv_motion(m: Transform, v: Expr) -> Expr:
    """Motion from parent to child coordinates (Pinocchio `SE3.actInv` on a Motion)."""
    return ca.vertcat(ca.mtimes(m[0].T, v[:3] - ca.cross(m[1], v[3:])), ca.mtimes(m[0].T, v[3:]))


def act_force(m: Transform, f: Expr) -> Expr:
    """Force from child to parent coordinates (Pinocchio `SE3.act` on a Force)."""
    lin = ca.mtimes(m[0], f[:3])
    return ca.vertcat(lin, ca.mtimes(m[0], f[3:]) + ca.cross(m[1], lin))


def act_forces(m: Transform, f: Expr) -> Expr:
    """`act_force` applied to each column of a 6 x k matrix."""
    lin = ca.mtimes(m[0], f[:3, :])
    return ca.vertcat(lin, ca.mtimes(m[0], f[3:, :]) + ca.mtimes(skew(m[1]), lin))


def cross_motion(v: Expr, m: Expr) -> Expr:
    return ca.vertcat(ca.cross(v[3:], m[:3]) + ca.cross(v[:3], m[3:]), ca.cross(v[3:], m[3:]))


def cross_force(v: Expr, f: Expr) -> Expr:
    return ca.vertcat(ca.cross(v[3:], f[:3]), ca.cross(v[3:], f[3:]) + ca.cross(v[:3], f[:3]))


def axis_rotation(axis: np.ndarray, c: Expr, s: Expr) -> Expr:
    """Rodrigues' formula for a constant unit axis and (cos, sin) of the angle."""
    a = ca.DM(axis)
    return c * ca.DM.eye(3) + s * skew(a) + (1 - c) * ca.mtimes(a, a.T)


def quat_rotation(quat: Expr) -> Expr:
    """Rotation matrix of a unit quaternion stored (x, y, z, w) like Pinocchio."""
    x, y, z, w = quat[0], quat[1], quat[2], quat[3]
    return ca.vertcat(
        ca.horzcat(1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)),
        ca.horzcat(2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)),
        ca.horzcat(2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)),
    )


def quat_multiply(a: Expr, b: Expr) -> Expr:
    av, aw, bv, bw = a[:3], a[3], b[:3], b[3]
    return ca.vertcat(aw * bv + bw * av + ca.cross(av, bv), aw * bw - ca.dot(av, bv))


def series(t2: Expr, exact: Callable[[Expr], Expr], taylor: Sequence[float]) -> Expr:
    """f(theta) from `exact(theta)`, or its even Taylor series in theta^2 near zero.

    Keeps values and derivatives finite at theta = 0 (the exact forms are 0/0 there).
    """
    small = t2 < SMALL_ANGLE_SQ
    theta = ca.sqrt(ca.if_else(small, 1.0, t2))
    approx = sum(coef * t2**k for k, coef in enumerate(taylor))
    return ca.if_else(small, approx, exact(theta))


def quat_exp(w: Expr) -> Expr:
    """Unit quaternion (x, y, z, w) of the rotation exp([w]) ."""
    t2 = ca.dot(w, w)
    half_sinc = series(t2, lambda t: ca.sin(t / 2) / t, (0.5, -1 / 48, 1 / 3840))
    cos_half = series(t2, lambda t: ca.cos(t / 2), (1.0, -1 / 8, 1 / 384))
    return ca.vertcat(half_sinc * w, cos_half)


def se3_exp_translation(w: Expr, v: Expr) -> Expr:
    """Translation part of exp6([v; w]): V(w) v with V the left Jacobian of SO(3)."""
    t2 = ca.dot(w, w)
    a = series(t2, lambda t: (1 - ca.cos(t)) / t**2, (0.5, -1 / 24, 1 / 720))
    b = series(t2, lambda t: (t - ca.sin(t)) / t**3, (1 / 6, -1 / 120, 1 / 5040))
    wv = ca.cross(w, v)
    return v + a * wv + b * ca.cross(w, wv)


def quat_log(quat: Expr) -> Expr:
    """Rotation vector w with exp([w]) = R(quat), |w| <= pi (the inverse of `quat_exp`)."""
    sign = ca.if_else(quat[3] < 0, -1.0, 1.0)  # q and -q are one rotation: take w >= 0
    u, w = sign * quat[:3], sign * quat[3]
    n2 = ca.dot(u, u)
    small = n2 < SMALL_ANGLE_SQ
    n = ca.sqrt(ca.if_else(small, 1.0, n2))
    # 2 atan2(n, w) / n, and its series in x = n / w near the identity (atan(x)/x).
    x2 = n2 / (w * w)
    approx = (2.0 / w) * (1.0 - x2 / 3.0 + x2 * x2 / 5.0)
    return ca.if_else(small, approx, 2.0 * ca.atan2(n, w) / n) * u


def se3_log_translation(w: Expr, p: Expr) -> Expr:
    """Linear part v of log6(M) = [v; w] for M = (exp([w]), p): V(w)^-1 p."""
    t2 = ca.dot(w, w)
    c = series(
        t2,
        lambda t: (1 - t * ca.sin(t) / (2 * (1 - ca.cos(t)))) / t**2,
        (1 / 12, 1 / 720, 1 / 30240),
    )
    wp = ca.cross(w, p)
    return p - 0.5 * wp + c * ca.cross(w, wp)


def quat_conjugate(quat: Expr) -> Expr:
    return ca.vertcat(-quat[:3], quat[3])


# A spatial inertia is kept as (m, h, J): mass, first moment h = m c and rotational inertia J
# about the frame origin (J = I_c - m [c]x [c]x), i.e. the 6x6 matrix [[m, -[h]x], [[h]x, J]].
# This is linear in the bodies, so composite inertias are sums, and cheaper than 6x6 products.
def inertia_about_origin(mass: Expr, lever: Expr, inertia: Expr) -> tuple[Expr, Expr, Expr]:
    cx = skew(lever)
    return mass, mass * lever, inertia - mass * ca.mtimes(cx, cx)


def inertia_times(y: tuple[Expr, Expr, Expr], m: Expr) -> Expr:
    """Spatial inertia times motion(s) (6 x k): the momentum / force [m v - h x w; h x v + J w]."""
    mass, h, rot_inertia = y
    hx = skew(h)
    return ca.vertcat(
        mass * m[:3, :] - ca.mtimes(hx, m[3:, :]),
        ca.mtimes(hx, m[:3, :]) + ca.mtimes(rot_inertia, m[3:, :]),
    )


def inertia_to_parent(t: Transform, y: tuple[Expr, Expr, Expr]) -> tuple[Expr, Expr, Expr]:
    """Express a spatial inertia in the parent frame of transform t (Pinocchio `SE3.act`)."""
    mass, h, rot_inertia = y
    rot, p = t
    rh = ca.mtimes(rot, h)
    px, rhx = skew(p), skew(rh)
    j = ca.mtimes([rot, rot_inertia, rot.T]) - ca.mtimes(rhx, px) - ca.mtimes(px, rhx)
    return mass, rh + mass * p, j - mass * ca.mtimes(px, px)


def se3(m: pin.SE3) -> Transform:
    return ca.DM(m.rotation), ca.DM(m.translation)
