"""The package's docstrings and comments say what and why, not what one run measured.

Commit hashes, hand-typed timings and iteration counts drift as the code changes: they belong
in the generated results (results/, written by the studies in problems/ and benchmarks/), which a
docstring may name. This test reads every module of `trajopt` (module, class and function
docstrings through `ast`, comments through `tokenize`) and names file:line of each offence.

The rules look for a number in a sentence that reports a measurement, so that parameters stay
legal: "a 2 ms control period", "squat over 1.3 s", "Dask would wait 20 s", `timeout_s`.
"""

from __future__ import annotations

import ast
import io
import re
import tokenize
from dataclasses import dataclass
from pathlib import Path

import pytest

PACKAGE = Path(__file__).resolve().parents[1] / "trajopt"

# Sentences (whitespace collapsed) that match a rule but state a parameter or a behaviour, not
# a measurement: sentence -> why. Empty: every sentence of the package passes the rules.
ALLOWED: dict[str, str] = {}

# A git hash: 7-40 hex digits with at least one digit and one letter a-f ...
_HEX = r"(?=[0-9a-f]*[0-9])(?=[0-9a-f]*[a-f])[0-9a-f]{7,40}"
# ... after a word that points at a revision, or anywhere in a sentence that says "commit".
HASH_AFTER_WORD = re.compile(
    rf"\b(?:at|commit|commits|since|from|before|after|until|rev|revision|sha|in|of|on)\s+\(?({_HEX})\b",
    re.IGNORECASE,
)
HASH_ANYWHERE = re.compile(rf"\b({_HEX})\b")
COMMIT_WORD = re.compile(r"\bcommit(?:s|ted)?\b", re.IGNORECASE)

# A number (a range "2.6-5.0", "~0.3") with a time unit; a bound ("< 1 s", "<= 2.2 ms") is a
# target or a parameter, not a measurement.
_NUM = r"~?\d+(?:\.\d+)?(?:\s*(?:-|\.\.|to)\s*\d+(?:\.\d+)?)?"
TIME = re.compile(rf"(?<![\w.<>=])(?<![<>=] )({_NUM})\s*(s|ms|us|µs|min|sec|secs|seconds|minutes)\b")
# Words that report what a run measured (a solve, a benchmark, a compile), looked for within
# NEAR characters of the time: a parameter in a long sentence about solves stays legal.
MEASURED = re.compile(
    r"\b(?:took|takes|taking|take|measured|iterations?|solves?|solved|faster|slower|"
    r"wall|elapsed|per\s+call|per\s+iteration|an\s+iteration|IPOPT|MUMPS|"
    r"factori[sz]e|compilation|to\s+compile|CPU)\b",
    re.IGNORECASE,
)
NEAR = 45
# "in 0.6 s", "0.3 s each", "33 ms an iteration": a result's duration, whatever the verb.
_UNIT = r"(?:s|ms|us|µs|min|sec|secs|seconds|minutes)"
IN_TIME = re.compile(rf"\bin\s+{_NUM}\s*{_UNIT}\b|{_NUM}\s*{_UNIT}\s+(?:each|per|an|a)\s+(?!control)")
# An iteration count reported as a result: "258 iterations", "in 83-138 iterations".
# A cap ("at most 3000 iterations") is a parameter.
ITERATIONS = re.compile(
    rf"(?<!at most )(?<!up to )(?<![\w.<>=])({_NUM}(?:\s*\+\s*\d+)*)\s+iterations\b",
    re.IGNORECASE,
)


@dataclass(frozen=True)
class Text:
    path: Path
    line: int  # first line of the text in the file
    text: str


def texts(path: Path) -> list[Text]:
    """The docstrings (module, classes, functions) and comment blocks of one module."""
    src = path.read_text(encoding="utf-8")
    out = []
    for node in ast.walk(ast.parse(src, filename=str(path))):
        if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef | ast.AsyncFunctionDef):
            doc = node.body[0] if node.body else None
            if (
                isinstance(doc, ast.Expr)
                and isinstance(doc.value, ast.Constant)
                and isinstance(doc.value.value, str)
            ):
                out.append(Text(path, doc.value.lineno, doc.value.value))
    block: list[tokenize.TokenInfo] = []
    for tok in tokenize.generate_tokens(io.StringIO(src).readline):
        if tok.type == tokenize.COMMENT:
            if block and tok.start[0] != block[-1].start[0] + 1:
                out.append(_comment(path, block))
                block = []
            block.append(tok)
    if block:
        out.append(_comment(path, block))
    return out


