"""Export a robot to MJCF for MuJoCo (closures as site connects, knee springs as tendons)."""

from __future__ import annotations

import argparse
import json

from trajopt.cli import UsageError
from trajopt.cli.model import default_robot_file
from trajopt.paths import output_path

HELP = (
    "export a robot (.urdf, .yaml, .xml) to MuJoCo MJCF (same bodies, inertias, closures, motors)"
)


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "urdf",
        nargs="?",
        default=None,
        metavar="ROBOT",
        help="robot file, as --robot (default: the biped)",
    )
    parser.add_argument(
        "--robot",
        default=None,
        help="robot file: URDF with custom elements, YAML side file or MJCF (default: the biped)",
    )
    parser.add_argument("--out", required=True, help="MJCF file to write (FILE.xml)")
    parser.add_argument("--timestep", type=float, default=5e-4, help="MuJoCo time step in s")
    parser.add_argument(
        "--integrator",
        default="implicitfast",
        choices=("Euler", "implicit", "implicitfast", "RK4"),
        help="MuJoCo integrator",
    )
    parser.add_argument(
        "--friction", type=float, default=1.0, help="paw-ground friction coefficient"
    )
    parser.add_argument(
        "--contact-timeconst", type=float, default=0.005, help="contact solref time constant in s"
    )
    parser.add_argument("--no-ground", action="store_true", help="omit the ground plane")
    parser.add_argument("--json", action="store_true", help="print a JSON summary")


def run(args: argparse.Namespace) -> int:
    from trajopt.model.load import load_robot
    from trajopt.model.mjcf import MjcfContact, MjcfOptions, to_mjcf

    out = output_path(args.out, "--out", (".xml",))
    if not (0.0 < args.timestep <= 0.05):
        raise UsageError(f"--timestep must be in (0, 0.05] s, got {args.timestep}")
    if not (0.0 <= args.friction <= 10.0):  # NaN fails too
        raise UsageError(f"--friction must be in [0, 10], got {args.friction}")
    if not (0.0 < args.contact_timeconst <= 1.0):
        raise UsageError(f"--contact-timeconst must be in (0, 1] s, got {args.contact_timeconst}")
    if args.urdf is not None and args.robot is not None and args.urdf != args.robot:
        raise UsageError(f"give the robot once: {args.urdf!r} and --robot {args.robot!r}")
    robot_file = args.robot or args.urdf or default_robot_file()
    robot = load_robot(robot_file)
    options = MjcfOptions(
        timestep_s=args.timestep,
        integrator=args.integrator,
        contact=MjcfContact(friction_coefficient=args.friction, timeconst_s=args.contact_timeconst),
        ground=not args.no_ground,
    )
    text = to_mjcf(robot, options)
    out.parent.mkdir(parents=True, exist_ok=True)
    out.write_text(text)
    summary = {
        "robot": robot.name,
        "urdf": str(robot_file),
        "robot_file": str(robot_file),
        "mjcf": str(out),
        "base_type": robot.base_type,
        "total_mass_kg": robot.total_mass_kg,
        "closures": [c.name for c in robot.closures],
        "springs": [s.name for s in robot.springs],
        "actuators": [a.name for a in robot.actuators],
        "contacts": [c.name for c in robot.contacts],
        "warnings": robot.warnings,
    }
    if args.json:
        print(json.dumps(summary))
    else:
        print(
            f"wrote {out}: {robot.name} ({robot.base_type}), {robot.total_mass_kg:.3f} kg, "
            f"{len(robot.closures)} closures, {len(robot.springs)} springs, "
            f"{len(robot.actuators)} motors"
        )
    return 0
