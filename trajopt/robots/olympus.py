"""OLYMPUS's own conventions for the generic OCP: the paper's posture limits as terms.

The paper squats the 5-bar to at most 120 deg of thigh opening; the diamond must not pass its
singularities (a calf aligned with its thigh) nor cross its thighs under the body. These are
OLYMPUS facts, not generic ones: they are read from the 5-bar metadata of the description's
`<paw>` elements (`RobotModel.legs`) and the sign of each motor's axis, and handed to the
generic OCP as a `joint_range` term.
"""

from __future__ import annotations

import math

import numpy as np

from trajopt.model.robot import RobotModel
from trajopt.ocp.sequence.terms import Term

MAX_SQUAT_DEG = 120.0  # paper: deepest squat
KNEE_MARGIN_DEG = 10.0  # knee angle this far from 0 and 180 deg (the 5-bar singularities)


def _axis_sign(robot: RobotModel, joint: str) -> float:
    """+1 when `joint` turns about +y of its parent (the generator's convention), -1 when
    mirrored (about -y), from the joint's axis in the model."""
    jm = robot.model.joints[robot.joint_id(joint)]
    name = jm.shortname()
    if name.endswith("RY"):
        return 1.0
    axis = np.asarray(jm.extract().axis, float) if "Unaligned" in name else None
    if axis is None or abs(abs(axis[1]) - 1.0) > 1e-9:
        raise ValueError(f"OLYMPUS joint {joint!r} does not turn about y ({name})")
    return float(np.sign(axis[1]))


def posture_ranges(
    robot: RobotModel,
    squat_deg: float = MAX_SQUAT_DEG,
    min_opening_deg: float = 0.0,
    knee_margin_deg: float = KNEE_MARGIN_DEG,
) -> dict[str, tuple[float, float]]:
    """Joint ranges (rad) of every 5-bar leg: thighs opening within [min_opening, squat],
    knees within the margin of their singularities; mirrored axes negated."""
    if not robot.legs:
        raise ValueError(f"robot {robot.name!r} has no OLYMPUS 5-bar legs (<paw> elements)")
    s, o, m = (math.radians(x) for x in (squat_deg, min_opening_deg, knee_margin_deg))
    ranges = {}
    for leg in robot.legs:
        for role, lo, hi in (
            ("motor_front", -s, -o),
            ("motor_rear", o, s),
            ("knee_front", m, math.pi - m),
            ("knee_rear", -(math.pi - m), -m),
        ):
            sign = _axis_sign(robot, leg[role])
            ranges[leg[role]] = (lo, hi) if sign > 0 else (-hi, -lo)
    return ranges


def posture_term(robot: RobotModel, **kwargs) -> Term:
    """The OLYMPUS posture limits as a constraint term of the generic OCP."""
    return Term("joint_range", lower=0.0, params={"ranges": posture_ranges(robot, **kwargs)},
                label="olympus_posture")


__all__ = ["posture_ranges", "posture_term", "MAX_SQUAT_DEG", "KNEE_MARGIN_DEG"]
