"""Workspace of one 5-bar leg: the paw points it reaches, in the leg plane and swept by the hip.

A configuration counts when it satisfies :data:`RULE`. The region is computed twice,
independently: a forward sweep over a motor grid (a cloud of paw points) and an exact
membership test of a grid of paw points by inverse kinematics over the four knee-side
combinations (a raster whose cell count gives the area).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from trajopt.model.convention import joint_ranges
from trajopt.model.fivebar import FiveBar, LegPose, cross2

if TYPE_CHECKING:
    from trajopt.model.robot import RobotModel

RULE = (
    "1. the motors are inside their ranges (the paper's workspace ranges through the "
    "convention mapping, in the URDF as joint limits); "
    "2. the loop closes in the working assembly mode (branch +1: paw below the knee line); "
    "3. both knees are inside their joint limits (URDF +-175 deg: a calf never folds onto its "
    "thigh); "
    "4. the chains do not pass through each other: no link of the front chain (thigh, calf) "
    "crosses a link of the rear chain in the leg plane, the shared paw apart (optional: the "
    "real links sit in parallel planes, allow_crossing=True drops it)."
)


@dataclass(frozen=True)
class LegLimits:
    """Joint ranges (rad) that bound the workspace of one leg."""

    motor_front: tuple[float, float]
    motor_rear: tuple[float, float]
    knee_front: tuple[float, float] = (-math.pi, math.pi)
    knee_rear: tuple[float, float] = (-math.pi, math.pi)
    hip: tuple[float, float] = (-math.pi, math.pi)

    @classmethod
    def paper(cls, knee_limit_rad: float = math.radians(175.0)) -> LegLimits:
        """The paper's motor ranges (convention mapping), knees limited to +-`knee_limit_rad`."""
        r = joint_ranges()
        knee = (-knee_limit_rad, knee_limit_rad)
        return cls(r["motor_front"], r["motor_rear"], knee, knee, r["hip"])

    @classmethod
    def from_robot(cls, robot: RobotModel, leg: dict) -> LegLimits:
        """The URDF joint limits of one leg of a RobotModel."""

        def lim(role: str) -> tuple[float, float]:
            jl = robot.joint_limits[leg[role]]
            return (jl.lower, jl.upper)

        return cls(
            *(lim(k) for k in ("motor_front", "motor_rear", "knee_front", "knee_rear", "hip_joint"))
        )


def _inside(x: np.ndarray, bounds: tuple[float, float], tol: float = 1e-12) -> np.ndarray:
    return (x >= bounds[0] - tol) & (x <= bounds[1] + tol)


def _segments_cross(a, b, c, d) -> np.ndarray:
    """Proper crossing of segments ab and cd (points as (x, z) pairs of arrays)."""

    def orient(p, q, r):
        return cross2(q[0] - p[0], q[1] - p[1], r[0] - p[0], r[1] - p[1])

    return (orient(a, b, c) * orient(a, b, d) < 0) & (orient(c, d, a) * orient(c, d, b) < 0)


def chains_cross(g: FiveBar, pose: LegPose) -> np.ndarray:
    """Whether a link of the front chain crosses a link of the rear chain (rule 4)."""
    mf, mr, kf, kr, p = g.motor_front, g.motor_rear, pose.knee_front, pose.knee_rear, pose.paw
    return (
        _segments_cross(mf, kf, mr, kr)  # thigh vs thigh
        | _segments_cross(mf, kf, kr, p)  # front thigh vs rear calf
        | _segments_cross(kf, p, mr, kr)  # front calf vs rear thigh
    )


def admissible(
    g: FiveBar,
    q_front: np.ndarray,
    q_rear: np.ndarray,
    pose: LegPose,
    limits: LegLimits,
    allow_crossing: bool = False,
) -> np.ndarray:
    """Rules 1-4 for closed poses (`pose` from ``g.fk(..., strict=False)``; NaN = open)."""
    ok = np.isfinite(pose.paw[0]) & _inside(q_front, limits.motor_front)
    ok &= _inside(q_rear, limits.motor_rear)
    ok &= _inside(pose.knee_front_angle, limits.knee_front)
    ok &= _inside(pose.knee_rear_angle, limits.knee_rear)
    if not allow_crossing:
        ok &= ~chains_cross(g, pose)
    return ok


@dataclass(frozen=True)
class Sweep:
    """Forward sweep over a motor grid (flattened arrays, one entry per motor pair)."""

    q_front: np.ndarray
    q_rear: np.ndarray
    paw_x: np.ndarray
    paw_z: np.ndarray
    closes: np.ndarray  # rule 2
    ok: np.ndarray  # rules 1-4
    ok_crossing: np.ndarray  # rules 1-3


