"""All benchmarks against their peers in one run, printed as one markdown table.

Rows (see each bench_* module for what exactly is timed):
- the CasADi twin against Pinocchio's C++ (bench_twin_pinocchio): RNEA, CRBA, a frame
  Jacobian, RNEA derivatives; per call and batched (map), in CasADi's VM and compiled to C;
- our simulator against MuJoCo (bench_mujoco): the same jumps replayed open loop in both
  engines (apex and lift-off velocity differences, closure drift), and wall time per simulated
  second at equal accuracy;
- the vertical-jump OCP on IPOPT-MUMPS, FATROP and compiled C (bench_backends): solve time,
  iterations, same optimum;
- the grid search (bench_grid.measure): designs per second, local pool against one core;
- co-design (bench_codesign): one NLP over design and trajectory against one fixed-design
  OCP solve;
- the contact-sequence OCP (bench_sequence): the quadruped's jumps, the rail rig's three hops
  and the quadruped's bound against the rail rig's vertical jump.

Every time is a median of repeated runs; `ratio` = ours_s / baseline_s, both measured in this
run (below 1: ours is faster). Rows whose dependency is missing say so.
Usage: python benchmarks/run.py [--quick] [--json] [--only twin,mujoco,ocp,grid,codesign,sequence]
`--quick` (fewer repeats, no first-time compilation) is a short run once the compiled-code
cache is warm (one run without --quick warms it).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

# One BLAS thread: MUMPS on small KKT systems is fastest single-threaded, and a second busy
# thread would steal the other core from the pool rows on this 2-core machine.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from _rows import fmt_seconds, row, unavailable  # noqa: E402

SECTIONS = ("twin", "mujoco", "ocp", "grid", "codesign", "sequence")


def grid_rows(quick: bool) -> list[dict]:
    try:
        from bench_grid import grid_sample, measure

        from trajopt.design.evaluate import JumpProtocol
        from trajopt.design.space import GridSpec
    except ImportError as exc:
        return [unavailable("grid search, designs per second", f"trajopt.design: {exc}")]
    workers = os.cpu_count() or 1
    designs = GridSpec().designs()
    sample_size = 16 if quick else 48  # enough designs to amortise the workers' start-up
    sample = grid_sample(designs, sample_size)  # seeded, across the whole grid
    out = []
    for gravity in ("earth", "mars"):  # Mars jumps fly longer: the slower grid
        tasks = [(i, d, JumpProtocol(gravity=gravity), "sim") for i, d in enumerate(sample)]
        serial = measure(tasks, 1)
        pool = measure(tasks, workers)
        full_grid_min = len(designs) / pool / 60.0
        out.append(
            row(
                f"grid search, {gravity}, simulated paper jump per design "
                f"({len(sample)} designs drawn across the grid)",
                f"local pool ({workers} workers)",
                1.0 / pool,
                "one core",
                1.0 / serial,
                "s per design",
                note=(
                    f"{pool:.2f} vs {serial:.2f} designs/s; full 12,505-design grid "
                    f"{full_grid_min:.0f} min on the pool"
                ),
                designs_per_s=pool,
                baseline_designs_per_s=serial,
                gravity=gravity,
            )
        )
    return out


def collect(sections: list[str], quick: bool) -> list[dict]:
    out = []
    for section in sections:
        t0 = time.perf_counter()
        try:
            if section == "twin":
                from bench_twin_pinocchio import rows
            elif section == "mujoco":
                from bench_mujoco import rows
            elif section == "ocp":
                from bench_backends import rows
            elif section == "codesign":
                from bench_codesign import rows
            elif section == "sequence":
                from bench_sequence import rows
            else:
                rows = grid_rows
            got = rows(quick)
        except ImportError as exc:
            got = [unavailable(section, f"import failed: {exc}")]
        for r in got:
            r["section"] = section
        out.extend(got)
        print(f"[{section}: {len(got)} rows in {time.perf_counter() - t0:.1f} s]", file=sys.stderr)
    return out


def _ratio(r: dict) -> str:
    return "-" if r["ratio"] is None else f"{r['ratio']:.3g}"


def markdown(rows: list[dict]) -> str:
    lines = [
        "| benchmark | ours | ours | baseline | baseline | ratio | unit | notes |",
        "|---|---|---:|---|---:|---:|---|---|",
    ]
    for r in rows:
        note = r.get("note", "")
        if "apex_relative_difference" in r and r["apex_relative_difference"] is not None:
            note = f"apex diff {r['apex_relative_difference']:.2%}; {note}"
        lines.append(
            f"| {r['name']} | {r['ours']} | {fmt_seconds(r['ours_s'])} | {r['baseline']} | "
            f"{fmt_seconds(r['baseline_s'])} | {_ratio(r)} | {r['unit']} | {note} |"
        )
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer repeats, no compilation")
    ap.add_argument("--json", action="store_true", help="print a JSON list of rows")
    ap.add_argument("--only", default=",".join(SECTIONS), help=f"sections of {SECTIONS}")
    ap.add_argument("--out", help="also write the table to FILE.md and the rows to FILE.json")
    ap.add_argument(
        "--readme",
        help="also replace the table between the benchmark markers of this file (docs/performance.md)",
    )
    args = ap.parse_args(argv)
    sections = [s.strip() for s in args.only.split(",") if s.strip()]
    bad = [s for s in sections if s not in SECTIONS]
    if bad:
        print(f"error: --only: unknown sections {bad}; choose from {SECTIONS}", file=sys.stderr)
        return 2
    t0 = time.perf_counter()
    load = os.getloadavg()[0]
    rows = collect(sections, args.quick)
    footer = (
        f"{len(rows)} rows in {time.perf_counter() - t0:.0f} s on {os.cpu_count()} cores "
        f"(load average {load:.1f} at the start: other processes share the cores); "
        "ratio = ours / baseline (below 1: ours faster)"
    )
    if args.json:
        print(json.dumps(rows, indent=1, default=float))
    else:
        print(markdown(rows) + "\n\n" + footer)
    if args.out:
        base = Path(args.out).with_suffix("")
        base.parent.mkdir(parents=True, exist_ok=True)
        command = "python benchmarks/run.py" + (" --quick" if args.quick else "")
        base.with_suffix(".md").write_text(
            f"Generated by `{command}`.\n\n{markdown(rows)}\n\n{footer}\n"
        )
        base.with_suffix(".json").write_text(json.dumps(rows, indent=1, default=float) + "\n")
    if args.readme:
        command = "python benchmarks/run.py" + (" --quick" if args.quick else "")
        write_readme_table(
            Path(args.readme),
            f"Generated by `{command} --readme {args.readme}`.\n\n{markdown(rows)}\n\n{footer}",
        )
    return 0


README_BEGIN, README_END = "<!-- benchmarks:begin -->", "<!-- benchmarks:end -->"


def write_readme_table(readme: Path, table: str) -> None:
    """Replace what stands between the benchmark markers of `readme` with `table`."""
    text = readme.read_text()
    if README_BEGIN not in text or README_END not in text:
        raise SystemExit(f"error: {readme} has no {README_BEGIN} ... {README_END} markers")
    head, rest = text.split(README_BEGIN, 1)
    _, tail = rest.split(README_END, 1)
    readme.write_text(f"{head}{README_BEGIN}\n{table}\n{README_END}{tail}")


if __name__ == "__main__":
    sys.exit(main())
