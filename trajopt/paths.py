"""Output paths: one normalisation and one check for every file a command writes, before any work.

A command that would compute for minutes and then fail to save (a folder that is a file, an
unwritable folder, a wrong suffix, an empty name) is refused at its start with one line naming
the option and the path (`OutputPathError`, a ValueError: exit status 2 in the CLI). A
trajectory `NAME` is saved as `NAME.npz` + `NAME.json`: only a `.npz` / `.json` suffix is
stripped, so dots inside a name (`tl_1.5.npz`) are kept. `exclusive` makes one run the only
writer of an output (a second run on the same `--out` is refused, not silently overwritten).
"""

from __future__ import annotations

import fcntl
import os
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

TRAJECTORY_SUFFIXES = (".npz", ".json")


class OutputPathError(ValueError):
    """An output path that cannot be written (named with its option)."""


class OutputBusyError(OutputPathError):
    """Another run is writing the same output."""


def trajectory_base(path: str | Path) -> Path:
    """`path` without a `.npz` / `.json` suffix (any other dot is part of the name)."""
    p = Path(path)
    return p.with_suffix("") if p.suffix in TRAJECTORY_SUFFIXES else p


def with_suffix_added(base: Path, suffix: str) -> Path:
    """`base` + `suffix`, keeping every dot of `base`'s name (unlike `Path.with_suffix`)."""
    return base.with_name(base.name + suffix)


def trajectory_files(path: str | Path) -> tuple[Path, Path]:
    """(NAME.npz, NAME.json) of a trajectory named `path` (NAME, NAME.npz or NAME.json)."""
    base = trajectory_base(path)
    return with_suffix_added(base, ".npz"), with_suffix_added(base, ".json")


def _nearest_existing(path: Path) -> Path:
    p = path
    while not p.exists() and p != p.parent:
        p = p.parent
    return p


def output_path(text: str | Path, option: str, suffixes: tuple[str, ...] = ()) -> Path:
    """The checked output path `text` of `option` (e.g. '--out').

    Refuses an empty name, a suffix not in `suffixes` (when given), an existing directory,
    a parent that is a file, and a folder or file this process cannot write. Nothing is
    created: the caller writes after its work.
    """
    raw = str(text)
    if not raw.strip():
        raise OutputPathError(f"{option}: empty path (name a file)")
    path = Path(raw).expanduser()
    if suffixes and path.suffix.lower() not in suffixes:
        raise OutputPathError(f"{option} must name a {' or '.join(suffixes)} file, got {raw!r}")
    if path.is_dir():
        raise OutputPathError(f"{option} {raw!r}: is a directory, not a file")
    anchor = _nearest_existing(path.parent if str(path.parent) else Path("."))
    if not anchor.is_dir():
        raise OutputPathError(f"{option} {raw!r}: {anchor} is a file, not a folder")
    if not os.access(anchor, os.W_OK | os.X_OK):
        raise OutputPathError(f"{option} {raw!r}: folder {anchor} is not writable")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{option} {raw!r}: the file exists and is not writable")
    return path


def trajectory_output(text: str | Path, option: str, extra: tuple[str, ...] = ()) -> Path:
    """The checked NAME.npz of a trajectory output (its .json and `extra` suffixes, e.g.
    '.warm.npz', checked too): `output_path` for each file the save writes."""
    raw = str(text)
    if not raw.strip():
        raise OutputPathError(f"{option}: empty path (name a file)")
    npz, side = trajectory_files(raw)
    base = trajectory_base(raw)
    for p in (npz, side, *(with_suffix_added(base, s) for s in extra)):
        output_path(p, option)
    return npz


@contextmanager
def exclusive(path: Path, option: str) -> Iterator[None]:
    """Hold `path`'s lock (`path.lock`, removed afterwards) while the block runs; a second
    holder is refused with OutputBusyError. The lock is the kernel's (flock): a killed run
    leaves no stale lock. Folders created for the lock are removed again if left empty."""
    created = []
    parent = path.parent
    while not parent.exists():
        created.append(parent)
        parent = parent.parent
    for d in reversed(created):
        d.mkdir(exist_ok=True)
    lock = with_suffix_added(path, ".lock")
    fd = -1
    try:
        while True:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT, 0o644)
            try:
                fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                os.close(fd)
                fd = -1
                raise OutputBusyError(
                    f"{option} {path}: another trajopt run is writing it (lock {lock.name}); "
                    f"wait for it or choose another {option}"
                ) from None
            try:  # the previous holder may have removed the file between open and flock
                same = os.stat(lock).st_ino == os.fstat(fd).st_ino
            except FileNotFoundError:
                same = False
            if same:
                break
            os.close(fd)
            fd = -1
        yield
    finally:
        if fd >= 0:
            lock.unlink(missing_ok=True)
            os.close(fd)
        for d in created:
            try:
                d.rmdir()
            except OSError:
                break  # not empty: the run wrote into it
