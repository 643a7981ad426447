"""The grid search: evaluate every design of a `GridSpec`, streaming to a resumable CSV.

`run_grid` skips the designs already in the output file (an interrupted run resumes where it
stopped), evaluates the rest on the chosen backend with a progress bar (designs done, rate,
time left), appends each row as it finishes and, once all are done, rewrites the file in
design order so that repeated runs give identical files (see `store`).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

from tqdm import tqdm

from trajopt.design.evaluate import EVALUATORS, Evaluator, JumpProtocol
from trajopt.design.pool import run_tasks
from trajopt.design.space import GridSpec, design_key
from trajopt.design.store import COLUMNS, GridStore

MASS_MODEL_NOTE = (
    "link masses scale with length from the reference design, hip housing takes the rest:"
    " leg 3.3 kg, biped 7.9 kg for every design"
)


@dataclass
class GridRun:
    """What one call of `run_grid` did."""

    path: Path
    designs: int
    evaluated: int  # in this call
    resumed: int  # found done in the file
    errors: list[str] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    wall_time_s: float = 0.0
    complete: bool = False

    def finish(self, store, designs: list, t0: float) -> GridRun:
        """End a sweep: the file is rewritten in design order only once every design is done."""
        if len(store.done) == len(designs):
            store.finalize(designs)
            self.complete = True
        self.wall_time_s = time.perf_counter() - t0
        return self


def evaluator_name(evaluator: str | Evaluator) -> str:
    if isinstance(evaluator, str):
        if evaluator not in EVALUATORS:
            raise ValueError(f"unknown evaluator {evaluator!r}: use one of {sorted(EVALUATORS)}")
        return evaluator
    return f"{evaluator.__module__}:{evaluator.__qualname__}"


def grid_meta(spec: GridSpec, protocol: JumpProtocol, evaluator: str | Evaluator) -> dict:
    """What identifies a sweep (stored next to the CSV; a resume must match it)."""
    return {
        "grid": spec.as_dict(),
        "protocol": protocol.as_dict(),
        "evaluator": evaluator_name(evaluator),
        "columns": list(COLUMNS),
        "robot": "OLYMPUS biped, vertical rail, hips locked (OlympusParams(base='rail', lock_hips=True))",
        "mass_model": MASS_MODEL_NOTE,
    }


def run_grid(
    spec: GridSpec,
    protocol: JumpProtocol,
    out: str | Path,
    evaluator: str | Evaluator = "sim",
    workers: int = 1,
    scheduler: str | None = None,
    restart: bool = False,
    progress: bool = True,
    max_designs: int | None = None,
    reuse: tuple[str | Path, ...] = (),
) -> GridRun:
    """Evaluate the designs of `spec` not yet in `out`; finalize `out` once all are done.

    `max_designs` stops after that many new designs (benchmarks, tests of resumption);
    `reuse` lists result files of the same study on other grids whose rows are copied in.
    """
    t0 = time.perf_counter()
    designs = spec.designs()
    store = GridStore(out, grid_meta(spec, protocol, evaluator), restart=restart)
    keys = {d.key for d in designs}
    store.check_on_grid(keys)
    for other in reuse:
        store.adopt(other, keys)
    done = store.done
    todo = [(i, d, protocol, evaluator) for i, d in enumerate(designs) if d.key not in done]
    if max_designs is not None:
        todo = todo[:max_designs]
    resumed = sum(d.key in done for d in designs)
    run = GridRun(Path(out), len(designs), 0, resumed)
    bar = tqdm(
        total=len(designs),
        initial=resumed,
        desc=f"grid {protocol.gravity_name}",
        unit="design",
        disable=not progress,
        file=sys.stderr,
        smoothing=0.05,
    )
    try:
        for outcome in run_tasks(todo, workers, scheduler):
            store.append(designs[outcome.index], outcome.record, outcome.wall_time_s)
            run.evaluated += 1
            if outcome.error:
                run.errors.append(f"{design_key(designs[outcome.index])}: {outcome.error}")
                if len(run.errors) <= 5:
                    bar.write(
                        f"design {designs[outcome.index]} failed: {outcome.error}", sys.stderr
                    )
            bar.update(1)
    finally:
        bar.close()
        store.close()
    return run.finish(store, designs, t0)
