"""Run an evaluator over many designs: in process, on a local process pool, or on Dask.

Every backend yields `Outcome`s in completion order; the caller streams them to disk. A task
is `(index, design, protocol, evaluator)` where `evaluator` is a registered name (see
`evaluate.EVALUATORS`) or a picklable top-level function. An evaluator that raises gives a
record with status ``error_<ExceptionName>`` and the message in `Outcome.error`: the sweep
goes on, the design is flagged, never silently dropped or zeroed.
"""

from __future__ import annotations

import multiprocessing as mp
import signal
import time
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

from trajopt.design.evaluate import Evaluator, JumpProtocol, check_record, failed, resolve_evaluator
from trajopt.design.space import Design

Task = tuple[int, Design, JumpProtocol, "str | Evaluator"]


@dataclass(frozen=True)
class Outcome:
    index: int
    record: dict
    wall_time_s: float
    error: str = ""


def evaluate_task(task: Task) -> Outcome:
    """Evaluate one design (runs in a worker); exceptions become flagged records."""
    index, design, protocol, evaluator = task
    fn = resolve_evaluator(evaluator) if isinstance(evaluator, str) else evaluator
    t0 = time.perf_counter()
    try:
        record = check_record(fn(design, protocol))
        error = ""
    except Exception as exc:  # the design is flagged with the reason, the sweep goes on
        name = getattr(exc, "reason", None) or f"error_{type(exc).__name__}"
        record = check_record(failed(str(name)))
        error = f"{type(exc).__name__}: {exc}"
    return Outcome(index, record, time.perf_counter() - t0, error)


def _ignore_sigint() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # the parent handles Ctrl-C


def run_serial(tasks: Sequence[Task]) -> Iterator[Outcome]:
    for task in tasks:
        yield evaluate_task(task)


def run_local_pool(tasks: Sequence[Task], workers: int) -> Iterator[Outcome]:
    """A multiprocessing pool of `workers` processes (fork where available)."""
    methods = mp.get_all_start_methods()
    ctx = mp.get_context("fork" if "fork" in methods else "spawn")
    pool = ctx.Pool(workers, initializer=_ignore_sigint)
    try:
        yield from pool.imap_unordered(evaluate_task, tasks, chunksize=1)
        pool.close()
    finally:
        pool.terminate()
        pool.join()


def run_dask(tasks: Sequence[Task], scheduler: str) -> Iterator[Outcome]:
    """Submit every task to the Dask distributed scheduler at `scheduler` (tcp://host:port)."""
    try:
        from dask.distributed import Client, as_completed
    except ImportError as exc:
        raise RuntimeError(
            "--scheduler needs the optional Dask extra: pip install 'dask[distributed]'"
        ) from exc
    with Client(scheduler, timeout="20s") as client:
        futures = client.map(evaluate_task, list(tasks), pure=False)
        try:
            for future in as_completed(futures):
                yield future.result()
        finally:
            client.cancel(futures)


def run_tasks(
    tasks: Sequence[Task], workers: int = 1, scheduler: str | None = None
) -> Iterator[Outcome]:
    """Dispatch to Dask (`scheduler` given), a local pool (`workers` > 1) or in process."""
    if scheduler:
        return run_dask(tasks, scheduler)
    if workers < 1:
        raise ValueError(f"workers must be >= 1, got {workers}")
    if workers == 1 or len(tasks) <= 1:
        return run_serial(tasks)
    return run_local_pool(tasks, workers)
