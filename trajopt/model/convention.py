"""The one place that maps the paper's angles to our joint angles and back.

Our joint convention (the URDF, :mod:`trajopt.model.fivebar`): in the leg's `hip_link` frame
(x forward, z up) the motor and knee joints rotate about +y, zero = link straight down, a
positive angle swings the link backwards. The hip rotates about the body's x axis (the URDF
mirrors the right hip's axis, so a positive hip angle abducts either leg outwards).

The paper uses three other conventions, each mapped here:

1. **Squat angle theta** (its simulations): zero = thighs straight down, the thighs open
   symmetrically, theta1 = -theta, theta2 = +theta. So ``motor_front = -theta`` (the front
   thigh swings forward) and ``motor_rear = +theta``. Nominal 17.5 deg, max squat 120 deg.
2. **Motor frames** (its workspace ranges: Motor 1 [-157, 160], Motor 2 [20, 337], Motor 3
   [-70, 180] deg). ASSUMPTION, the paper gives no frame: ``motor_front = Motor 1``,
   ``motor_rear = Motor 2 - 180 deg``, ``hip = Motor 3`` (Motors 4/5/6 likewise on the right).
   Why: each 5-bar motor then has one 43 deg dead band centred on "thigh straight up" (into the
   body), [160, 203] deg for the front motor and [157, 200] deg for the rear one, and the two
   ranges are mirror images (front [-157, 160] <-> rear [-160, 157]), as the left-right mirror
   of the diamond demands. The alternative ``rear = 180 deg - Motor 2`` breaks that mirror, and
   taking the motor frames as eqs 1-4's angles puts the dead band at a horizontal thigh.
3. **Eqs 1-4's frame**: Motor 1 at the origin, Motor 2 at (l0, 0), so its x axis points from
   our front motor to our rear motor, and (Y out of its figure) its z axis points down: it is
   hip_link rotated by 180 deg about y, shifted by +l0/2 in x. A link pointing along
   (cos theta_i, sin theta_i) in that frame has our absolute angle pi/2 - theta_i, so
   ``theta1 = pi/2 - motor_front``, ``theta2 = pi/2 - motor_rear``,
   ``knee_front = theta1 - theta3``, ``knee_rear = theta2 - theta4``.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from trajopt.model.fivebar import FiveBar, Num

if TYPE_CHECKING:
    from trajopt.model.robot import RobotModel

NOMINAL_THETA_DEG = 17.5  # paper: end of jump / stance setpoint, spring engages
MAX_SQUAT_DEG = 120.0  # paper: deepest squat
NOMINAL_THETA = math.radians(NOMINAL_THETA_DEG)
MAX_SQUAT = math.radians(MAX_SQUAT_DEG)

# Paper workspace ranges, motor frames (deg).
MOTOR1_RANGE_DEG = (-157.0, 160.0)
MOTOR2_RANGE_DEG = (20.0, 337.0)
MOTOR3_RANGE_DEG = (-70.0, 180.0)
HIP_STEP_DEG = 2.5  # paper: hip increments of the 3-D workspace sweep
MOTOR2_OFFSET_DEG = 180.0  # motor_rear = Motor 2 - 180 deg (the assumption above)

ROLES = ("hip", "motor_front", "motor_rear", "knee_front", "knee_rear")


# ---- 2. motor frames <-> joints -------------------------------------------------------------
def joints_from_motor_frames(m1_deg: Num, m2_deg: Num, m3_deg: Num = 0.0) -> tuple[Num, Num, Num]:
    """(motor_front, motor_rear, hip) joint angles in rad from Motor 1/2/3 angles in deg."""
    return (
        np.radians(m1_deg),
        np.radians(np.asarray(m2_deg) - MOTOR2_OFFSET_DEG),
        np.radians(m3_deg),
    )


def motor_frames_from_joints(q_front: Num, q_rear: Num, hip: Num = 0.0) -> tuple[Num, Num, Num]:
    """Motor 1/2/3 angles in deg from the (motor_front, motor_rear, hip) joint angles in rad."""
    return np.degrees(q_front), np.degrees(q_rear) + MOTOR2_OFFSET_DEG, np.degrees(hip)


def joint_ranges() -> dict[str, tuple[float, float]]:
    """The paper's workspace ranges as joint ranges in rad, keyed by role."""
    front, rear, hip = joints_from_motor_frames(
        np.array(MOTOR1_RANGE_DEG), np.array(MOTOR2_RANGE_DEG), np.array(MOTOR3_RANGE_DEG)
    )
    return {
        "motor_front": (float(front[0]), float(front[1])),
        "motor_rear": (float(rear[0]), float(rear[1])),
        "hip": (float(hip[0]), float(hip[1])),
    }


