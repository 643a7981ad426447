"""Generic postures of any loaded robot: the nominal stance and the base put on the ground.

Nothing here assumes a joint convention: the nominal posture is what the description declares
(joint angles in rad, others zero), the passive joints are solved onto the loop closures, and
the base is moved along the world's vertical until the lowest contact sphere touches the
ground.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.model.closure import project_closure
from trajopt.model.robot import RobotModel


def posture_from(robot: RobotModel, angles: dict[str, float], q: np.ndarray | None = None):
    """q (default: neutral) with the named 1-dof joints set to `angles` (rad)."""
    q = pin.neutral(robot.model) if q is None else np.array(q, dtype=float, copy=True)
    for name, value in angles.items():
        q[robot.idx_q(name)] = float(value)
    return q


def vertical_base_index(robot: RobotModel) -> int | None:
    """Index in q of the base's vertical translation: the free flyer's z, or the first
    1-dof joint from the root that translates along the world's z (a rail); None when fixed."""
    model = robot.model
    if robot.base_type == "free_flyer":
        return model.joints[1].idx_q + 2
    q0 = pin.neutral(model)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq != 1 or joint.nv != 1:
            continue
        dq = np.zeros(model.nv)
        dq[joint.idx_v] = 1.0
        data = model.createData()
        pin.forwardKinematics(model, data, q0)
        p0 = data.oMi[jid].translation.copy()
        pin.forwardKinematics(model, data, pin.integrate(model, q0, dq))
        if np.allclose(data.oMi[jid].translation - p0, [0.0, 0.0, 1.0], atol=1e-9):
            return joint.idx_q
    return None


def base_velocity_count(robot: RobotModel) -> int:
    """Velocity coordinates of the base: the free flyer's 6, or the unactuated 1-dof joints
    from the root up to the base frame's joint (a rail, a planar gantry); 0 when fixed."""
    model = robot.model
    joint = model.frames[robot.base_frame_id].parentJoint
    chain = []
    while joint > 0:
        chain.append(joint)
        joint = model.parents[joint]
    actuated = {a.joint_id for a in robot.actuators}
    if any(j in actuated for j in chain):
        raise ValueError(f"robot {robot.name!r}: an actuator drives its base frame's chain")
    return sum(model.joints[j].nv for j in chain)


def lowest_contact_z(robot: RobotModel, q: np.ndarray, data: pin.Data | None = None) -> float:
    """World z of the lowest point of any contact sphere at q."""
    data = data or robot.model.createData()
    pin.framesForwardKinematics(robot.model, data, q)
    if not robot.contacts:
        raise ValueError(f"robot {robot.name!r} declares no contacts")
    return min(data.oMf[c.frame_id].translation[2] - c.radius_m for c in robot.contacts)


def on_ground(robot: RobotModel, q: np.ndarray, clearance_m: float = 0.0) -> np.ndarray:
    """q with the base moved vertically so the lowest contact is `clearance_m` above z = 0."""
    i = vertical_base_index(robot)
    if i is None:
        raise ValueError(f"robot {robot.name!r} has a fixed base: it cannot be put on the ground")
    q = np.array(q, dtype=float, copy=True)
    q[i] += clearance_m - lowest_contact_z(robot, q)
    return q


def nominal_configuration(robot: RobotModel, clearance_m: float | None = 0.0) -> np.ndarray:
    """The description's nominal posture, loops closed, standing on its contacts at
    `clearance_m` above the ground (None or a fixed base: the base as in the neutral q)."""
    q = project_closure(
        robot, posture_from(robot, robot.nominal_posture), closed_form=bool(robot.legs)
    )
    if clearance_m is not None and robot.contacts and vertical_base_index(robot) is not None:
        q = on_ground(robot, q, clearance_m)
    return q
