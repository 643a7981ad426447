"""Bounded iteration: every iterative search in trajopt has a cap and a clear failure.

`capped(n, failure)` is `range(n)` for a loop that breaks when it converges; running off its
end raises `failure(n)` instead of looping on (a search from a hostile start, e.g. a warm
start scaled by 1e12, then fails in bounded time with its reason). `bounded_step` keeps a
sampled span to at most a given number of samples.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator


class IterationLimitError(RuntimeError):
    """An iterative search that reached its iteration cap without converging."""


def capped(max_iter: int, failure: Callable[[int], Exception] | str) -> Iterator[int]:
    """0, 1, ..., max_iter - 1; then raises `failure(max_iter)` (or IterationLimitError with
    the text `failure`: what did not converge) if the loop did not break out before."""
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be an integer >= 1, got {max_iter}")
    yield from range(int(max_iter))
    if isinstance(failure, str):
        raise IterationLimitError(f"{failure}: no result within {max_iter} iterations")
    raise failure(int(max_iter))


def bounded_step(span: float, step: float, max_samples: int) -> float:
    """`step`, enlarged if needed so that `span` has at most `max_samples` steps."""
    if not (step > 0.0 and max_samples >= 1):
        raise ValueError(f"step must be > 0 and max_samples >= 1, got {step}, {max_samples}")
    return max(step, float(span) / max_samples)
