"""Markdown tables that scripts write into results/ (generated, never edited by hand)."""

from __future__ import annotations

from pathlib import Path


def cell(x) -> str:
    """One table cell: floats to millimetre precision, missing values as '-'."""
    if isinstance(x, float):
        return f"{x:.3f}"
    return "-" if x is None else str(x)


def write_markdown_table(
    path: Path, title: str, script: str, columns: list[str], rows: list[dict], note: str = ""
) -> None:
    """Write `rows` (dicts keyed by `columns`) as a titled table naming the producing script."""
    lines = [f"# {title}", "", f"Produced by `python {script}`. {note}".rstrip(), ""]
    lines += ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    lines += ["| " + " | ".join(cell(r.get(c)) for c in columns) + " |" for r in rows]
    Path(path).write_text("\n".join(lines) + "\n")
