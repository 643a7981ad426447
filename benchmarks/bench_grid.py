"""Grid throughput: designs per second, one core vs the local pool, per evaluator and gravity.

A sample of designs drawn uniformly (seeded) from the paper's whole 12,505-design grid is
evaluated in process and on the local pool; the table gives designs/s and the projected time
of the full grid. (A stride through the grid's l1-major, l3, k order is no sample: a stride
divisible by the 5 spring stiffnesses sees one k only, and the first designs are all corner
designs.) Serial CPU time per design is printed too: on a shared machine it is the steadier
number (the pool's wall time includes waiting for the cores).
Usage: python benchmarks/bench_grid.py [--sample 24] [--evaluator sim] [--gravity mars]
       python benchmarks/bench_grid.py --compare-housing --sample 24   # the housings' CPU cost
"""

from __future__ import annotations

import argparse
import os
import time

import numpy as np

from trajopt.design.evaluate import JumpProtocol
from trajopt.design.pool import run_tasks
from trajopt.design.space import Design, GridSpec

SAMPLE_SEED = 0


def grid_sample(designs: list[Design], size: int, seed: int = SAMPLE_SEED) -> list[Design]:
    """`size` designs drawn uniformly without replacement (seeded), in grid order."""
    rng = np.random.default_rng(seed)
    picked = np.sort(rng.choice(len(designs), size=min(size, len(designs)), replace=False))
    return [designs[int(i)] for i in picked]


def measure(tasks, workers: int) -> float:
    """Designs per second (wall time) of `tasks` on `workers` processes."""
    t0 = time.perf_counter()
    n = sum(1 for _ in run_tasks(tasks, workers))
    assert n == len(tasks)
    return len(tasks) / (time.perf_counter() - t0)


def measure_cpu(tasks) -> float:
    """CPU seconds per design of `tasks` evaluated in this process."""
    c0 = time.process_time()
    n = sum(1 for _ in run_tasks(tasks, 1))
    return (time.process_time() - c0) / n


def compare_housing(sample: list[Design], args) -> None:
    """CPU ms/design with housing contact on and off, alternating design by design in one
    process, so that a shared machine's load weighs on both alike; the ratio is the cost."""
    cpu = {True: 0.0, False: 0.0}
    for g in args.gravity:
        for i, d in enumerate(sample):
            for on in (True, False) if i % 2 == 0 else (False, True):
                p = JumpProtocol(gravity=g, spring_natural_length=args.spring_natural_length,
                                 housing_contact=on)  # fmt: skip
                c0 = time.process_time()
                sum(1 for _ in run_tasks([(i, d, p, "sim")], 1))
                cpu[on] += time.process_time() - c0
    n = len(sample) * len(args.gravity)
    print(
        f"{n} designs ({', '.join(args.gravity)}), spring natural length {args.spring_natural_length}"
    )
    print(f"{'housing contact':<16} {'CPU ms/design':>13}")
    for on in (False, True):
        print(f"{'on' if on else 'off':<16} {1e3 * cpu[on] / n:>13.1f}")
    print(f"ratio on/off: {cpu[True] / cpu[False]:.3f}")
    with open("/proc/loadavg") as f:
        print(f"load average at the end: {' '.join(f.read().split()[:3])}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sample", type=int, default=24, help="designs per measurement")
    ap.add_argument("--evaluator", nargs="+", default=["energy-bound", "sim"])
    ap.add_argument("--gravity", nargs="+", default=["earth", "mars"])
    ap.add_argument("--workers", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--seed", type=int, default=SAMPLE_SEED)
    ap.add_argument("--spring-natural-length", default="0.2", help="m or nominal (default 0.2)")
    ap.add_argument("--no-housing-contact", action="store_true", help="housings pass the ground")
    ap.add_argument(
        "--compare-housing", action="store_true",
        help="only the CPU cost of the housing contact: each design with and without, interleaved",
    )  # fmt: skip
    args = ap.parse_args()
    if args.compare_housing:
        compare_housing(grid_sample(GridSpec().designs(), args.sample, args.seed), args)
        return
    designs = GridSpec().designs()
    sample = grid_sample(designs, args.sample, args.seed)
    print(f"{len(sample)} designs drawn from {len(designs)} (seed {args.seed}); "
          f"pool = {args.workers}; spring natural length {args.spring_natural_length}, housing"
          f" contact {'off' if args.no_housing_contact else 'on'}")  # fmt: skip
    print(f"{'evaluator':<13} {'gravity':<7} {'CPU ms/design':>13} {'1 core (1/s)':>13} "
          f"{'pool (1/s)':>11} {'speed-up':>9} {'full grid, pool':>16}")  # fmt: skip
    for ev in args.evaluator:
        for g in args.gravity:
            protocol = JumpProtocol(
                gravity=g, spring_natural_length=args.spring_natural_length,
                housing_contact=not args.no_housing_contact,
            )  # fmt: skip
            tasks = [(i, d, protocol, ev) for i, d in enumerate(sample)]
            cpu = measure_cpu(tasks)
            serial = measure(tasks, 1)
            pool = measure(tasks, args.workers)
            full_min = len(designs) / pool / 60.0
            print(f"{ev:<13} {g:<7} {1e3 * cpu:>13.1f} {serial:>13.2f} {pool:>11.2f} "
                  f"{pool / serial:>9.2f} {full_min:>12.1f} min")  # fmt: skip
    with open("/proc/loadavg") as f:
        print(f"load average at the end: {' '.join(f.read().split()[:3])}")


if __name__ == "__main__":
    main()
