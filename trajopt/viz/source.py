"""Rebuild the robot a saved trajectory was computed on, from the trajectory's metadata.

Results carry the robot's description file (`metadata["description_file"]`: the side file or
URDF / MJCF it was loaded from, needed for a side file whose URDF alone says nothing about
closures and contacts), the URDF text (`metadata["urdf_text"]`: enough for a URDF with
trajopt's elements, such as the generated OLYMPUS) or the OLYMPUS generator parameters
(`metadata["robot_params"]`, read back by :func:`trajopt.model.olympus.params_from_dict`,
imported only for such results); a `robot_sha256` next to them is checked, so a replay never
draws a different robot silently.
"""

from __future__ import annotations

import hashlib
from pathlib import Path

from trajopt.model.load import load_robot
from trajopt.model.robot import RobotModel
from trajopt.trajectory import Trajectory

METADATA_KEYS = ("description_file", "urdf_text", "robot_params", "urdf_path")


class MissingRobotError(ValueError):
    """A trajectory whose metadata does not say which robot it belongs to."""


def _check_hash(robot: RobotModel, meta: dict, origin: str) -> None:
    expected = meta.get("robot_sha256")
    if expected is None:
        return
    actual = hashlib.sha256(robot.urdf_text.encode()).hexdigest()
    if actual != expected:
        why = (
            "it is not the robot the result was computed on"
            if origin.startswith("the given robot")
            else "the generator changed since the result was saved"
        )
        raise MissingRobotError(
            f"the robot rebuilt from {origin} has sha256 {actual[:12]}..., the trajectory was "
            f"computed on {expected[:12]}...: {why}"
        )


def robot_from_metadata(meta: dict) -> RobotModel:
    """The RobotModel described by a trajectory's metadata (description_file, urdf_text,
    robot_params or urdf_path, in this order)."""
    if meta.get("description_file"):
        path = Path(meta["description_file"])
        if path.is_file():
            robot = load_robot(path)
            _check_hash(robot, meta, f"description_file {str(path)!r}")
            return robot
        if meta.get("description_form") == "side file" or not meta.get("urdf_text"):
            raise MissingRobotError(
                f"metadata description_file {str(path)!r}: no such file (the robot's "
                "closures, actuators and contacts are declared there)"
            )
    if meta.get("urdf_text"):
        robot = load_robot("<metadata urdf_text>", text=meta["urdf_text"])
        _check_hash(robot, meta, "urdf_text")
        return robot
    if meta.get("robot_params"):
        from trajopt.model.olympus import build_robot, params_from_dict

        robot = build_robot(params_from_dict(meta["robot_params"]))
        _check_hash(robot, meta, "robot_params")
        return robot
    if meta.get("urdf_path"):
        path = Path(meta["urdf_path"])
        if not path.is_file():
            raise MissingRobotError(f"metadata urdf_path {str(path)!r}: no such file")
        robot = load_robot(path)
        _check_hash(robot, meta, "urdf_path")
        return robot
    raise MissingRobotError(
        "the trajectory's metadata names no robot: it needs one of "
        f"{', '.join(METADATA_KEYS)} (see trajopt.viz.source)"
    )


def robot_for(traj: Trajectory, robot: RobotModel | None = None) -> RobotModel:
    """`robot` or the one in `traj`'s metadata, checked against the trajectory's q and v sizes.

    A given `robot` must be the one the result was computed on when the metadata records its
    hash (`robot_sha256`).
    """
    if robot is None:
        robot = robot_from_metadata(traj.metadata)
    else:
        _check_hash(robot, traj.metadata, f"the given robot {robot.name!r}")
    if traj.q.shape[1] != robot.nq or traj.v.shape[1] != robot.nv:
        raise ValueError(
            f"trajectory has q of width {traj.q.shape[1]} and v of width {traj.v.shape[1]}, "
            f"robot {robot.name!r} has nq = {robot.nq}, nv = {robot.nv}"
        )
    return robot


__all__ = ["MissingRobotError", "robot_for", "robot_from_metadata"]
