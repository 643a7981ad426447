"""Benchmark rows and timing helpers shared by `benchmarks/run.py` and its bench_* modules.

A row compares one thing we built (`ours`) with what a user would use instead (`baseline`),
both measured in the same run: `ours_s` and `baseline_s` are medians of repeated runs (seconds
per call, per state, per simulated second or per design, said by `unit`), `ratio` =
ours_s / baseline_s (below 1: ours is faster). A row whose dependency is missing says why in
`note` with `available` False instead of crashing the table.
"""

from __future__ import annotations

import math
import statistics
import time
from collections.abc import Callable


def row(
    name: str,
    ours: str,
    ours_s: float | None,
    baseline: str,
    baseline_s: float | None,
    unit: str,
    note: str = "",
    **extra,
) -> dict:
    ratio = (
        ours_s / baseline_s
        if ours_s is not None and baseline_s is not None and baseline_s > 0.0
        else None
    )
    out = {
        "name": name,
        "ours": ours,
        "ours_s": ours_s,
        "baseline": baseline,
        "baseline_s": baseline_s,
        "ratio": ratio,
        "unit": unit,
        "available": True,
        "note": note,
    }
    out.update(extra)
    return out


def unavailable(name: str, reason: str, ours: str = "", baseline: str = "") -> dict:
    out = row(name, ours, None, baseline, None, "", note=f"not available: {reason}")
    out["available"] = False
    return out


def median_time(fun: Callable[[], object], repeats: int, number: int = 1) -> float:
    """Median over `repeats` of the mean wall time of `number` calls (seconds per call)."""
    samples = []
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        for _ in range(number):
            fun()
        samples.append((time.perf_counter() - t0) / number)
    return statistics.median(samples)


def calls_for(fun: Callable[[], object], budget_s: float) -> int:
    """How many calls of `fun` fit in about `budget_s` seconds (at least 1)."""
    t0 = time.perf_counter()
    fun()
    once = max(time.perf_counter() - t0, 1e-7)
    return max(1, int(budget_s / once))


def fmt_seconds(x: float | None) -> str:
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "us"), (1e-9, "ns")):
        if abs(x) >= scale:
            return f"{x / scale:.3g} {unit}"
    return f"{x:.3g} s"
