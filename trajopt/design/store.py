"""Streaming, resumable result files of a design sweep.

Three files per sweep, for `results/grid_earth.csv`:

* ``grid_earth.csv``: one row per design (`COLUMNS`), appended and flushed as each design
  finishes; when the sweep completes it is rewritten (atomically) in design order, so two
  runs of the same grid give byte-identical files whatever the completion order.
* ``grid_earth.wall_time.csv``: the design key and its evaluation wall time, kept apart
  because wall times differ between runs (the main file's identity must not depend on them).
* ``grid_earth.meta.json``: the grid, protocol and evaluator (and, under `code`, every code
  version that wrote rows: package, libraries, git commit); a resume with different ones is
  refused (it would mix two studies in one table).

Resuming reads the existing rows, drops a truncated last line (a run killed mid-write) by
truncating the file there, and skips the designs already done.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

from trajopt.design.evaluate import EXTRAS, FLAGS, METRICS
from trajopt.design.space import KEY_COLUMNS, Design, design_key
from trajopt.jsonfile import read_json

COLUMNS = (*KEY_COLUMNS, *METRICS, "jump_height_m", *FLAGS, *EXTRAS, "status")
WALL_COLUMNS = (*KEY_COLUMNS, "wall_time_s")
N_KEY = len(KEY_COLUMNS)


class StoreError(ValueError):
    """A result file that does not belong to this sweep or is corrupt (named, with the line)."""


def _num(x: float) -> str:
    return "" if not math.isfinite(x) else f"{x:.6f}"


def format_row(design: Design, record: dict) -> str:
    """One CSV line (with newline) of a checked record (see `evaluate.check_record`)."""
    fields = [
        *design_key(design),
        *(_num(record[m]) for m in METRICS),
        _num(record["jump_height_m"]),
        *("1" if record[f] else "0" for f in FLAGS),
        *(_num(record[e]) for e in EXTRAS),
        record["status"],
    ]
    return ",".join(fields) + "\n"


def _read_valid(path: Path, header: tuple[str, ...]) -> tuple[list[list[str]], int]:
    """Rows of `path` and the byte length of its valid part (a truncated last line dropped)."""
    data = path.read_bytes()
    lines = data.split(b"\n")
    # The piece after the last newline is a line cut by a kill (or empty): drop it.
    complete, valid_len = lines[:-1], len(data) - len(lines[-1])
    if not complete:
        return [], 0
    got = tuple(complete[0].decode().split(","))
    if got != header:
        raise StoreError(f"{path}: header {','.join(got)!r} is not {','.join(header)!r}")
    rows = []
    for i, raw in enumerate(complete[1:], start=2):
        fields = raw.decode().split(",")
        if len(fields) != len(header):
            if i == len(complete):  # a short last row: dropped like a cut one
                valid_len -= len(raw) + 1
                break
            raise StoreError(f"{path}: line {i} has {len(fields)} fields, expected {len(header)}")
        rows.append(fields)
    return rows, valid_len


class _Stream:
    """An append-only CSV with a header written once; resumable."""

    def __init__(self, path: Path, header: tuple[str, ...]):
        self.path, self.header = path, header
        self.rows: dict[tuple[str, ...], list[str]] = {}
        self.lines: dict[tuple[str, ...], int] = {}  # the file's line of each row read
        if path.exists() and path.stat().st_size > 0:
            rows, valid_len = _read_valid(path, header)
            with open(path, "r+b") as f:
                f.truncate(valid_len)
            for line, r in enumerate(rows, start=2):
                self.rows[tuple(r[:N_KEY])] = r
                self.lines.setdefault(tuple(r[:N_KEY]), line)
            if valid_len == 0:
                path.write_text(",".join(header) + "\n")
        else:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(",".join(header) + "\n")
        self.file = open(path, "a", encoding="utf-8")  # noqa: SIM115 (closed by close())

    def append(self, line: str) -> None:
        self.file.write(line)
        self.file.flush()
        self.rows[tuple(line.rstrip("\n").split(",")[:N_KEY])] = line.rstrip("\n").split(",")

    def close(self) -> None:
        if not self.file.closed:
            self.file.close()

    def rewrite_in_order(self, keys: list[tuple[str, ...]]) -> None:
        """Rewrite atomically with the rows of `keys` in that order (others are dropped)."""
        self.close()
        tmp = self.path.with_name(self.path.name + ".tmp")
        with open(tmp, "w", encoding="utf-8") as f:
            f.write(",".join(self.header) + "\n")
            for k in keys:
                if k in self.rows:
                    f.write(",".join(self.rows[k]) + "\n")
        os.replace(tmp, self.path)


def code_version() -> dict:
    """The code that computes rows: package and library versions, and the git commit (with
    a `+dirty` mark for uncommitted changes) when run from a checkout."""
    import subprocess

    import casadi
    import pinocchio

    from trajopt import __version__

    root = Path(__file__).resolve().parents[2]
    commit = None
    try:
        head = subprocess.run(
            ["git", "-C", str(root), "rev-parse", "HEAD"], capture_output=True, text=True, timeout=5
        )
        dirty = subprocess.run(
            ["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "trajopt"],
            capture_output=True, text=True, timeout=5,
        )  # fmt: skip
        if head.returncode == 0:
            commit = head.stdout.strip() + ("+dirty" if dirty.stdout.strip() else "")
    except (OSError, subprocess.SubprocessError):
        pass
    return {
        "trajopt": __version__,
        "git_commit": commit,
        "pinocchio": pinocchio.__version__,
        "casadi": casadi.__version__,
    }


def _differences(a: dict, b: dict) -> list[str]:
    """Keys whose values differ between two sweeps' metadata (code versions excepted)."""
    return sorted(k for k in set(a) | set(b) if k != "code" and a.get(k) != b.get(k))


