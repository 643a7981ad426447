"""Vertical extent of the robot's visual geometry: how tall it stands, where its paws are."""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.model.robot import RobotModel


def _top_and_bottom(shape, placement: pin.SE3) -> tuple[float, float]:
    """Exact highest and lowest world z of a box, cylinder or sphere at `placement`."""
    R, c = placement.rotation, placement.translation
    kind = type(shape).__name__
    if kind == "Sphere":
        half = shape.radius
    elif kind == "Box":
        half = float(np.abs(R[2]) @ np.asarray(shape.halfSide))
    elif kind == "Cylinder":
        axial = abs(R[2, 2])
        half = axial * shape.halfLength + shape.radius * np.sqrt(max(0.0, 1.0 - axial**2))
    else:
        raise ValueError(f"vertical extent: geometry type {kind} is not supported")
    return c[2] + half, c[2] - half


def visual_top_z(robot: RobotModel, q: np.ndarray) -> float:
    """Highest world z of any visual geometry at configuration q."""
    if robot.visual_model is None or not robot.visual_model.geometryObjects:
        raise ValueError(f"robot {robot.name!r} has no visual geometry")
    data = pin.GeometryData(robot.visual_model)
    pin.forwardKinematics(robot.model, robot.data, q)
    pin.updateGeometryPlacements(robot.model, robot.data, robot.visual_model, data)
    return max(
        _top_and_bottom(obj.geometry, data.oMg[i])[0]
        for i, obj in enumerate(robot.visual_model.geometryObjects)
    )


def lowest_paw_z(robot: RobotModel, q: np.ndarray) -> float:
    """World z of the lowest point of any paw sphere at configuration q."""
    if not robot.legs:
        raise ValueError(f"robot {robot.name!r} has no <paw>: it has no lowest paw point")
    pin.framesForwardKinematics(robot.model, robot.data, q)
    return min(
        robot.data.oMf[robot.frame_id(leg["paw_frame"])].translation[2] - leg["paw_radius_m"]
        for leg in robot.legs
    )


def standing_height(robot: RobotModel, q: np.ndarray) -> float:
    """Ground (under the lowest paw) to the robot's highest point, at configuration q."""
    return visual_top_z(robot, q) - lowest_paw_z(robot, q)
