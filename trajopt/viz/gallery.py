"""Figures (and optionally replay pages) for every saved result in some directories.

    python -m trajopt.viz.gallery results/ocp --out results/ocp/figures [--html] [--window jump]

writes `NAME.png` (the jump figure) per result, `NAME.html` with --html, and `index.md`, a
table of the results with their apex, source and solver status linking the figures. Files
that are not trajectories (summaries, warm starts) are skipped and listed as such.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from tqdm import tqdm

from trajopt.trajectory import FORMAT_VERSION, Trajectory
from trajopt.viz.plots import jump_figure, save_png
from trajopt.viz.replay import write_html


def result_files(directory: str | Path) -> list[Path]:
    """Saved trajectories in `directory`: NAME.npz next to a NAME.json with a format_version."""
    found = []
    for npz in sorted(Path(directory).glob("*.npz")):
        side = npz.with_suffix(".json")
        if not side.is_file():
            continue
        try:
            meta = json.loads(side.read_text())
        except json.JSONDecodeError:
            continue
        if (
            isinstance(meta, dict)
            and str(meta.get("format_version", "")).split(".")[0] == (FORMAT_VERSION.split(".")[0])
        ):
            found.append(npz)
    return found


def write_gallery(
    paths: list[Path], out_dir: str | Path, html: bool = False, window: str | None = "jump"
) -> list[dict]:
    """Write the figures (and pages) of `paths` into `out_dir`; returns one row per result."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for path in tqdm(paths, desc="gallery", unit="result", file=sys.stderr):
        traj = Trajectory.load(path)
        name = path.with_suffix("").name
        figure = save_png(jump_figure(traj, title=name, window=window), out_dir / f"{name}.png")
        row = {
            "name": name,
            "figure": figure.name,
            "apex_body_height_m": traj.metrics.get("apex_body_height_m"),
            "source": traj.metadata.get("source", ""),
            "status": (traj.metadata.get("solver") or {}).get("status", ""),
        }
        if html:
            row["page"] = write_html(traj, out_dir / f"{name}.html").name
        rows.append(row)
    lines = ["| result | apex (m) | source | status | figure |", "|---|---|---|---|---|"]
    for r in rows:
        apex = f"{r['apex_body_height_m']:.3f}" if r["apex_body_height_m"] is not None else ""
        link = f"[png]({r['figure']})" + (f" [replay]({r['page']})" if "page" in r else "")
        lines.append(f"| {r['name']} | {apex} | {r['source']} | {r['status']} | {link} |")
    (out_dir / "index.md").write_text(
        "# Result figures\n\nWritten by `python -m trajopt.viz.gallery`.\n\n"
        + "\n".join(lines)
        + "\n"
    )
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m trajopt.viz.gallery", description=__doc__)
    parser.add_argument("directories", nargs="+", help="directories holding saved results")
    parser.add_argument("--out", required=True, help="directory for the figures and index.md")
    parser.add_argument("--html", action="store_true", help="also write replay pages (~1-2 MB)")
    parser.add_argument("--window", choices=("jump", "all"), default="jump", help="time span")
    args = parser.parse_args(argv)
    paths = []
    for d in args.directories:
        if not Path(d).is_dir():
            print(f"error: {d}: not a directory", file=sys.stderr)
            return 2
        paths += result_files(d)
    if not paths:
        print(f"error: no saved trajectories in {', '.join(args.directories)}", file=sys.stderr)
        return 2
    rows = write_gallery(paths, args.out, args.html, None if args.window == "all" else "jump")
    print(f"wrote {len(rows)} figures and {Path(args.out) / 'index.md'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
