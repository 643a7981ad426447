"""Reading a JSON file that trajopt wrote (or a user edited): every defect named with the file."""

from __future__ import annotations

import json
from pathlib import Path


class JsonFileError(ValueError):
    """A JSON file that cannot be read, with the file and the reason."""


def read_json(path: str | Path, kind: type = dict):
    """The JSON value in `path`, which must be a `kind` (default: an object).

    Raises JsonFileError naming the file for a missing file, a directory, bytes that are
    not UTF-8, malformed JSON (with its line and column) and a value of another type.
    """
    path = Path(path)
    if path.is_dir():
        raise JsonFileError(f"{path}: is a directory, not a JSON file")
    if not path.is_file():
        raise JsonFileError(f"{path}: no such file")
    try:
        value = json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise JsonFileError(f"{path}: not UTF-8 text, not a JSON file") from None
    except json.JSONDecodeError as exc:
        raise JsonFileError(
            f"{path}: not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})"
        ) from None
    if not isinstance(value, kind):
        names = {dict: "object", list: "array"}
        raise JsonFileError(
            f"{path}: must hold a JSON {names.get(kind, kind.__name__)}, "
            f"got {type(value).__name__}"
        )
    return value