def fk_sweep(g: FiveBar, limits: LegLimits, step_rad: float, branch: int = 1) -> Sweep:
    """Paw points of every motor pair on a `step_rad` grid over the motor ranges."""
    qf = np.arange(limits.motor_front[0], limits.motor_front[1] + 1e-12, step_rad)
    qr = np.arange(limits.motor_rear[0], limits.motor_rear[1] + 1e-12, step_rad)
    QF, QR = (a.ravel() for a in np.meshgrid(qf, qr))
    pose = g.fk(QF, QR, branch, strict=False)
    return Sweep(
        QF,
        QR,
        pose.paw[0],
        pose.paw[1],
        np.isfinite(pose.paw[0]),
        admissible(g, QF, QR, pose, limits),
        admissible(g, QF, QR, pose, limits, True),
    )


def reachable(
    g: FiveBar,
    limits: LegLimits,
    x: np.ndarray,
    z: np.ndarray,
    branch: int = 1,
    allow_crossing: bool = False,
) -> np.ndarray:
    """Whether each paw point (x, z) is reached by an admissible pose (exact, by IK)."""
    hit = np.zeros(np.broadcast(x, z).shape, dtype=bool)
    for front in (1, -1):
        for rear in (1, -1):
            qf, qr = g.ik(x, z, front, rear, strict=False)
            pose = g.fk(qf, qr, branch, strict=False)
            with np.errstate(invalid="ignore"):
                same = np.hypot(pose.paw[0] - x, pose.paw[1] - z) < 1e-9  # the IK's own mode
            hit |= same & admissible(g, qf, qr, pose, limits, allow_crossing)
    return hit


@dataclass(frozen=True)
class Slice:
    """The reachable region in the leg plane as a raster of cell centres (z rows, x columns)."""

    x: np.ndarray
    z: np.ndarray
    mask: np.ndarray
    cell: float

    @property
    def area(self) -> float:
        return float(self.mask.sum()) * self.cell**2

    def extent(self) -> dict[str, list[float]]:
        """x and z ranges (m) of the reached cells, widened by half a cell."""
        zi, xi = np.nonzero(self.mask)
        h = 0.5 * self.cell
        return {
            "x": [float(self.x[xi].min() - h), float(self.x[xi].max() + h)],
            "z": [float(self.z[zi].min() - h), float(self.z[zi].max() + h)],
        }

    def contains(self, x: np.ndarray, z: np.ndarray, margin_cells: int = 0) -> np.ndarray:
        """Whether points fall in a reached cell (or within `margin_cells` of one)."""
        xi = np.clip(
            np.rint((np.asarray(x) - self.x[0]) / self.cell).astype(int), 0, self.x.size - 1
        )
        zi = np.clip(
            np.rint((np.asarray(z) - self.z[0]) / self.cell).astype(int), 0, self.z.size - 1
        )
        hit = np.zeros(xi.shape, dtype=bool)
        for dz in range(-margin_cells, margin_cells + 1):
            for dx in range(-margin_cells, margin_cells + 1):
                hit |= self.mask[
                    np.clip(zi + dz, 0, self.z.size - 1), np.clip(xi + dx, 0, self.x.size - 1)
                ]
        return hit

    def boundary(self) -> list[np.ndarray]:
        """Outline polylines (n x 2 arrays of x, z) of the region, holes included."""
        import contourpy

        gen = contourpy.contour_generator(self.x, self.z, self.mask.astype(float))
        return [line for line in gen.lines(0.5) if len(line) > 2]


def leg_plane_slice(
    g: FiveBar, limits: LegLimits, cell: float = 1e-3, branch: int = 1, allow_crossing: bool = False
) -> Slice:
    """The reachable paw region in the hip_link x-z plane on a `cell` raster (symmetric in z)."""
    reach = 0.5 * float(g.l0) + max(float(g.l1) + float(g.l3), float(g.l2) + float(g.l4))
    n = int(math.ceil(reach / cell)) + 1
    c = (np.arange(-n, n) + 0.5) * cell  # cell centres, symmetric about 0
    X, Z = np.meshgrid(c, c)
    return Slice(c, c, reachable(g, limits, X, Z, branch, allow_crossing), cell)