def _comment(path: Path, block: list[tokenize.TokenInfo]) -> Text:
    """Consecutive comment lines as one text (a sentence may span them)."""
    return Text(path, block[0].start[0], "\n".join(t.string.lstrip("#").strip() for t in block))


def sentences(text: str) -> list[tuple[int, str]]:
    """(start, sentence): split at '.' or ';' followed by a space, and at blank lines."""
    out, start = [], 0
    for m in re.finditer(r"[.;](?=\s)|\n\s*\n", text):
        out.append((start, text[start : m.end()]))
        start = m.end()
    out.append((start, text[start:]))
    return [(i, s) for i, s in out if s.strip()]


def rule_hits(s: str) -> list[tuple[int, str]]:
    """(position in `s`, rule and what matched) for each rule the sentence `s` breaks."""
    hits = []
    commit = COMMIT_WORD.search(s)
    for m in HASH_AFTER_WORD.finditer(s) if not commit else HASH_ANYWHERE.finditer(s):
        hits.append((m.start(1), f"commit hash {m.group(1)}"))
    reported = [m.span() for m in IN_TIME.finditer(s)]
    times = [
        m
        for m in TIME.finditer(s)
        if MEASURED.search(s[max(0, m.start() - NEAR) : m.end() + NEAR])
        or any(a < m.end() and m.start() < b for a, b in reported)
    ]
    if times:
        hits.append((times[0].start(), "timing " + ", ".join(m.group(0) for m in times)))
    counts = list(ITERATIONS.finditer(s))
    if counts:
        hits.append((counts[0].start(), "iteration count " + ", ".join(m.group(1) for m in counts)))
    return hits


def offences(t: Text) -> list[str]:
    """'file:line: rule: sentence' for each rule a sentence of `t` breaks (the line of its
    first match)."""
    found = []
    for start, s in sentences(t.text):
        flat = " ".join(s.split())
        if flat in ALLOWED:
            continue
        for pos, rule in rule_hits(s):
            line = t.line + t.text.count("\n", 0, start + pos)
            found.append(f"{t.path.relative_to(PACKAGE.parent)}:{line}: {rule}: {flat}")
    return found


def package_offences(root: Path = PACKAGE) -> list[str]:
    found = []
    for path in sorted(root.rglob("*.py")):
        for t in texts(path):
            found += offences(t)
    return found


def test_no_commit_hashes_timings_or_iteration_counts_in_docstrings_and_comments() -> None:
    found = package_offences()
    assert not found, f"{len(found)} measurement(s) typed by hand:\n" + "\n".join(found)


@pytest.mark.parametrize(
    "sentence",
    [
        "measured at 4b7b41c: rigid Earth 0.76 s, Mars 0.63 s.",
        "(2.6-5.0 s; at 19de71b, with IPOPT's monotone barrier, 139-363), where",
        "took 258 iterations (12.4 s) to an optimum 0.25 % shorter.",
        "Mars 3.979 m in 188 iterations, 3.0 s);",
        "1.6883 / 3.9978 m in 0.5-0.6 s for both solves.",
        "kept reallocating its memory (332 iterations at ~0.3 s each),",
        "MUMPS's AMF ordering (METIS factorise in ~49 ms, AMF ~30 ms).",
        "the commit 0a1b2c3d4e fixed it.",
    ],
)
def test_the_rules_catch_measurements(sentence: str) -> None:
    assert offences(Text(PACKAGE / "x.py", 1, sentence)), sentence


@pytest.mark.parametrize(
    "sentence",
    [
        "torque held constant over each 2 ms control period (zero-order hold).",
        "PID to nominal 17.5 deg, squat over 1.3 s, hold 0.5 s, saturated jump.",
        "sweep writes anything; Dask itself would wait 20 s and raise OSError).",
        "`progress` is called as progress(t, duration_s) every simulated 0.1 s.",
        "a solve gives up after `timeout_s` and says so.",
        "the robot_sha256 hash e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855.",
        "its steps of 12.5 ms over a 1 s lean resolve the paw (see problems/lean_study.py).",
        "the OCP takes the longest lean it may (`forward_jump(lean_max_s)`, 1 s by default).",
        "``slow_squat``: the squat over 2.6 s instead of 1.3 s (the hold 0.5 s), the timing candidate;",
        "rail vertical jump < 1 s, planar forward jump < 5 s (a two-solve continuation).",
        "a search stops after at most 3000 iterations and says so.",
    ],
)
def test_the_rules_pass_parameters(sentence: str) -> None:
    assert not offences(Text(PACKAGE / "x.py", 1, sentence)), sentence
