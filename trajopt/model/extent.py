"""Vertical extent of the robot's visual geometry: how tall it stands above its contacts.

Primitives (box, cylinder, capsule, sphere) are bounded exactly; meshes (Pinocchio loads them
as BVH models, or convex hulls) by their vertices.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from trajopt.model.posture import lowest_contact_z
from trajopt.model.robot import RobotModel


def _top_and_bottom(shape, placement: pin.SE3) -> tuple[float, float]:
    """Highest and lowest world z of a geometry at `placement` (exact for these shapes)."""
    R, c = placement.rotation, placement.translation
    kind = type(shape).__name__
    if kind == "Sphere":
        half = shape.radius
    elif kind == "Box":
        half = float(np.abs(R[2]) @ np.asarray(shape.halfSide))
    elif kind == "Cylinder":
        axial = abs(R[2, 2])
        half = axial * shape.halfLength + shape.radius * np.sqrt(max(0.0, 1.0 - axial**2))
    elif kind == "Capsule":
        half = abs(R[2, 2]) * shape.halfLength + shape.radius
    elif hasattr(shape, "vertices"):  # BVHModelOBBRSS (a mesh) or a convex hull
        z = np.asarray(shape.vertices()) @ R[2] + c[2]
        if z.size == 0:
            raise ValueError(f"vertical extent: {kind} has no vertices")
        return float(z.max()), float(z.min())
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
    """World z of the lowest point of any contact sphere (the paws) at q; the name callers
    outside the model layer use (see :func:`trajopt.model.posture.lowest_contact_z`)."""
    return lowest_contact_z(robot, q)


def standing_height(robot: RobotModel, q: np.ndarray) -> float:
    """Ground (under the lowest contact sphere) to the robot's highest point, at q."""
    return visual_top_z(robot, q) - lowest_contact_z(robot, q)