def swept_volume(s: Slice, hip: tuple[float, float]) -> float:
    """Volume (m^3) swept by the slice rotating about the hip axis (the x axis, z = 0) over `hip`.

    A cell at distance r below the axis sweeps the hip interval A, its mirror above the axis
    sweeps A + pi; where both are reached they cover |A u (A + pi)| = min(2 pi, |A| + min(|A|, pi)).
    """
    span = min(hip[1] - hip[0], 2 * math.pi)
    both_span = min(2 * math.pi, span + min(span, math.pi))
    below = s.mask[s.z < 0][::-1]  # rows ordered by r = |z| increasing
    above = s.mask[s.z > 0]
    r = s.z[s.z > 0][:, None]
    per_cell = np.where(below & above, both_span, np.where(below | above, span, 0.0))
    return float(np.sum(r * per_cell) * s.cell**2)


def leg_plane_to_frame(
    robot: RobotModel, leg: dict, hip_rad: float, frame: str = "body"
) -> pin.SE3:
    """`frame`_M_leg-plane (a pin.SE3) with the leg's hip at `hip_rad`, from Pinocchio."""
    plane = (
        next(
            (c.plane_frame for c in robot.closures if leg["paw_frame"] in (c.frame1, c.frame2)),
            None,
        )
        or f"{leg['name']}_hip_link"
    )
    q = pin.neutral(robot.model)
    q[robot.idx_q(leg["hip_joint"])] = hip_rad
    pin.framesForwardKinematics(robot.model, robot.data, q)
    oMf = robot.data.oMf
    return oMf[robot.frame_id(frame)].actInv(oMf[robot.frame_id(plane)])


def plane_points_3d(M: pin.SE3, xz: np.ndarray) -> np.ndarray:
    """Leg-plane points (n x 2, x and z) as 3-D points (n x 3) through the placement M."""
    pts = np.column_stack([xz[:, 0], np.zeros(len(xz)), xz[:, 1]])
    return pts @ M.rotation.T + M.translation


def plot_slice(ax, g: FiveBar, region: Slice, marks: dict, crossing: Slice | None = None) -> None:
    """The 2-D workspace: reached region, outline, the legs at the marked squat angles."""
    ax.contourf(
        region.x, region.z, region.mask.astype(float), levels=[0.5, 1.5], colors=["#9ecae1"]
    )
    for i, line in enumerate(region.boundary()):
        ax.plot(
            line[:, 0],
            line[:, 1],
            "-",
            color="#08519c",
            lw=1.2,
            label="reachable outline" if i == 0 else None,
        )
    if crossing is not None:
        for i, line in enumerate(crossing.boundary()):
            ax.plot(
                line[:, 0],
                line[:, 1],
                "--",
                color="0.5",
                lw=0.8,
                label="if the chains may cross" if i == 0 else None,
            )
    for (label, theta), color in zip(marks.items(), ("#d62728", "#2ca02c"), strict=False):
        pose = g.fk(-theta, theta)
        for (mx, mz), (kx, kz) in (
            (g.motor_front, pose.knee_front),
            (g.motor_rear, pose.knee_rear),
        ):
            ax.plot([mx, kx, pose.paw[0]], [mz, kz, pose.paw[1]], "-o", color=color, ms=3, lw=1.5)
        ax.plot(
            *pose.paw,
            "*",
            color=color,
            ms=14,
            mec="k",
            label=f"{label} ({math.degrees(theta):.1f} deg)",
        )
    ax.plot(*zip(g.motor_front, g.motor_rear, strict=True), "ks", ms=6, label="5-bar motors")
    ax.set_aspect("equal")
    ax.set_xlabel("x forward in hip_link [m]")
    ax.set_ylabel("z up in hip_link [m]")
    ax.grid(alpha=0.3)
    ax.legend(loc="lower right", fontsize=7)


def plot_3d(
    ax, outlines: list[list[np.ndarray]], marks: dict[str, np.ndarray], every: int = 4
) -> None:
    """The 3-D workspace: the outlines at each hip angle, and the marked paw points' arcs."""
    from matplotlib import colormaps

    for i, lines in enumerate(outlines):
        color = colormaps["viridis"](i / max(1, len(outlines) - 1))
        for line in lines:
            pts = line[::every]
            ax.plot(pts[:, 0], pts[:, 1], pts[:, 2], color=color, lw=0.4)
    for (label, arc), color in zip(marks.items(), ("#d62728", "#2ca02c"), strict=False):
        ax.plot(arc[:, 0], arc[:, 1], arc[:, 2], "-", color=color, lw=2.5, label=label)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_zlabel("z [m]")
    ax.set_box_aspect((1, 1, 1))
    ax.legend(fontsize=7)
