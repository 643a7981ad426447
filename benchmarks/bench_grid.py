"""Grid throughput: designs per second, one core vs the local pool, per evaluator and gravity.

A sample of designs spread evenly over the paper's 12,505-design grid (every n-th design) is
evaluated in process and on the local pool; the table gives designs/s and the projected time
of the full grid. Usage: python benchmarks/bench_grid.py [--sample 24] [--evaluator sim]
"""

from __future__ import annotations

import argparse
import os
import time

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.pool import run_tasks
from trajopt.design.space import GridSpec


def measure(tasks, workers: int) -> float:
    t0 = time.perf_counter()
    n = sum(1 for _ in run_tasks(tasks, workers))
    assert n == len(tasks)
    return len(tasks) / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=24, help="designs per measurement")
    ap.add_argument("--evaluator", nargs="+", default=["energy-bound", "sim"])
    ap.add_argument("--gravity", nargs="+", default=["earth", "mars"])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    args = ap.parse_args()
    designs = GridSpec().designs()
    stride = max(1, len(designs) // args.sample)
    sample = designs[::stride][: args.sample]
    print(f"{len(sample)} designs sampled every {stride} of {len(designs)}; pool = {args.workers}")
    print(f"{'evaluator':<13} {'gravity':<7} {'1 core (1/s)':>13} {'pool (1/s)':>11} "
          f"{'speed-up':>9} {'full grid, pool':>16}")  # fmt: skip
    for ev in args.evaluator:
        for g in args.gravity:
            tasks = [(i, d, JumpProtocol(gravity=g), ev) for i, d in enumerate(sample)]
            serial = measure(tasks, 1)
            pool = measure(tasks, args.workers)
            full_min = len(designs) / pool / 60.0
            print(f"{ev:<13} {g:<7} {serial:>13.2f} {pool:>11.2f} {pool / serial:>9.2f} "
                  f"{full_min:>12.1f} min")  # fmt: skip


if __name__ == "__main__":
    main()
