"""Describe a robot: mass, degrees of freedom, loop closures, actuators, nominal stance."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np
import pinocchio as pin

HELP = "describe a robot URDF (default: urdf/olympus_biped.urdf)"
DEFAULT_URDF = Path(__file__).resolve().parents[2] / "urdf" / "olympus_biped.urdf"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("urdf", nargs="?", default=str(DEFAULT_URDF), help="URDF file")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def describe(urdf: str) -> dict:
    """The facts `trajopt model` reports, measured on the loaded model."""
    from trajopt.model.closure import closure_residual, project_closure
    from trajopt.model.convention import NOMINAL_THETA, posture_q
    from trajopt.model.extent import standing_height
    from trajopt.model.load import load_robot

    robot = load_robot(urdf)
    q = project_closure(robot, posture_q(robot, NOMINAL_THETA))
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
    return {
        "name": robot.name,
        "file": str(Path(urdf)),
        "base_type": robot.base_type,
        "nq": robot.nq,
        "nv": robot.nv,
        "legs": len(robot.legs),
        "total_mass_kg": robot.total_mass_kg,
        "standing_height_m": standing_height(robot, q) if robot.legs else None,
        "loop_closures": len(robot.closures),
        "actuated_joints": [a.joint for a in robot.actuators],
        "springs": len(robot.springs),
        "spring_stiffness_n_per_m": [s.stiffness_n_per_m for s in robot.springs],
        "spring_natural_length_m": [s.natural_length_m for s in robot.springs],
        "knee_distance_at_nominal_m": knees[0] if knees else None,
        "nominal_theta_deg": float(np.degrees(NOMINAL_THETA)),
        "closure_residual_m": float(np.max(np.abs(residual))) if residual.size else 0.0,
        "warnings": list(robot.warnings)
        + ([] if robot.legs else [f"robot {robot.name!r} has no <paw>: no legs to stand or jump on"]),
    }


def run(args: argparse.Namespace) -> int:
    facts = describe(args.urdf)
    for warning in facts["warnings"]:
        print(f"warning: {warning}", file=sys.stderr)
    if args.json:
        print(json.dumps(facts))
        return 0
    width = max(len(k) for k in facts)
    for key, value in facts.items():
        print(f"{key:<{width}}  {value}")
    return 0
