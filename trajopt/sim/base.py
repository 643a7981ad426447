"""The base's coordinates of any loaded robot, read from its joint structure (never names).

The base coordinates are the joints between the world and the base frame (the body): none for
a fixed base, a prismatic joint for a rail, two prismatic joints and a revolute one for a
planar base, the free flyer. Which world axis each 1-dof translation moves along is measured
(a unit step of the joint at the neutral configuration), so no axis or sign convention is
assumed.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin

from trajopt.model.robot import RobotModel


@dataclass(frozen=True)
class BaseCoordinates:
    """Joints from the world to the base frame and what they do.

    `translation_q` / `translation_v` map a world axis (0 x, 1 y, 2 z) to the q / v index of a
    1-dof root joint translating the base along +axis; `translational` is True when every base
    joint is such a translation (a rail, a pitch-locked gantry): a rigid robot on it moves
    like a point mass."""

    joint_ids: tuple[int, ...] = ()
    idx_q: tuple[int, ...] = ()
    idx_v: tuple[int, ...] = ()
    translation_q: dict[int, int] = field(default_factory=dict)
    translation_v: dict[int, int] = field(default_factory=dict)
    translational: bool = False


def _ancestors(model: pin.Model, joint_id: int) -> list[int]:
    chain = []
    while joint_id > 0:
        chain.append(joint_id)
        joint_id = model.parents[joint_id]
    return chain[::-1]


def base_coordinates(robot: RobotModel, frame_id: int | None = None) -> BaseCoordinates:
    """The base coordinates of `robot` (see the module docstring) above its base frame (or
    the frame `frame_id`)."""
    model = robot.model
    frame_id = robot.base_frame_id if frame_id is None else frame_id
    chain = _ancestors(model, model.frames[frame_id].parentJoint)
    idx_q, idx_v = [], []
    tq: dict[int, int] = {}
    tv: dict[int, int] = {}
    translational = bool(chain)
    q0 = pin.neutral(model)
    data = model.createData()
    pin.forwardKinematics(model, data, q0)
    before = [data.oMi[j].copy() for j in chain]
    for k, jid in enumerate(chain):
        joint = model.joints[jid]
        idx_q.extend(range(joint.idx_q, joint.idx_q + joint.nq))
        idx_v.extend(range(joint.idx_v, joint.idx_v + joint.nv))
        if joint.nq != 1 or joint.nv != 1 or not translational:
            translational = False
            continue
        dq = np.zeros(model.nv)
        dq[joint.idx_v] = 1.0
        pin.forwardKinematics(model, data, pin.integrate(model, q0, dq))
        moved = data.oMi[jid]
        step = moved.translation - before[k].translation
        turned = not np.allclose(moved.rotation, before[k].rotation, atol=1e-9)
        axis = np.flatnonzero(np.abs(step) > 0.5)
        if turned or len(axis) != 1 or not np.allclose(np.abs(step), np.eye(3)[axis[0]], atol=1e-9):
            translational = False  # a rotation (or an axis off the world's): not a point mass
            continue
        world = int(axis[0])
        if step[world] < 0.0 or world in tq:
            translational = False
            continue
        tq[world], tv[world] = joint.idx_q, joint.idx_v
    return BaseCoordinates(tuple(chain), tuple(idx_q), tuple(idx_v), tq, tv, translational)
