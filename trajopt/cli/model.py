"""Describe a robot: mass, degrees of freedom, loop closures, actuators, contacts, nominal stance."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

HELP = "describe a robot (.urdf, .yaml side file or .xml MJCF; default: urdf/olympus_biped.urdf)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "urdf",
        nargs="?",
        default=None,
        metavar="ROBOT",
        help="robot file: URDF (custom elements inside), YAML side file or MJCF",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def default_robot_file() -> str:
    """The OLYMPUS biped (imported only when no robot is named)."""
    from trajopt.model.olympus import committed_path

    return str(committed_path("olympus_biped.urdf"))


def describe(path: str) -> dict:
    """The facts `trajopt model` reports, measured on the loaded model at its nominal posture
    (the description's, loops closed, standing on its contacts)."""
    from trajopt.model.closure import ClosureError, closure_residual
    from trajopt.model.description import RobotDescriptionError
    from trajopt.model.extent import standing_height
    from trajopt.model.load import load_robot
    from trajopt.model.posture import nominal_configuration

    robot = load_robot(path)
    src = str(robot.description_file or path)
    try:
        q = nominal_configuration(robot)
    except ClosureError as exc:
        raise RobotDescriptionError(
            src, "nominal_posture", f"the loops do not close: {exc}"
        ) from None
    pin.framesForwardKinematics(robot.model, robot.data, q)
    knees = [
        float(
            np.linalg.norm(
                robot.data.oMf[s.frame1_id].translation - robot.data.oMf[s.frame2_id].translation
            )
        )
        for s in robot.springs
    ]
    residual = closure_residual(robot, q)
    warnings = list(robot.warnings)
    try:
        height = standing_height(robot, q)
    except ValueError as exc:  # no visual geometry, or no contacts to stand on
        height = None
        warnings.append(f"{src}: no standing height: {exc}")
    facts = {
        "name": robot.name,
        "file": str(Path(path)),
        "base_type": robot.base_type,
        "base_frame": robot.base_frame,
        "nq": robot.nq,
        "nv": robot.nv,
        "legs": len(robot.legs),
        "total_mass_kg": robot.total_mass_kg,
        "standing_height_m": height,
        "loop_closures": len(robot.closures),
        "actuated_joints": [a.joint for a in robot.actuators],
        "contacts": [
            {"name": c.name, "frame": c.frame, "radius_m": c.radius_m} for c in robot.contacts
        ],
        "springs": len(robot.springs),
        "spring_stiffness_n_per_m": [s.stiffness_n_per_m for s in robot.springs],
        "spring_natural_length_m": [s.natural_length_m for s in robot.springs],
        "knee_distance_at_nominal_m": knees[0] if knees else None,
        "closure_residual_m": float(np.max(np.abs(residual))) if residual.size else 0.0,
        "warnings": warnings,
    }
    if robot.legs:  # 5-bar legs (OLYMPUS's <paw>): the paper's squat angle, measured at q
        from trajopt.model.convention import theta_from_joints

        thetas = [
            theta_from_joints(q[robot.idx_q(leg["motor_front"])], q[robot.idx_q(leg["motor_rear"])])
            for leg in robot.legs
        ]
        facts["nominal_theta_deg"] = float(np.degrees(np.mean(thetas)))
    return facts


def run(args: argparse.Namespace) -> int:
    facts = describe(args.urdf or default_robot_file())
    for warning in facts["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(facts))
        return 0
    width = max(len(k) for k in facts)
    for key, value in facts.items():
        print(f"{key:<{width}}  {value}")
    return 0
