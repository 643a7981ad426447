"""A kinematic squat-and-jump motion: a preview for the viewer and the plots, not a dynamic result.

OLYMPUS-specific (the squat angle and closed form of its 5-bar legs); the generic viewer and
plots do not import it.

The paws stay on the ground (sphere touching z = 0) while the legs extend from the squat to the
nominal posture, the body leaves at `liftoff_velocity_m_s` and follows the ballistic parabola
with the legs at nominal, then the legs fold to `landing_squat_deg` after touchdown. The joint
angles come from the closed-form 5-bar (so every loop closes), the base height from the paw
depth. No torques or contact forces are invented: the result carries only t, q, v, phases,
events and the ballistic apex.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np
import pinocchio as pin

from trajopt.model.convention import NOMINAL_THETA_DEG, leg_joint_angles
from trajopt.model.fivebar import FiveBar
from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory, provenance


@dataclass(frozen=True)
class KinematicJump:
    """Shape of the preview motion (SI, angles in degrees as the paper gives them)."""

    squat_deg: float = 100.0  # squat angle theta at the start (paper: up to 120)
    squat_hold_s: float = 0.1  # time held in the squat before the push
    push_s: float = 0.2  # legs extend from the squat to nominal in this time
    liftoff_velocity_m_s: float = 2.5  # vertical body speed at lift-off
    landing_squat_deg: float = 60.0  # squat angle the landing ends in
    landing_s: float = 0.15  # the body comes to rest over this time after touchdown
    gravity_m_s2: float = 9.81
    sample_rate_hz: float = 200.0


def _hermite(z0: float, z1: float, v0: float, v1: float, s: np.ndarray, duration: float):
    """Cubic with z(0) = z0, z(1) = z1 and slopes v0, v1 (per second) over `duration`."""
    h00, h10 = 2 * s**3 - 3 * s**2 + 1, s**3 - 2 * s**2 + s
    h01, h11 = -2 * s**3 + 3 * s**2, s**3 - s**2
    return h00 * z0 + h10 * duration * v0 + h01 * z1 + h11 * duration * v1


def _base_height_index(robot: RobotModel) -> int:
    if robot.base_type in ("rail", "planar"):
        return robot.idx_q("base_z")
    if robot.base_type == "free_flyer":
        return 2
    raise ValueError(
        f"a jump needs a moving base: robot {robot.name!r} has base {robot.base_type!r}"
    )


def _leg_geometry(robot: RobotModel) -> FiveBar:
    geoms = {tuple(leg[k] for k in ("l0", "l1", "l2", "l3", "l4")) for leg in robot.legs}
    if len(geoms) != 1:
        raise ValueError("the kinematic jump needs all legs of the same geometry")
    return FiveBar(*geoms.pop())


def kinematic_jump(robot: RobotModel, shape: KinematicJump | None = None) -> Trajectory:
    """Sampled squat, push, ballistic flight and landing of `robot` (a RobotModel with legs)."""
    shape = shape or KinematicJump()
    for name in ("push_s", "landing_s", "gravity_m_s2", "sample_rate_hz", "liftoff_velocity_m_s"):
        if not getattr(shape, name) > 0.0:
            raise ValueError(f"KinematicJump.{name} must be > 0, got {getattr(shape, name)}")
    if shape.squat_hold_s < 0.0:
        raise ValueError(f"KinematicJump.squat_hold_s must be >= 0, got {shape.squat_hold_s}")
    for name in ("squat_deg", "landing_squat_deg"):
        if not NOMINAL_THETA_DEG < getattr(shape, name) <= 120.0:
            raise ValueError(
                f"KinematicJump.{name} must be in ({NOMINAL_THETA_DEG}, 120] deg, got {getattr(shape, name)}"
            )
    iz = _base_height_index(robot)
    five = _leg_geometry(robot)
    radius = robot.legs[0]["paw_radius_m"]
    nominal = np.radians(NOMINAL_THETA_DEG)

    def body_z(theta):  # body height with the paw sphere touching the ground
        return radius - five.fk(-theta, theta).paw[1]

    # Dense, monotone table theta -> body height to invert the stance and landing heights.
    theta_table = np.linspace(nominal, np.radians(120.0), 2001)
    z_table = body_z(theta_table)
    if np.any(np.diff(z_table) >= 0.0):
        raise ValueError("body height is not monotone in the squat angle for this geometry")

    def theta_of(z):
        return np.interp(z, z_table[::-1], theta_table[::-1])

    g, v_lo = shape.gravity_m_s2, shape.liftoff_velocity_m_s
    z_sq, z_lo = body_z(np.radians(shape.squat_deg)), body_z(nominal)
    z_land = body_z(np.radians(shape.landing_squat_deg))
    for name, dz, v, dur in (
        ("push_s", z_lo - z_sq, v_lo, shape.push_s),
        ("landing_s", z_lo - z_land, v_lo, shape.landing_s),
    ):
        if v * dur > 3.0 * dz:  # a cubic Hermite with one zero slope is monotone iff v T <= 3 dz
            raise ValueError(
                f"KinematicJump.{name} = {dur} s is too long for {v} m/s over {dz:.3f} m of leg "
                f"travel: the body would overshoot; use at most {3.0 * dz / v:.3f} s"
            )
    t_push = shape.squat_hold_s
    t_lo = t_push + shape.push_s
    t_apex = t_lo + v_lo / g
    t_td = t_lo + 2.0 * v_lo / g
    t_end = t_td + shape.landing_s
    n = int(np.ceil(t_end * shape.sample_rate_hz)) + 1
    t = np.unique(np.concatenate([np.linspace(0.0, t_end, n), [t_push, t_lo, t_apex, t_td]]))

    z = np.empty_like(t)
    hold, push = t < t_push, (t >= t_push) & (t <= t_lo)
    flight, land = (t > t_lo) & (t < t_td), t >= t_td
    z[hold] = z_sq
    z[push] = _hermite(z_sq, z_lo, 0.0, v_lo, (t[push] - t_push) / shape.push_s, shape.push_s)
    tau = t[flight] - t_lo
    z[flight] = z_lo + v_lo * tau - 0.5 * g * tau**2
    z[land] = _hermite(
        z_lo, z_land, -v_lo, 0.0, (t[land] - t_td) / shape.landing_s, shape.landing_s
    )
    theta = np.where(flight, nominal, theta_of(z))

    q = np.tile(pin.neutral(robot.model), (t.size, 1))
    q[:, iz] = z
    for leg in robot.legs:
        for joint, angle in leg_joint_angles(theta, five, 1, leg).items():
            q[:, robot.idx_q(joint)] = angle
        if leg["hip_joint"] is not None:
            q[:, robot.idx_q(leg["hip_joint"])] = 0.0
    v = np.zeros((t.size, robot.nv))
    dt = np.diff(t)
    for k in range(t.size - 1):
        v[k] = pin.difference(robot.model, q[k], q[k + 1]) / dt[k]
    v[-1] = v[-2]
    meta = provenance(
        robot.urdf_text,
        source="trajopt.viz.kinematic_jump (kinematic preview, not a dynamic result)",
        kinematic_jump=asdict(shape),
        gravity_m_s2=g,
    )
    meta["urdf_text"] = robot.urdf_text
    if robot.parameters:
        meta["robot_params"] = robot.parameters
    return Trajectory(
        t=t,
        q=q,
        v=v,
        phases=[("stance", 0.0, t_lo), ("flight", t_lo, t_td), ("landing", t_td, t_end)],
        events={"liftoff": t_lo, "apex": t_apex, "touchdown": t_td},
        metrics={
            "apex_body_height_m": float(z_lo + v_lo**2 / (2.0 * g)),
            "liftoff_velocity_m_s": v_lo,
        },
        metadata=meta,
    )
