"""Closed-form kinematics of the 5-bar leg (the paper's eqs 1-4), on numpy or CasADi.

Two frames are used:

* **our joint convention** (the URDF): the leg's `hip_link` frame, x forward, z up, the front
  motor at (+l0/2, 0) and the rear motor at (-l0/2, 0). Joint angles rotate about +y, zero =
  link straight down, positive = the link swings backwards (towards -x). A link of length l
  at absolute angle phi points along (-sin phi, -cos phi) in (x, z).
* **the paper's frame** (eqs 1-4): Motor 1 at the origin, Motor 2 at (l0, 0), angles measured
  from the paper's x axis towards its z axis; see :mod:`trajopt.model.convention` for the map.

Assembly branch (`branch`): +1 puts the paw on the side of the knee-to-knee line where
cross(K_rear - K_front, P - K_front) > 0, i.e. *below* the knees when the front knee is in
front: the diamond's working mode. -1 is the other assembly mode (paw flipped above the knees).
The mode only changes through a singularity (calves collinear), so the robot stays in one.

Every function dispatches on its arguments: numpy scalars/arrays (vectorised, with checks) or
CasADi SX/MX (symbolic, no checks), so the lengths may be symbolic too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from types import SimpleNamespace
from typing import Any

import casadi as ca
import numpy as np

Num = Any  # float, numpy array, or CasADi SX/MX/DM expression

_NP = SimpleNamespace(
    sin=np.sin,
    cos=np.cos,
    sqrt=np.sqrt,
    atan=np.arctan,
    atan2=np.arctan2,
    asin=np.arcsin,
    acos=np.arccos,
    symbolic=False,
)
_CA = SimpleNamespace(
    sin=ca.sin,
    cos=ca.cos,
    sqrt=ca.sqrt,
    atan=ca.atan,
    atan2=ca.atan2,
    asin=ca.asin,
    acos=ca.acos,
    symbolic=True,
)

# Closure tolerance (m^2 on the squared in-plane half-chord): tiny negative values from
# round-off at the singular boundary are clamped to zero, larger ones are "cannot close".
_CLOSE_TOL = 1e-12


def _is_symbolic(x: Any) -> bool:
    return isinstance(x, (ca.SX, ca.MX, ca.DM))


def ops(*xs: Any) -> SimpleNamespace:
    """The math module for these arguments: CasADi if any is a CasADi type, else numpy."""
    return _CA if any(_is_symbolic(x) for x in xs) else _NP


def _matrix(rows: list[list[Num]], m: SimpleNamespace) -> Num:
    """2-D matrix from nested rows: `ca.blockcat` symbolically, else shape (r, c, *batch)."""
    if m.symbolic:
        return ca.blockcat(rows)
    return np.array([[np.asarray(v, dtype=float) for v in row] for row in rows])


def cross2(ux: Num, uz: Num, vx: Num, vz: Num) -> Num:
    """z-free 2-D cross product in the leg plane, u_x v_z - u_z v_x."""
    return ux * vz - uz * vx


def _circle_intersection(
    c1: tuple[Num, Num], r1: Num, c2: tuple[Num, Num], r2: Num, sign: Num, m: SimpleNamespace
) -> tuple[Num, Num, Num, Num]:
    """Point p with |p - c1| = r1, |p - c2| = r2 and sign(cross(c2 - c1, p - c1)) = sign.

    Returns (px, pz, h2, d): h2 < 0 means the circles do not meet (d = centre distance).
    """
    dx, dz = c2[0] - c1[0], c2[1] - c1[1]
    with np.errstate(invalid="ignore", divide="ignore"):
        d = m.sqrt(dx * dx + dz * dz)
        a = (r1 * r1 - r2 * r2 + d * d) / (2.0 * d)
        h2 = r1 * r1 - a * a
        if m.symbolic:
            h = m.sqrt(h2)
        else:
            h = np.sqrt(np.where(h2 < 0.0, np.where(h2 > -_CLOSE_TOL, 0.0, np.nan), h2))
        ux, uz = dx / d, dz / d
    # (-uz, ux) is u rotated so that cross(u, (-uz, ux)) = +1.
    px = c1[0] + a * ux - sign * h * uz
    pz = c1[1] + a * uz + sign * h * ux
    return px, pz, h2, d


def _link_angle(dx: Num, dz: Num, m: SimpleNamespace) -> Num:
    """Absolute angle phi of a link along (dx, dz) = l (-sin phi, -cos phi)."""
    return m.atan2(-dx, -dz)


def _relative_angle(tx: Num, tz: Num, cx: Num, cz: Num, m: SimpleNamespace) -> Num:
    """Joint angle in (-pi, pi] taking link direction t to link direction c (about +y)."""
    return m.atan2(cross2(cx, cz, tx, tz), tx * cx + tz * cz)


def _fmt(x: Any) -> str:
    return f"{float(x):.6g}"


def _first(bad: np.ndarray, *xs: Any) -> tuple[float, ...]:
    """The values of `xs` at the first True of `bad` (all broadcast together)."""
    arrays = np.broadcast_arrays(bad, *(np.asarray(x, dtype=float) for x in xs))
    i = int(np.flatnonzero(arrays[0])[0])
    return tuple(float(a.ravel()[i]) for a in arrays[1:])


@dataclass(frozen=True)
class LegPose:
    """Closed 5-bar pose in the hip_link x-z plane (our convention), from :meth:`FiveBar.fk`."""

    paw: tuple[Num, Num]
    knee_front: tuple[Num, Num]
    knee_rear: tuple[Num, Num]
    knee_front_angle: Num  # joint angle of {side}_knee_front (relative to the front thigh)
    knee_rear_angle: Num  # joint angle of {side}_knee_rear
    calf_front_angle: Num  # absolute calf angles (motor + knee)
    calf_rear_angle: Num


@dataclass(frozen=True)
class FiveBar:
    """A planar 5-bar leg: motor spacing l0, thighs l1 (front), l2 (rear), calves l3, l4."""

    l0: Num
    l1: Num
    l2: Num
    l3: Num
    l4: Num

    def __post_init__(self) -> None:
        lengths = self.lengths
        if any(_is_symbolic(v) and not isinstance(v, ca.DM) for v in lengths):
            return  # symbolic lengths: nothing to check
        vals = [float(v) for v in lengths]
        names = "l0={:.4g}, l1={:.4g}, l2={:.4g}, l3={:.4g}, l4={:.4g} m".format(*vals)
        if not all(math.isfinite(v) and v > 0.0 for v in vals):
            raise ValueError(f"5-bar lengths must be positive and finite, got {names}")
        lo, hi = self.knee_distance_range
        if hi < abs(vals[3] - vals[4]) or lo > vals[3] + vals[4]:
            raise ValueError(
                f"5-bar with {names} cannot close for any motor angles: the knee distance spans "
                f"[{lo:.4g}, {hi:.4g}] m but the calves need it in "
                f"[|l3 - l4|, l3 + l4] = [{abs(vals[3] - vals[4]):.4g}, {vals[3] + vals[4]:.4g}] m"
            )

    @classmethod
    def from_leg(cls, leg: dict) -> FiveBar:
        """Geometry of one entry of `RobotModel.legs` (keys l0..l4)."""
        return cls(*(float(leg[k]) for k in ("l0", "l1", "l2", "l3", "l4")))

    @property
    def lengths(self) -> tuple[Num, Num, Num, Num, Num]:
        return (self.l0, self.l1, self.l2, self.l3, self.l4)

    @property
    def knee_distance_range(self) -> tuple[float, float]:
        """(min, max) knee distance over all motor angles (knees on two circles l0 apart)."""
        l0, l1, l2 = float(self.l0), float(self.l1), float(self.l2)
        return max(0.0, l0 - l1 - l2, abs(l1 - l2) - l0), l0 + l1 + l2

    @property
    def motor_front(self) -> tuple[Num, Num]:
        return (0.5 * self.l0, 0.0)

    @property
    def motor_rear(self) -> tuple[Num, Num]:
        return (-0.5 * self.l0, 0.0)

    # ---- forward kinematics -------------------------------------------------------------
    def knees(self, q_front: Num, q_rear: Num) -> tuple[tuple[Num, Num], tuple[Num, Num]]:
        """Knee positions (x, z) in hip_link for the motor joint angles."""
        m = ops(q_front, q_rear, *self.lengths)
        kf = (0.5 * self.l0 - self.l1 * m.sin(q_front), -self.l1 * m.cos(q_front))
        kr = (-0.5 * self.l0 - self.l2 * m.sin(q_rear), -self.l2 * m.cos(q_rear))
        return kf, kr

    def knee_distance(self, q_front: Num, q_rear: Num) -> Num:
        """Knee-to-knee distance (where the paper's spring is attached)."""
        m = ops(q_front, q_rear, *self.lengths)
        kf, kr = self.knees(q_front, q_rear)
        return m.sqrt((kf[0] - kr[0]) ** 2 + (kf[1] - kr[1]) ** 2)

    def closes(self, q_front: Num, q_rear: Num) -> np.ndarray:
        """Whether the loop closes: |l3 - l4| <= knee distance <= l3 + l4 (numeric only)."""
        d = np.asarray(self.knee_distance(q_front, q_rear))
        l3, l4 = float(self.l3), float(self.l4)
        return (d <= l3 + l4 + 1e-12) & (d >= abs(l3 - l4) - 1e-12) & (d > 0.0)

    def fk(self, q_front: Num, q_rear: Num, branch: int = 1, strict: bool = True) -> LegPose:
        """Closed pose from the two motor joint angles (our convention).

        Numerically, a pose that cannot close raises ValueError (`strict`) or gives NaN.
        """
        m = ops(q_front, q_rear, *self.lengths)
        kf, kr = self.knees(q_front, q_rear)
        px, pz, h2, d = _circle_intersection(kf, self.l3, kr, self.l4, branch, m)
        if strict and not m.symbolic:
            bad = ~np.isfinite(np.asarray(px))
            if np.any(bad):
                qf, qr, dd = _first(bad, q_front, q_rear, d)
                l3, l4 = float(self.l3), float(self.l4)
                raise ValueError(
                    f"5-bar (l0..l4 = {', '.join(_fmt(v) for v in self.lengths)} m) cannot close "
                    f"at q_front={qf:.6g}, q_rear={qr:.6g} rad: knee distance {dd:.6g} m is "
                    f"outside [|l3 - l4|, l3 + l4] = [{abs(l3 - l4):.4g}, {l3 + l4:.4g}] m "
                    f"({int(np.sum(bad))} of {np.size(bad)} poses)"
                )
        (mfx, mfz), (mrx, mrz) = self.motor_front, self.motor_rear
        return LegPose(
            paw=(px, pz),
            knee_front=kf,
            knee_rear=kr,
            knee_front_angle=_relative_angle(kf[0] - mfx, kf[1] - mfz, px - kf[0], pz - kf[1], m),
            knee_rear_angle=_relative_angle(kr[0] - mrx, kr[1] - mrz, px - kr[0], pz - kr[1], m),
            calf_front_angle=_link_angle(px - kf[0], pz - kf[1], m),
            calf_rear_angle=_link_angle(px - kr[0], pz - kr[1], m),
        )

    def paw(self, q_front: Num, q_rear: Num, branch: int = 1) -> tuple[Num, Num]:
        """Paw position (x, z) in hip_link."""
        return self.fk(q_front, q_rear, branch).paw

    def jacobian(self, q_front: Num, q_rear: Num, branch: int = 1) -> Num:
        """d paw(x, z) / d (q_front, q_rear), a 2x2 matrix (batch axes last for arrays).

        From the two calf-length constraints |P - K_i|^2 = l_i^2 differentiated:
        A dP = B dq, A = [(P - K_f)^T; (P - K_r)^T], B = diag((P - K_i) . dK_i/dq_i).
        Singular when the calves are collinear (det A = 0).
        """
        m = ops(q_front, q_rear, *self.lengths)
        pose = self.fk(q_front, q_rear, branch)
        (px, pz), (kfx, kfz), (krx, krz) = pose.paw, pose.knee_front, pose.knee_rear
        e1x, e1z, e2x, e2z = px - kfx, pz - kfz, px - krx, pz - krz
        b1 = e1x * (-self.l1 * m.cos(q_front)) + e1z * (self.l1 * m.sin(q_front))
        b2 = e2x * (-self.l2 * m.cos(q_rear)) + e2z * (self.l2 * m.sin(q_rear))
        det = cross2(e1x, e1z, e2x, e2z)
        return _matrix([[b1 * e2z / det, -b2 * e1z / det], [-b1 * e2x / det, b2 * e1x / det]], m)

    # ---- inverse kinematics -------------------------------------------------------------
    def ik(
        self, x: Num, z: Num, front: int = 1, rear: int = 1, strict: bool = True
    ) -> tuple[Num, Num]:
        """Motor joint angles (q_front, q_rear) placing the paw at (x, z) in hip_link.

        `front`/`rear` = +1 puts that knee on the outer side of its motor-to-paw line (the
        diamond: front knee forward, rear knee backward, when the paw is below); -1 inner.
        """
        m = ops(x, z, *self.lengths)
        out = []
        for (mx, mz), l_thigh, l_calf, s, name in (
            (self.motor_front, self.l1, self.l3, front, "front"),
            (self.motor_rear, self.l2, self.l4, -rear, "rear"),
        ):
            kx, kz, _, d = _circle_intersection((mx, mz), l_thigh, (x, z), l_calf, s, m)
            bad = None if m.symbolic else ~np.isfinite(np.asarray(kx))
            if strict and bad is not None and np.any(bad):
                px, pz, dd = _first(bad, x, z, d)
                lt, lc = float(l_thigh), float(l_calf)
                raise ValueError(
                    f"paw ({px:.6g}, {pz:.6g}) m is out of reach of the {name} chain: its "
                    f"distance to the motor, {dd:.6g} m, must be in [|l_thigh - l_calf|, "
                    f"l_thigh + l_calf] = [{abs(lt - lc):.4g}, {lt + lc:.4g}] m"
                )
            out.append(_link_angle(kx - mx, kz - mz, m))
        return out[0], out[1]

    def knee_sides(self, q_front: Num, q_rear: Num, branch: int = 1) -> tuple[Num, Num]:
        """The (front, rear) IK knee branches (+1/-1) of a forward pose, numerically."""
        pose = self.fk(q_front, q_rear, branch)
        (px, pz), (kfx, kfz), (krx, krz) = pose.paw, pose.knee_front, pose.knee_rear
        (mfx, mfz), (mrx, mrz) = self.motor_front, self.motor_rear
        front = np.sign(cross2(px - mfx, pz - mfz, kfx - mfx, kfz - mfz))
        rear = -np.sign(cross2(px - mrx, pz - mrz, krx - mrx, krz - mrz))
        return front, rear


# ---- the paper's equations, literally, in the paper's frame ---------------------------------
def paper_abc(theta1: Num, theta2: Num, g: FiveBar) -> tuple[Num, Num, Num]:
    """Eq. 3: the coefficients a, b, c of b cos(theta4) + a sin(theta4) + c = 0."""
    m = ops(theta1, theta2, *g.lengths)
    l0, l1, l2, l3, l4 = g.lengths
    s1, c1, s2, c2 = m.sin(theta1), m.cos(theta1), m.sin(theta2), m.cos(theta2)
    a = 2 * l4 * l2 * s2 - 2 * l1 * l4 * s1
    b = 2 * l4 * l0 - 2 * l1 * l4 * c1 + 2 * l4 * l2 * c2
    c = (
        l0**2
        + l1**2
        + l2**2
        - l3**2
        + l4**2
        - 2 * l1 * l2 * s1 * s2
        - 2 * l1 * l0 * c1
        + 2 * l2 * l0 * c2
        - 2 * l1 * l2 * c1 * c2
    )
    return a, b, c


def paper_fk(theta1: Num, theta2: Num, g: FiveBar, sign: int = 1) -> tuple[Num, Num, Num, Num]:
    """Eqs. 1-4 as printed: (theta3, theta4, x_p, z_p) in the paper's frame.

    `sign` is the +- of eq. 2. Eq. 4 uses arcsin, so theta3 is right only where
    cos(theta3) >= 0 (the front calf points towards Motor 2's side); :func:`paper_fk_atan2`
    is the branch-safe form. Eq. 2 is singular where b = c (theta4 = pi).
    """
    m = ops(theta1, theta2, *g.lengths)
    l0, l1, l2, l3, l4 = g.lengths
    a, b, c = paper_abc(theta1, theta2, g)
    with np.errstate(divide="ignore", invalid="ignore"):
        theta4 = 2 * m.atan((a + sign * m.sqrt(a**2 + b**2 - c**2)) / (b - c))
    theta3 = m.asin((l4 * m.sin(theta4) + l2 * m.sin(theta2) - l1 * m.sin(theta1)) / l3)
    return (
        theta3,
        theta4,
        l1 * m.cos(theta1) + l3 * m.cos(theta3),
        l1 * m.sin(theta1) + l3 * m.sin(theta3),
    )


def paper_fk_atan2(
    theta1: Num, theta2: Num, g: FiveBar, sign: int = 1
) -> tuple[Num, Num, Num, Num]:
    """Eqs. 1-4 without their branch pitfalls: theta4 = atan2(a, b) + sign acos(-c / |(a, b)|),
    theta3 from atan2 of the loop equation. `sign` = +1 is our assembly `branch` = +1.
    """
    m = ops(theta1, theta2, *g.lengths)
    l0, l1, l2, l3, l4 = g.lengths
    a, b, c = paper_abc(theta1, theta2, g)
    theta4 = m.atan2(a, b) + sign * m.acos(-c / m.sqrt(a**2 + b**2))
    xp = l0 + l2 * m.cos(theta2) + l4 * m.cos(theta4)
    zp = l2 * m.sin(theta2) + l4 * m.sin(theta4)
    theta3 = m.atan2(zp - l1 * m.sin(theta1), xp - l1 * m.cos(theta1))
    return theta3, theta4, xp, zp
