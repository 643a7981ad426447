"""Passive forces: the knee cord spring between two frame origins, and joint friction.

Each law is written once for an array module `xp` (numpy or casadi, which share the names
`exp`, `log1p`, `fmax`, `fabs`, `tanh`, `sign`) and used by a symbolic function (on a
:class:`~trajopt.dynamics.twin.CasadiTwin`, for the OCP) and a numeric one (on Pinocchio, for
the simulator) with the same arguments.

Tension-only springs have a kink at the natural length. `smoothing_m` (metres) replaces the
stretch max(x, 0) by the softplus s(x) = m log(1 + exp(x / m)), so that IPOPT sees a C-infinity
energy 0.5 k s(x)^2; the force is its exact derivative k s(x) sigmoid(x / m). The smooth spring
still pulls a little at and below the natural length (k m log(2) / 2 at x = 0, decaying like
k m exp(2 x / m) when slack) and converges to the exact law as m -> 0: choose m of a few mm.
"""

from __future__ import annotations

from types import ModuleType
from typing import Any

import casadi as ca
import numpy as np
import pinocchio as pin

from trajopt.dynamics.twin import CasadiTwin
from trajopt.model.robot import Spring

Expr = Any


# ----------------------------------------------------------------------------- scalar laws
def _stretch(x: Expr, spring: Spring, smoothing_m: float | None, xp: ModuleType):
    """Effective stretch s(x) and its derivative ds/dx for elongation x = L - L0."""
    if not spring.tension_only:
        return x, 1.0 + 0.0 * x
    if smoothing_m is None:
        s = xp.fmax(x, 0.0)
        return s, xp.fmax(xp.sign(x), 0.0)  # 0 when slack, 1 when taut
    m = smoothing_m
    s = xp.fmax(x, 0.0) + m * xp.log1p(xp.exp(-xp.fabs(x) / m))  # overflow-free softplus
    return s, 1.0 / (1.0 + xp.exp(-x / m))


def spring_law(
    length: Expr, length_rate: Expr, spring: Spring, smoothing_m: float | None, xp: ModuleType
) -> tuple[Expr, Expr]:
    """(energy, tension) of a spring of given length and lengthening rate.

    Tension > 0 pulls the two frames together; it is dE/dL plus the damping force c * dL/dt,
    which acts only while the cord is taut (scaled by ds/dx for tension-only springs).
    """
    s, ds = _stretch(length - spring.natural_length_m, spring, smoothing_m, xp)
    energy = 0.5 * spring.stiffness_n_per_m * s**2
    tension = spring.stiffness_n_per_m * s * ds + spring.damping_ns_per_m * ds * length_rate
    return energy, tension


def friction_torque(
    v: Expr,
    viscous: Expr,
    coulomb: Expr,
    smoothing_rad_s: float | None = None,
    xp: ModuleType = np,
) -> Expr:
    """Joint friction -(b v + tau_c sign(v)); with `smoothing_rad_s` sign -> tanh(v / eps).

    The exact law is for the simulator; the tanh version is smooth for the OCP.
    """
    sign = xp.sign(v) if smoothing_rad_s is None else xp.tanh(v / smoothing_rad_s)
    return -(viscous * v + coulomb * sign)


# ----------------------------------------------------------------------------- symbolic
def _frames(spring: Spring, frame_index) -> tuple[int, int]:
    f1 = spring.frame1_id if spring.frame1_id >= 0 else frame_index(spring.frame1)
    f2 = spring.frame2_id if spring.frame2_id >= 0 else frame_index(spring.frame2)
    return f1, f2


def _geometry(twin: CasadiTwin, q: Expr, spring: Spring):
    f1, f2 = _frames(spring, twin.frame_index)
    d = twin.frame_position(q, f1) - twin.frame_position(q, f2)
    length = ca.norm_2(d)
    jac = ca.mtimes(
        (d / length).T, twin.frame_jacobian(q, f1)[:3, :] - twin.frame_jacobian(q, f2)[:3, :]
    )
    return length, jac


def spring_length(twin: CasadiTwin, q: Expr, spring: Spring) -> Expr:
    """Distance between the spring's two frame origins."""
    return _geometry(twin, q, spring)[0]


def spring_energy(
    twin: CasadiTwin, q: Expr, spring: Spring, smoothing_m: float | None = None
) -> Expr:
    """Elastic energy 0.5 k s(L - L0)^2 (s = identity, max(., 0) or softplus)."""
    return spring_law(spring_length(twin, q, spring), 0.0, spring, smoothing_m, ca)[0]


def spring_generalized_force(
    twin: CasadiTwin,
    q: Expr,
    v: Expr | None,
    spring: Spring,
    smoothing_m: float | None = None,
) -> Expr:
    """Generalised force tau = -J_L^T f of the spring on the robot (nv column).

    J_L = u^T (J1 - J2) is the length Jacobian (dL/dt = J_L v, u the unit vector from frame 2
    to frame 1) and f the tension; without damping tau . v = -dE/dt. v may be None (no damping).
    """
    length, jac = _geometry(twin, q, spring)
    rate = 0.0 if v is None else ca.mtimes(jac, v)
    tension = spring_law(length, rate, spring, smoothing_m, ca)[1]
    return -jac.T * tension


# ----------------------------------------------------------------------------- numeric
def _geometry_numeric(model: pin.Model, data: pin.Data, q: np.ndarray, spring: Spring):
    f1, f2 = _frames(spring, model.getFrameId)
    pin.framesForwardKinematics(model, data, q)
    d = data.oMf[f1].translation - data.oMf[f2].translation
    length = float(np.linalg.norm(d))
    lwa = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    j1 = pin.computeFrameJacobian(model, data, q, f1, lwa)[:3]
    j2 = pin.computeFrameJacobian(model, data, q, f2, lwa)[:3]
    return length, (d / length) @ (j1 - j2)


def spring_energy_numeric(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    spring: Spring,
    smoothing_m: float | None = None,
) -> float:
    """Numeric counterpart of :func:`spring_energy` (Pinocchio kinematics)."""
    length = _geometry_numeric(model, data, q, spring)[0]
    return float(spring_law(length, 0.0, spring, smoothing_m, np)[0])


def spring_generalized_force_numeric(
    model: pin.Model,
    data: pin.Data,
    q: np.ndarray,
    v: np.ndarray | None,
    spring: Spring,
    smoothing_m: float | None = None,
) -> np.ndarray:
    """Numeric counterpart of :func:`spring_generalized_force`, shape (nv,)."""
    length, jac = _geometry_numeric(model, data, q, spring)
    rate = 0.0 if v is None else float(jac @ v)
    tension = spring_law(length, rate, spring, smoothing_m, np)[1]
    return -jac * tension
