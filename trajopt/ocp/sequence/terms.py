"""Composable costs and constraints: named terms with a weight or bounds and where they apply.

A `Term` is a cost (``weight``: the NLP minimises the sum of weight x value; a negative
weight maximises) or a constraint (``lower`` <= value <= ``upper``, on every row of a vector
value), evaluated on the phase and knot it names. Built-ins are looked up by name in
`BUILTIN_TERMS` (`register_term` adds one; the built-ins are in `motion_terms` and
`effort_terms`); a user term passes `function`, a callable of a
`KnotView` that returns a CasADi expression of the state, controls and forces at a knot. Each
solved term's value is reported in the result.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import casadi as ca
import numpy as np

from trajopt.ocp.sequence.transcription import PhaseVariables, SequenceTranscription


@dataclass(frozen=True)
class Term:
    """A named cost or constraint (see the module docstring)."""

    name: str
    weight: float | None = None
    lower: float | None = None
    upper: float | None = None
    phase: str | None = None  # None: the term's default phase
    knot: int | None = None  # None: the term's default (every knot for user terms)
    params: dict = field(default_factory=dict)
    function: Callable[[KnotView], Any] | None = None
    label: str | None = None  # the key of its value in the result (default: name)

    @property
    def key(self) -> str:
        return self.label or self.name

    def __post_init__(self) -> None:
        is_cost = self.weight is not None
        is_constraint = self.lower is not None or self.upper is not None
        if is_cost == is_constraint:
            raise ValueError(f"term {self.name!r}: give a weight (cost) or bounds (constraint)")
        for key in ("weight", "lower", "upper"):
            value = getattr(self, key)
            if value is not None and not np.isfinite(value):
                raise ValueError(f"term {self.name!r}: {key} must be finite, got {value}")
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ValueError(f"term {self.name!r}: lower {self.lower} > upper {self.upper}")
        if self.function is None and self.name not in BUILTIN_TERMS:
            raise ValueError(
                f"unknown term {self.name!r} (built-ins: {', '.join(sorted(BUILTIN_TERMS))})"
            )

    @property
    def is_cost(self) -> bool:
        return self.weight is not None


@dataclass
class KnotView:
    """What a user term sees at one knot of one phase (forces in N, world axes)."""

    transcription: SequenceTranscription
    phase: PhaseVariables
    knot: int

    @property
    def fns(self):
        return self.transcription.fns

    @property
    def q(self) -> ca.MX:
        return self.phase.q[:, self.knot]

    @property
    def v(self) -> ca.MX:
        return self.phase.v[:, self.knot]

    @property
    def tau(self) -> ca.MX:
        """Torques of the interval that starts at this knot (the last knot: the last interval)."""
        return self.phase.tau[:, min(self.knot, self.phase.knots - 1)]

    def force(self, contact: str) -> ca.MX:
        """World force (N) on `contact` over the interval from this knot (zero if inactive)."""
        f = self.transcription.full_force(self.phase)
        i = self.fns.contact_index[contact]
        return f[3 * i : 3 * i + 3, min(self.knot, self.phase.knots - 1)]

    @property
    def time(self) -> ca.MX:
        return self.phase.knot_times()[self.knot]


BUILTIN_TERMS: dict[str, Callable[[SequenceTranscription, Term], ca.MX]] = {}
DESCRIPTIONS: dict[str, str] = {}


def register_term(name: str, description: str):
    """Decorator: add a built-in term `fn(transcription, term) -> expression`."""

    def add(fn):
        BUILTIN_TERMS[name] = fn
        DESCRIPTIONS[name] = description
        return fn

    return add


def knot_of(tr: SequenceTranscription, term: Term, default_phase: PhaseVariables, knot: int):
    """The phase and knot a term names (its defaults: `default_phase`, `knot`; negative from the end)."""
    ph = tr.phase(term.phase) if term.phase is not None else default_phase
    k = term.knot if term.knot is not None else knot
    return ph, (k if k >= 0 else ph.knots + 1 + k)


def heading(term: Term) -> ca.DM:
    """The unit vector along params heading_deg (default 0: +x), in the ground plane."""
    psi = np.radians(float(term.params.get("heading_deg", 0.0)))
    return ca.DM([np.cos(psi), np.sin(psi), 0.0])


def phases_of(tr: SequenceTranscription, term: Term) -> list[PhaseVariables]:
    """The phase the term names, or every phase."""
    return [tr.phase(term.phase)] if term.phase is not None else tr.phases


def evaluate(tr: SequenceTranscription, term: Term) -> ca.MX:
    """The term's expression (a scalar for costs; any column for constraints)."""
    if term.function is None:
        return BUILTIN_TERMS[term.name](tr, term)
    phases = phases_of(tr, term)
    values = []
    for ph in phases:
        knots = [term.knot] if term.knot is not None else range(ph.knots + 1)
        for k in knots:
            values.append(term.function(KnotView(tr, ph, k if k >= 0 else ph.knots + 1 + k)))
    return ca.vertcat(*values)


def add_terms(tr: SequenceTranscription, terms: list[Term]) -> dict[str, ca.MX]:
    """Add the terms' costs and constraints to the NLP; returns each term's expression (a
    cost's summed over its knots; a constraint's rows, whose smallest value is reported)."""
    exprs, objective = {}, 0
    for term in terms:
        if term.key in exprs:
            raise ValueError(f"two terms are labelled {term.key!r}: give one a label")
        expr = evaluate(tr, term)
        if term.is_cost:
            if expr.numel() != 1:
                expr = ca.sum1(expr)
            objective = objective + term.weight * expr
        exprs[term.key] = expr  # a cost's value is what it adds (over its weight)
        if not term.is_cost:
            if term.lower is not None and term.lower == term.upper:
                # one equality: the pair value >= c, value <= c has no interior, and IPOPT's
                # multipliers of the two grew without bound (the hops stalled at 1e5 there)
                tr.opti.subject_to(ca.vec(expr) == term.lower)
                continue
            if term.lower is not None:
                tr.opti.subject_to(ca.vec(expr) >= term.lower)
            if term.upper is not None:
                tr.opti.subject_to(ca.vec(expr) <= term.upper)
    tr.opti.minimize(objective)
    return exprs


# the built-in terms register themselves on import (they use the names above)
from trajopt.ocp.sequence import effort_terms, motion_terms  # noqa: E402, F401
