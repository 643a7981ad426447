"""The one trajectory format shared by the simulator, the OCP, the viewer and the plots.

A `Trajectory` is time series (t, q, v, tau, contact forces, anything else as named arrays),
phase labels, events, metrics and metadata. It is saved as `NAME.npz` (arrays) plus
`NAME.json` (everything else, human readable). Files carry `format_version`; loading a newer
major version, or a file missing required arrays, raises with the reason.
"""

from __future__ import annotations

import hashlib
import json
import platform
import sys
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from trajopt.jsonfile import JsonFileError, read_json
from trajopt.paths import trajectory_files

FORMAT_VERSION = "1.0"
REQUIRED_ARRAYS = ("t", "q", "v")


class TrajectoryFormatError(ValueError):
    """A trajectory file that cannot be read, with the reason."""


@dataclass
class Trajectory:
    """Time series of one jump (simulated or planned) with what is known about it.

    `t` has shape (N,), `q` (N, nq), `v` (N, nv); `series` holds further named arrays whose
    first dimension is N (e.g. `tau` (N, nv), `contact_force` (N, n_paws, 3), `body_height_m`).
    `phases` is a list of (name, t_start, t_end); `events` maps names (`liftoff`, `apex`,
    `touchdown`) to times; `metrics` holds scalars such as `apex_body_height_m`.
    """

    t: np.ndarray
    q: np.ndarray
    v: np.ndarray
    series: dict[str, np.ndarray] = field(default_factory=dict)
    phases: list[tuple[str, float, float]] = field(default_factory=list)
    events: dict[str, float] = field(default_factory=dict)
    metrics: dict[str, float] = field(default_factory=dict)
    metadata: dict = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.t = np.asarray(self.t, dtype=float)
        self.q = np.atleast_2d(np.asarray(self.q, dtype=float))
        self.v = np.atleast_2d(np.asarray(self.v, dtype=float))
        n = self.t.shape[0]
        for name, arr in [("q", self.q), ("v", self.v), *self.series.items()]:
            if np.asarray(arr).shape[0] != n:
                raise TrajectoryFormatError(
                    f"series {name!r} has {np.asarray(arr).shape[0]} samples, t has {n}"
                )

    def __len__(self) -> int:
        return int(self.t.shape[0])

    @property
    def duration_s(self) -> float:
        return float(self.t[-1] - self.t[0]) if len(self) else 0.0

    def phase_at(self, time: float) -> str | None:
        for name, start, end in self.phases:
            if start <= time <= end:
                return name
        return None

    def save(self, path: str | Path) -> Path:
        """Write `NAME.npz` and `NAME.json` (`path`: NAME, NAME.npz or NAME.json; other dots
        are part of NAME); returns the npz."""
        npz, side = trajectory_files(path)
        npz.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"t": self.t, "q": self.q, "v": self.v}
        for name, arr in self.series.items():
            if name in arrays:
                raise TrajectoryFormatError(f"series name {name!r} is reserved")
            arrays[f"series/{name}"] = np.asarray(arr)
        tmp = npz.with_name(npz.stem + ".tmp.npz")
        np.savez_compressed(tmp, **arrays)
        tmp.replace(npz)
        meta = {
            "format_version": FORMAT_VERSION,
            "arrays": sorted(arrays),
            "phases": [[n, float(a), float(b)] for n, a, b in self.phases],
            "events": {k: float(x) for k, x in self.events.items()},
            "metrics": _jsonable(self.metrics),
            "metadata": _jsonable(self.metadata),
        }
        tmp_side = side.with_name(side.name + ".tmp")
        tmp_side.write_text(json.dumps(meta, indent=2, sort_keys=True) + "\n")
        tmp_side.replace(side)
        return npz

    @classmethod
    def load(cls, path: str | Path) -> Trajectory:
        """Read NAME.npz + NAME.json, validated (`check_samples`): any defect raises
        TrajectoryFormatError naming the file. Pickled arrays are never loaded."""
        npz, side = trajectory_files(path)
        for f in (npz, side):
            if f.is_dir():
                raise TrajectoryFormatError(f"{f}: is a directory, not a trajectory file")
            if not f.is_file():
                raise TrajectoryFormatError(f"{f}: no such trajectory file")
        try:
            meta = read_json(side)
        except JsonFileError as exc:
            raise TrajectoryFormatError(str(exc)) from None
        version = str(meta.get("format_version", "0"))
        if version.split(".")[0] != FORMAT_VERSION.split(".")[0]:
            raise TrajectoryFormatError(
                f"{side}: format_version {version} cannot be read by this trajopt "
                f"(reads {FORMAT_VERSION.split('.')[0]}.x)"
            )
        for key, kind in (("phases", list), ("events", dict), ("metrics", dict), ("metadata", dict)):
            if not isinstance(meta.get(key, kind()), kind):
                raise TrajectoryFormatError(f"{side}: {key!r} must be a JSON {kind.__name__}")
        with open(npz, "rb") as f:
            if f.read(4) != b"PK\x03\x04":  # numpy would try it as a pickle
                raise TrajectoryFormatError(f"{npz}: not an .npz file (no zip archive)")
        try:
            with np.load(npz, allow_pickle=False) as data:
                missing = [k for k in REQUIRED_ARRAYS if k not in data]
                if missing:
                    raise TrajectoryFormatError(f"{npz}: missing arrays {missing}")
                series = {
                    k[len("series/") :]: data[k] for k in data.files if k.startswith("series/")
                }
                t, q, v = data["t"], data["q"], data["v"]
        except TrajectoryFormatError:
            raise
        except Exception as exc:  # a truncated zip, pickled objects (never loaded): not ours
            why = "it holds pickled objects, never loaded" if "pickle" in str(exc) else exc
            raise TrajectoryFormatError(
                f"{npz}: not a readable trajectory .npz ({type(exc).__name__}: {why})"
            ) from None
        check_samples(t, q, v, str(npz))
        try:
            phases = [(str(n), float(a), float(b)) for n, a, b in meta.get("phases", [])]
            events = {str(k): float(x) for k, x in meta.get("events", {}).items()}
        except (TypeError, ValueError):
            raise TrajectoryFormatError(
                f"{side}: phases must be [name, start, end] and events name: time"
            ) from None
        try:
            return cls(
                t=t,
                q=q,
                v=v,
                series=series,
                phases=phases,
                events=events,
                metrics=dict(meta.get("metrics", {})),
                metadata=dict(meta.get("metadata", {})),
            )
        except TrajectoryFormatError as exc:
            raise TrajectoryFormatError(f"{npz}: {exc}") from None