def sidecar(path: Path, suffix: str) -> Path:
    return path.with_name(path.stem + suffix)


class GridStore:
    """The result files of one sweep (see the module doc)."""

    def __init__(self, path: str | Path, meta: dict, restart: bool = False):
        self.path = Path(path)
        self.meta_path = sidecar(self.path, ".meta.json")
        self.wall_path = sidecar(self.path, ".wall_time.csv")
        if restart:
            for p in (self.path, self.meta_path, self.wall_path):
                p.unlink(missing_ok=True)
        meta = {**meta, "code": [code_version()]}
        if self.meta_path.exists():
            old = read_json(self.meta_path)
            diff = _differences(old, meta)
            if diff:
                raise StoreError(
                    f"{self.path} holds another sweep (differs in {', '.join(diff)}):"
                    " pass --restart to overwrite it or choose another --out"
                )
            # a resume by other code is allowed and recorded: every version that wrote rows
            versions = old.get("code", [])
            meta["code"] = versions + [v for v in meta["code"] if v not in versions]
        elif self.path.exists() and self.path.stat().st_size > 0:
            raise StoreError(
                f"{self.path} exists without {self.meta_path.name}: pass --restart to overwrite it"
            )
        self.path.parent.mkdir(parents=True, exist_ok=True)
        # a resume records its code version only once it is accepted (`check_on_grid`) or
        # writes a row: a refused run leaves the files as they were
        self._pending_meta = meta if self.meta_path.exists() else None
        if self._pending_meta is None:
            self._write_meta(meta)
        self.main = _Stream(self.path, COLUMNS)
        self.wall = _Stream(self.wall_path, WALL_COLUMNS)

    def _write_meta(self, meta: dict | None = None) -> None:
        meta = meta if meta is not None else self._pending_meta
        if meta is not None:
            self.meta_path.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
            self._pending_meta = None

    @property
    def done(self) -> set[tuple[str, ...]]:
        return set(self.main.rows)

    def check_on_grid(self, keys: set[tuple[str, ...]]) -> None:
        """Raise StoreError naming the first row of the file that is no design of `keys`
        (an edited or foreign line: it would keep the sweep from ever completing)."""
        foreign = [k for k in self.main.rows if k not in keys]
        if foreign:
            self.close()
            line = self.main.lines.get(foreign[0], "?")
            raise StoreError(
                f"{self.path}: line {line} ({','.join(foreign[0])}) is not a design of this grid"
                f" ({len(foreign)} such rows): remove it or pass --restart"
            )
        self._write_meta()

    def append(self, design: Design, record: dict, wall_time_s: float) -> None:
        self._write_meta()
        self.main.append(format_row(design, record))
        self.wall.append(",".join((*design_key(design), f"{wall_time_s:.4f}")) + "\n")

    def adopt(self, other: str | Path, keys: set[tuple[str, ...]]) -> int:
        """Copy the rows of `keys` not done here from another sweep's file of the same study.

        The other sweep must share protocol, evaluator, columns, robot and mass model (its
        grid may differ: a coarse grid's rows seed a finer one). Returns the rows copied.
        """
        other = Path(other)
        meta_other = read_json(sidecar(other, ".meta.json"))
        meta_here = read_json(self.meta_path)
        diff = [k for k in _differences(meta_here, meta_other) if k != "grid"]
        if diff:
            raise StoreError(f"cannot reuse {other}: another study (differs in {', '.join(diff)})")
        rows, _ = _read_valid(other, COLUMNS)
        wall_path = sidecar(other, ".wall_time.csv")
        walls = {}
        if wall_path.exists():
            walls = {tuple(r[:N_KEY]): r[-1] for r in _read_valid(wall_path, WALL_COLUMNS)[0]}
        copied = 0
        for r in rows:
            key = tuple(r[:N_KEY])
            if key in keys and key not in self.main.rows:
                self.main.append(",".join(r) + "\n")
                self.wall.append(",".join((*key, walls.get(key, ""))) + "\n")
                copied += 1
        return copied

    def finalize(self, designs: list[Design]) -> None:
        """Rewrite both files in design order (called once every design is done)."""
        self._write_meta()
        keys = [design_key(d) for d in designs]
        self.main.rewrite_in_order(keys)
        self.wall.rewrite_in_order(keys)

    def close(self) -> None:
        self.main.close()
        self.wall.close()

    def rows(self) -> list[dict]:
        """Rows as dicts of text fields, in file order."""
        return [dict(zip(COLUMNS, r, strict=True)) for r in self.main.rows.values()]


def read_grid_csv(path: str | Path) -> list[dict]:
    """Rows of a result file as dicts: numbers as floats (NaN where empty), flags as bools."""
    rows, _ = _read_valid(Path(path), COLUMNS)
    out = []
    for line, r in enumerate(rows, start=2):
        d: dict = dict(zip(COLUMNS, r, strict=True))
        for c in COLUMNS[1:N_KEY] + (*METRICS, "jump_height_m", *EXTRAS):
            try:
                d[c] = float(d[c]) if d[c] != "" else math.nan
            except ValueError:
                raise StoreError(f"{path}: line {line}: {c} {d[c]!r} is not a number") from None
        for f in FLAGS:
            d[f] = d[f] == "1"
        out.append(d)
    return out


def read_wall_times(path: str | Path) -> dict[tuple[str, ...], float]:
    rows, _ = _read_valid(Path(path), WALL_COLUMNS)
    return {tuple(r[:N_KEY]): float(r[-1]) if r[-1] else math.nan for r in rows}
