"""Plot results as PNG: one result gives its jump figure, several their comparison figure.

The jump figure shows body and paw heights, motor torques with their limits, motor angles and
speeds, the torque-speed plane with the motor envelope, ground reaction and spring forces over
the stance / flight / landing bands; panels whose series a result lacks say so.
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from trajopt.cli import UsageError

HELP = "plot results as PNG (one: the jump figure; several: overlaid comparison)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("results", nargs="+", help="trajectories (NAME.npz / NAME.json)")
    parser.add_argument("--out", required=True, metavar="FILE.png", help="PNG to write")
    parser.add_argument("--labels", help="comma-separated names, one per result")
    parser.add_argument(
        "--align",
        choices=("start", "liftoff"),
        default="start",
        help="comparison time axis: from each start, or from each lift-off",
    )
    parser.add_argument("--title", help="figure title")
    parser.add_argument(
        "--window",
        metavar="jump|T0,T1",
        help="time span to plot: 'jump' (command/lift-off to touchdown) or T0,T1 seconds (write --window=-0.4,1 for a negative T0)",
    )
    parser.add_argument("--robot", metavar="URDF", help="robot for results without robot metadata")
    parser.add_argument("--dpi", type=int, default=100, help="resolution (50..400)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")


def _window(text: str | None, n_results: int):
    if text is None:
        return None
    if text == "jump":
        if n_results > 1:
            raise UsageError("--window jump is for one result; give T0,T1 for a comparison")
        return "jump"
    try:
        t0, t1 = (float(x) for x in text.split(","))
    except ValueError:
        raise UsageError(f"--window must be 'jump' or T0,T1 in seconds, got {text!r}") from None
    if not t1 > t0:
        raise UsageError(f"--window needs T1 > T0, got {text!r}")
    return (t0, t1)


def run(args: argparse.Namespace) -> int:
    from trajopt.paths import output_path
    from trajopt.trajectory import Trajectory
    from trajopt.viz.plots import comparison_figure, jump_figure, save_png
    from trajopt.viz.source import MissingRobotError

    output_path(args.out, "--out", (".png",))
    if not 50 <= args.dpi <= 400:
        raise UsageError(f"--dpi must be in [50, 400], got {args.dpi}")
    labels = None
    if args.labels:
        labels = [s.strip() for s in args.labels.split(",")]
        if len(labels) != len(args.results):
            raise UsageError(f"--labels has {len(labels)} names for {len(args.results)} results")
    window = _window(args.window, len(args.results))
    trajs = [Trajectory.load(p) for p in args.results]
    robots = None
    if args.robot:
        from trajopt.model.load import load_robot

        robot = load_robot(args.robot)
        robots = [robot] * len(trajs)
    names = labels or [
        str(t.metadata.get("label") or Path(p).with_suffix("").name)
        for t, p in zip(trajs, args.results, strict=True)
    ]
    try:
        if len(trajs) == 1:
            fig = jump_figure(
                trajs[0], robots[0] if robots else None, title=args.title or names[0], window=window
            )
        else:
            fig = comparison_figure(
                trajs, names, robots, align=args.align, title=args.title, window=window
            )
    except MissingRobotError as exc:
        hint = "" if args.robot else "; pass --robot URDF"  # given: it is the wrong one
        raise UsageError(f"{exc}{hint}") from None
    path = save_png(fig, args.out, dpi=args.dpi)
    notes = list(getattr(fig, "trajopt_notes", []))
    if args.json:
        print(json.dumps({"out": str(path), "results": args.results, "left_out": notes}))
    else:
        print(f"wrote {path}")
        for note in notes:
            print(f"  left out: {note}")
    return 0
