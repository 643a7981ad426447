"""CasADi functions as compiled C: code generation, gcc, and a cache keyed by the source hash.

Shared by the compiled NLP backends (:mod:`trajopt.crosscheck.backends`) and the compiled
simulator right-hand side (:mod:`trajopt.sim.compiled`). The cache directory is
``$TRAJOPT_CACHE/casadi`` (default ``~/.cache/trajopt/casadi``); a library is named after the
hash of its generated source and compiler flags, so a changed model or law compiles anew and
an unchanged one loads in milliseconds.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import time
from collections.abc import Callable, Sequence
from pathlib import Path

CACHE_DIR = Path(os.environ.get("TRAJOPT_CACHE", Path.home() / ".cache" / "trajopt")) / "casadi"
COMPILE_FLAGS = ("-O1",)  # -O2 compiles the expanded NLP much longer for little faster code


class NotCompiled(RuntimeError):
    """The compiled code is not in the cache and compiling was not allowed."""


def require_gcc(needed_by: str = "the compiled backend") -> None:
    """Raise RuntimeError naming `needed_by` when gcc is not on the PATH."""
    if shutil.which("gcc") is None:
        raise RuntimeError(f"{needed_by} needs gcc on the PATH")


def library_path(name: str, digest: str) -> Path:
    """Where the cache keeps the library `name` of a given key."""
    return CACHE_DIR / f"{name}_{digest[:16]}.so"


def compile_c(
    source: Path,
    name: str,
    allow_compile: bool = True,
    flags: Sequence[str] = COMPILE_FLAGS,
    needed_by: str = "the compiled backend",
    digest: str | None = None,
) -> tuple[Path, float]:
    """Shared library of a generated C file, cached by the hash of the source and the flags
    (or by `digest`, a key the caller derived from everything the source depends on).

    Returns (library path, compile seconds: 0 on a cache hit). Raises NotCompiled on a miss
    when `allow_compile` is False, and RuntimeError naming `needed_by` when gcc is missing.
    """
    require_gcc(needed_by)
    if digest is None:
        digest = hashlib.sha256(source.read_bytes() + " ".join(flags).encode()).hexdigest()
    lib = library_path(name, digest)
    if lib.exists():
        return lib, 0.0
    if not allow_compile:
        raise NotCompiled(f"{lib.name} is not compiled yet (cache {CACHE_DIR})")
    t0 = time.perf_counter()
    partial = CACHE_DIR / f"{lib.name}.{os.getpid()}.tmp"
    cmd = ["gcc", *flags, "-fPIC", "-shared", str(source), "-o", str(partial), "-lm"]
    subprocess.run(cmd, check=True, capture_output=True)
    os.replace(partial, lib)
    return lib, time.perf_counter() - t0


def generate(writer: Callable[[str], object], name: str) -> Path:
    """Run `writer(filename)` in a private directory of the cache (CasADi writes into the
    working directory and names the file inside the code: the name must not vary)."""
    work = CACHE_DIR / f"gen-{os.getpid()}"
    work.mkdir(parents=True, exist_ok=True)
    cwd = os.getcwd()
    try:
        os.chdir(work)
        writer(f"{name}.c")
    finally:
        os.chdir(cwd)
    return work / f"{name}.c"


def compiled_function(function, needed_by: str = "a compiled function", digest: str | None = None):
    """`function` (a CasADi Function) as compiled C loaded back with `casadi.external`: the
    same inputs, outputs and values, evaluated at native speed. Compiled once per generated
    source, or per `digest` when the caller has a key for it (cached); raises RuntimeError
    when gcc is missing."""
    import casadi as ca

    name = function.name()
    source = generate(lambda filename: function.generate(filename, {"with_header": False}), name)
    try:
        lib, _ = compile_c(source, name, needed_by=needed_by, digest=digest)
    finally:
        shutil.rmtree(source.parent, ignore_errors=True)
    return ca.external(name, str(lib))


def cached_function(name: str, digest: str):
    """The compiled function `name` cached under `digest` (see `compiled_function`), or None."""
    import casadi as ca

    lib = library_path(name, digest)
    return ca.external(name, str(lib)) if lib.exists() else None