# ---- 3. eqs 1-4's frame <-> ours ------------------------------------------------------------
def paper_from_joints(q_front: Num, q_rear: Num) -> tuple[Num, Num]:
    """Eqs 1-4's motor angles (theta1, theta2) from our motor joint angles."""
    return math.pi / 2 - q_front, math.pi / 2 - q_rear


def joints_from_paper(theta1: Num, theta2: Num) -> tuple[Num, Num]:
    """Our (motor_front, motor_rear) from eqs 1-4's (theta1, theta2) (the map is an involution)."""
    return math.pi / 2 - theta1, math.pi / 2 - theta2


def knees_from_paper(theta1: Num, theta2: Num, theta3: Num, theta4: Num) -> tuple[Num, Num]:
    """Our (knee_front, knee_rear) joint angles from eqs 1-4's link angles."""
    return theta1 - theta3, theta2 - theta4


def paper_point(x: Num, z: Num, g: FiveBar) -> tuple[Num, Num]:
    """Eqs 1-4's (x_p, z_p) of a hip_link point (x, z) (the map is an involution)."""
    return 0.5 * g.l0 - x, -z


def hip_link_point(xp: Num, zp: Num, g: FiveBar) -> tuple[Num, Num]:
    """hip_link (x, z) of eqs 1-4's point (x_p, z_p)."""
    return 0.5 * g.l0 - xp, -zp


# ---- 1. squat angle theta -> joints ---------------------------------------------------------
def leg_joint_angles(
    theta_rad: Num, geometry: FiveBar, branch: int = 1, leg: dict | None = None
) -> dict[str, Num]:
    """Motor and knee joint angles of the symmetric squat `theta_rad` (closed, `branch`).

    Keys are the roles ``motor_front, motor_rear, knee_front, knee_rear``, or the joint names
    of `leg` (an entry of `RobotModel.legs`) when given.
    """
    q_front, q_rear = -theta_rad, theta_rad
    pose = geometry.fk(q_front, q_rear, branch)
    angles = {
        "motor_front": q_front,
        "motor_rear": q_rear,
        "knee_front": pose.knee_front_angle,
        "knee_rear": pose.knee_rear_angle,
    }
    return {leg[k]: v for k, v in angles.items()} if leg is not None else angles


def theta_from_joints(q_front: Num, q_rear: Num) -> Num:
    """Squat angle of a (possibly asymmetric) motor pose: the mean opening (q_rear - q_front) / 2."""
    return 0.5 * (q_rear - q_front)


def knee_distance_at(theta_rad: Num, geometry: FiveBar) -> Num:
    """Knee-to-knee distance at squat angle theta (0.198 m at the nominal 17.5 deg)."""
    return geometry.knee_distance(-theta_rad, theta_rad)


def nominal_knee_distance(geometry: FiveBar) -> float:
    """Knee distance at the nominal 17.5 deg: the paper's spring natural length (0.198 m)."""
    return float(knee_distance_at(NOMINAL_THETA, geometry))


def posture_q(
    robot: RobotModel,
    theta_rad: float,
    hip_rad: float = 0.0,
    q: np.ndarray | None = None,
    branch: int = 1,
) -> np.ndarray:
    """Configuration of `robot` (a RobotModel) with every leg at squat `theta_rad`, hip `hip_rad`.

    Base coordinates are copied from `q` (default: Pinocchio's neutral configuration).
    """
    q = pin.neutral(robot.model) if q is None else np.array(q, dtype=float, copy=True)
    for leg in robot.legs:
        angles = leg_joint_angles(theta_rad, FiveBar.from_leg(leg), branch, leg)
        if leg["hip_joint"] is not None:
            angles[leg["hip_joint"]] = hip_rad
        elif hip_rad != 0.0:
            raise ValueError(
                f"leg {leg['name']!r} has a locked hip: hip_rad must be 0, got {hip_rad}"
            )
        for name, value in angles.items():
            q[robot.idx_q(name)] = float(value)
    return q