def check_samples(t: np.ndarray, q: np.ndarray, v: np.ndarray, source: str) -> None:
    """A loaded trajectory's samples are usable: t of shape (N,) with N >= 1, finite and not
    decreasing (equal times at a phase boundary are allowed, to rounding); q (N, nq) and
    v (N, nv) finite. Raises TrajectoryFormatError naming `source` and the first bad sample."""
    t, q, v = np.asarray(t), np.asarray(q), np.asarray(v)
    if t.ndim != 1 or t.size == 0:
        raise TrajectoryFormatError(f"{source}: t must be a non-empty 1-d array, got shape {t.shape}")
    for name, arr in (("t", t), ("q", q), ("v", v)):
        if not np.issubdtype(arr.dtype, np.number):
            raise TrajectoryFormatError(f"{source}: {name} is not numeric (dtype {arr.dtype})")
    for name, arr in (("q", q), ("v", v)):
        if arr.ndim != 2 or arr.shape[0] != t.size:
            raise TrajectoryFormatError(
                f"{source}: {name} must have shape ({t.size}, n), got {arr.shape}"
            )
    for name, arr in (("t", t), ("q", q), ("v", v)):
        bad = ~np.isfinite(arr) if arr.ndim == 1 else ~np.all(np.isfinite(arr), axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            raise TrajectoryFormatError(f"{source}: {name} is not finite at sample {k}")
    tol = 1e-9 * max(1.0, float(np.max(np.abs(t))))
    back = np.flatnonzero(np.diff(t) < -tol)
    if back.size:
        k = int(back[0]) + 1
        raise TrajectoryFormatError(
            f"{source}: time goes backwards at sample {k} (t = {t[k]:.6g} s after {t[k - 1]:.6g} s)"
        )


def provenance(urdf_text: str | None = None, **extra) -> dict:
    """Metadata every saved result carries: versions, command line, robot hash."""
    import casadi
    import pinocchio

    from trajopt import __version__

    meta = {
        "trajopt_version": __version__,
        "pinocchio_version": pinocchio.__version__,
        "casadi_version": casadi.__version__,
        "python_version": platform.python_version(),
        "command_line": " ".join(sys.argv),
    }
    if urdf_text is not None:
        meta["robot_sha256"] = hashlib.sha256(urdf_text.encode()).hexdigest()
    meta.update(extra)
    return meta


def _jsonable(obj):
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, (np.floating, np.integer, np.bool_)):
        return obj.item()
    if isinstance(obj, Path):
        return str(obj)
    return obj
