"""Grid search of 5-bar link lengths and knee-spring stiffness (the paper's design study).

Sweeps l1 (thigh), l3 (calf) and k, jumps every design with the paper's PID protocol (biped on
the vertical rail, hips locked), streams one row per design to a resumable CSV, then writes
heatmaps per stiffness and a summary (JSON + Markdown). Re-running the same command resumes an
interrupted sweep; a finished one is left as it is and only re-summarised.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

from trajopt.cli import UsageError
from trajopt.design.evaluate import EVALUATORS, JumpProtocol
from trajopt.design.grid import run_grid
from trajopt.design.heatmaps import plot_heatmaps
from trajopt.design.ocp_grid import OCP_STUDY_KNOTS, OCP_STUDY_PAW, run_ocp_grid
from trajopt.design.space import LAYOUTS, GridSpec, Sweep
from trajopt.design.store import StoreError, read_grid_csv, read_wall_times, sidecar
from trajopt.design.summary import markdown, summarize
from trajopt.paths import output_path

HELP = "grid search of link lengths and spring stiffness (paper protocol), resumable"


def add_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--gravity", default="earth", help="earth | mars | moon | m/s^2 (default earth)")
    p.add_argument(
        "--l1", nargs=3, type=float, default=(0.10, 0.30, 0.005), metavar=("START", "STOP", "STEP"),
        help="thigh length sweep in m (default 0.10 0.30 0.005)",
    )  # fmt: skip
    p.add_argument(
        "--l3", nargs=3, type=float, default=(0.15, 0.45, 0.005), metavar=("START", "STOP", "STEP"),
        help="calf length sweep in m (default 0.15 0.45 0.005)",
    )  # fmt: skip
    p.add_argument(
        "--k", nargs=3, type=float, default=(600.0, 1000.0, 100.0),
        metavar=("START", "STOP", "STEP"), help="spring stiffness sweep in N/m (default 600 1000 100)",
    )  # fmt: skip
    p.add_argument("--l0", type=float, default=0.09, help="motor spacing in m (default 0.09)")
    p.add_argument("--layout", choices=LAYOUTS, default="symmetric", help="5-bar layout")
    p.add_argument(
        "--rear-thigh-ratio", type=float, default=0.5,
        help="parallel layout: rear thigh l2 = ratio * l1, rear calf l4 = l3 + l1 - l2 (default 0.5)",
    )  # fmt: skip
    p.add_argument(
        "--torque-limit-nm",
        type=float,
        default=21.6,
        help="saturation (default 21.6; paper text 22.5)",
    )
    p.add_argument("--squat-deg", type=float, default=120.0, help="squat angle (default 120)")
    p.add_argument(
        "--loss-model", choices=("default", "calibrated"), default="default",
        help="simulator losses: default (knee damping 0.1 Nms/rad) or calibrated (trajopt/sim/loss_fit.json)",
    )  # fmt: skip
    p.add_argument(
        "--spring-natural-length", default="0.2", metavar="M|nominal",
        help="knee spring natural length in m for every design (default 0.2, the paper's text),"
        " or nominal: each design's knee distance at 17.5 deg",
    )  # fmt: skip
    p.add_argument(
        "--no-housing-contact", action="store_true",
        help="the motor housings and body pass through the ground (default: they meet it)",
    )  # fmt: skip
    p.add_argument(
        "--rank-partial", action="store_true",
        help="the summary ranks partial squats too (default: full squats only)",
    )  # fmt: skip
    p.add_argument("--evaluator", choices=sorted(EVALUATORS), default="sim", help="default sim")
    p.add_argument("--workers", type=int, default=os.cpu_count() or 1, help="local processes")
    p.add_argument("--scheduler", metavar="ADDRESS", help="Dask scheduler (tcp://host:port)")
    p.add_argument("--out", type=Path, help="CSV (default results/grid_<gravity>[_parallel].csv)")
    p.add_argument("--restart", action="store_true", help="discard an existing result file")
    p.add_argument(
        "--reuse", type=Path, action="append", default=[], metavar="CSV",
        help="copy rows of the same study from another grid's CSV (e.g. a coarser one)",
    )  # fmt: skip
    p.add_argument("--max-designs", type=int, help="stop after this many new designs")
    p.add_argument("--no-plot", action="store_true", help="skip the heatmaps")
    p.add_argument("--no-progress", action="store_true", help="no progress bar")
    p.add_argument("--json", action="store_true", help="print the summary as JSON")


def check_scheduler(address: str, timeout_s: float = 5.0) -> None:
    """A Dask scheduler address tcp://HOST:PORT that accepts connections (checked before the
    sweep writes anything; Dask itself would wait 20 s and raise OSError)."""
    import socket
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(address)
        scheme, host, port = parts.scheme, parts.hostname, parts.port
    except ValueError:
        scheme = host = port = None
    if scheme != "tcp" or not host or not port:
        raise UsageError(f"--scheduler {address!r}: expected tcp://HOST:PORT")
    try:
        socket.create_connection((host, port), timeout=timeout_s).close()
    except OSError as exc:
        raise UsageError(f"--scheduler {address}: cannot connect ({exc})") from None


def output_paths(out: Path) -> dict[str, Path]:
    """Heatmap and summary files that go with the CSV `out`."""
    stem = out.stem
    summary = (
        stem.replace("grid_", "grid_summary_", 1) if stem.startswith("grid_") else f"{stem}_summary"
    )
    return {
        "png": out.with_suffix(".png"),
        "json": out.with_name(summary + ".json"),
        "md": out.with_name(summary + ".md"),
    }


def run(args: argparse.Namespace) -> int:
    try:
        spec = GridSpec(
            l1=Sweep(*args.l1), l3=Sweep(*args.l3), k=Sweep(*args.k), l0_m=args.l0,
            layout=args.layout, rear_thigh_ratio=args.rear_thigh_ratio,
        )  # fmt: skip
        protocol = JumpProtocol(
            gravity=args.gravity, torque_limit_nm=args.torque_limit_nm, squat_deg=args.squat_deg,
            loss_model=args.loss_model, spring_natural_length=args.spring_natural_length,
            housing_contact=not args.no_housing_contact,
        )  # fmt: skip
    except ValueError as exc:
        raise UsageError(str(exc)) from None
    if args.workers < 1:
        raise UsageError(f"--workers must be >= 1, got {args.workers}")
    if args.max_designs is not None and args.max_designs < 0:
        raise UsageError(f"--max-designs must be >= 0, got {args.max_designs}")
    suffix = "" if args.layout == "symmetric" else f"_{args.layout}"
    out = args.out or Path("results") / f"grid_{protocol.gravity_name}{suffix}.csv"
    for path in (out, sidecar(out, ".meta.json"), sidecar(out, ".wall_time.csv"),
                 *output_paths(out).values()):  # fmt: skip
        output_path(path, "--out")
    for other in args.reuse:
        if not Path(other).is_file():
            raise UsageError(f"--reuse {other}: no such grid CSV")
    if args.scheduler:
        check_scheduler(args.scheduler)
    try:
        if args.evaluator == "ocp" and not args.scheduler and args.max_designs is None:
            # Optimal jumps: sequential, each design warm-started from its grid neighbour.
            result = run_ocp_grid(
                spec, protocol, out, restart=args.restart, progress=not args.no_progress
            )
        else:
            result = run_grid(
                spec, protocol, out, evaluator=args.evaluator, workers=args.workers,
                scheduler=args.scheduler, restart=args.restart, progress=not args.no_progress,
                max_designs=args.max_designs, reuse=tuple(args.reuse),
            )  # fmt: skip
    except (StoreError, FileNotFoundError) as exc:
        raise UsageError(str(exc)) from None
    if result.errors:
        print(
            f"{len(result.errors)} designs raised (flagged in status); first: {result.errors[0]}",
            file=sys.stderr,
        )
    if not result.complete:
        msg = {"complete": False, "csv": str(out), "evaluated": result.evaluated,
               "done": result.resumed + result.evaluated, "designs": result.designs,
               "wall_time_s": round(result.wall_time_s, 3)}  # fmt: skip
        print(json.dumps(msg) if args.json else f"partial: {msg}")
        return 0
    rows = read_grid_csv(out)
    walls = read_wall_times(sidecar(out, ".wall_time.csv"))
    summary = summarize(
        rows, wall_time_s=round(result.wall_time_s, 3), include_partial=args.rank_partial
    )
    summary["warm_start_notes"] = len(result.notes)
    summary["design_wall_time_s"] = round(sum(w for w in walls.values() if w == w), 3)
    summary["csv"] = str(out)
    summary["grid"] = spec.as_dict()
    summary["protocol"] = protocol.as_dict()
    summary["evaluator"] = args.evaluator
    paths = output_paths(out)
    title = (
        f"Grid search, {protocol.gravity_name} ({protocol.gravity_m_s2} m/s^2), {args.layout} 5-bar,"
        f" {protocol.torque_limit_nm} Nm, squat {protocol.squat_deg:g} deg, evaluator {args.evaluator}"
        f", spring natural length {protocol.spring_natural_length}"
        f"{' m' if protocol.spring_natural_length_m else ''}, housing contact"
        f" {'on' if protocol.housing_contact else 'off'}"
        + (
            f", {OCP_STUDY_PAW} paw, {OCP_STUDY_KNOTS} stance knots"
            if args.evaluator == "ocp"
            else ""
        )
    )
    if not args.no_plot and summary["best"] is not None:
        plot_heatmaps(rows, paths["png"], title)
    paths["json"].write_text(json.dumps(summary, indent=2) + "\n")
    paths["md"].write_text(markdown(summary, title))
    if args.json:
        print(json.dumps(summary, indent=2))
    else:
        best = summary["best"]
        print(f"{summary['designs']} designs, {summary['failed']} failed -> {out}")
        if best:
            print(
                f"best: l1={best['l1_m']:.3f} l3={best['l3_m']:.3f} k={best['k_n_per_m']:.0f}"
                f" apex {best['apex_body_height_m']:.3f} m"
            )
        print(f"summary: {paths['md']}")
    return 0
