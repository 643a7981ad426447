"""Replay a result in meshcat: live on 127.0.0.1 (prints the URL), or as a static page (--html).

The robot is rebuilt from the result's metadata (`description_file`, the side file or robot file
it was loaded from; else `urdf_text` or `robot_params`); `--robot ROBOT` (.urdf, .yaml side
file or .xml MJCF) supplies it for results that do not carry it (checked against their
`robot_sha256`).
"""

from __future__ import annotations

import argparse
import json
import sys

from trajopt.cli import UsageError

HELP = "replay a result in meshcat (live viewer on 127.0.0.1, or a static --html page)"


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("result", help="trajectory (NAME.npz / NAME.json)")
    parser.add_argument("--speed", type=float, default=1.0, help="playback factor (1 = real time)")
    parser.add_argument("--html", metavar="OUT.html", help="write a self-contained page and exit")
    parser.add_argument("--compare", metavar="OTHER", help="a second result shown next to it")
    parser.add_argument(
        "--layout", choices=("side", "overlay"), default="side", help="how --compare is shown"
    )
    parser.add_argument(
        "--align",
        choices=("start", "liftoff"),
        default="start",
        help="with --compare: start together, or lift off together",
    )
    parser.add_argument("--fps", type=float, default=30.0, help="animation keyframes per second")
    parser.add_argument("--label", help="name of the result in the scene")
    parser.add_argument("--compare-label", help="name of the --compare result")
    parser.add_argument(
        "--robot",
        metavar="ROBOT",
        help="robot file (.urdf, .yaml side file, .xml MJCF) for results without robot metadata",
    )
    parser.add_argument(
        "--serve", action="store_true", help="with --html: also start the live viewer"
    )
    parser.add_argument(
        "--serve-seconds",
        type=float,
        metavar="S",
        help="stop the live viewer after S seconds (default: run until Ctrl-C)",
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object (page, url)")


def _robots(args, n: int):
    if not args.robot:
        return None
    from trajopt.model.load import load_robot

    robot = load_robot(args.robot)
    return tuple(robot for _ in range(n))


def run(args: argparse.Namespace) -> int:
    from trajopt.viz.replay import LiveReplay, shown_results, write_html
    from trajopt.viz.scene import ReplayOptions
    from trajopt.viz.source import MissingRobotError

    if args.html is not None:
        from trajopt.paths import output_path

        output_path(args.html, "--html", (".html", ".htm"))
    if args.serve_seconds is not None and not args.serve_seconds > 0.0:
        raise UsageError(f"--serve-seconds must be > 0, got {args.serve_seconds}")
    options = ReplayOptions(speed=args.speed, fps=args.fps, layout=args.layout, align=args.align)
    n = 1 if args.compare is None else 2
    labels = None
    if args.label or args.compare_label:
        labels = (args.label or "result", args.compare_label or "compare")[:n]
    robots = _robots(args, n)
    try:
        results = shown_results(args.result, args.compare, labels, robots)
    except MissingRobotError as exc:
        hint = "" if args.robot else "; pass --robot ROBOT"  # given: it is the wrong one
        raise UsageError(f"{exc}{hint}") from None
    out = {}
    if args.html:
        page = write_html(
            results[0].traj,
            args.html,
            results[1].traj if n == 2 else None,
            options,
            tuple(r.label for r in results),
            robots=tuple(r.robot for r in results),
        )
        out["html"] = str(page)
        if not args.json:
            print(f"wrote {page} ({page.stat().st_size / 1e6:.2f} MB): open it in a browser")
        if not args.serve:
            if args.json:
                print(json.dumps(out))
            return 0
    with LiveReplay(
        results[0].traj,
        results[1].traj if n == 2 else None,
        options,
        tuple(r.label for r in results),
        robots=tuple(r.robot for r in results),
    ) as live:
        out["url"] = live.url
        if args.json:
            print(json.dumps(out), flush=True)
        else:
            print(f"meshcat replay at {live.url} (Ctrl-C to stop)", flush=True)
        try:
            live.serve(args.serve_seconds)
        except KeyboardInterrupt:
            print("stopped", file=sys.stderr)
    return 0
