"""The `trajopt` command line: one module per subcommand in this package.

Each subcommand module defines `HELP` (one line), `add_arguments(parser)` and
`run(args) -> int`. Exit status: 0 done, 1 the work failed (a solver that did not converge, a
simulation that diverged or ended before its event), 2 bad input; either failure prints one
line on stderr (`TRAJOPT_TRACEBACK=1` shows the traceback of a failed run).
"""

from __future__ import annotations

import argparse
import importlib
import os
import pkgutil
import sys

EXIT_WORK_FAILED = 1
EXIT_BAD_INPUT = 2


class UsageError(Exception):
    """Bad command-line input: reported as one line, exit status 2."""


class WorkFailed(Exception):
    """The work was attempted and failed: reported as one line, exit status 1."""


def _one_line(exc: BaseException) -> str:
    text = str(exc).strip()
    lines = [ln.strip() for ln in text.splitlines() if ln.strip()]
    return " ".join(lines) if len(lines) <= 3 else lines[0]


class _Parser(argparse.ArgumentParser):
    def error(self, message: str):  # one clear line, not argparse's usage block
        raise UsageError(f"{self.prog}: {message}")


def subcommands() -> dict[str, object]:
    """The subcommand modules by command name (`solve_sequence` -> `solve-sequence`)."""
    found = {}
    for info in pkgutil.iter_modules(__path__):
        if info.name.startswith("_"):
            continue
        module = importlib.import_module(f"{__name__}.{info.name}")
        if hasattr(module, "run") and hasattr(module, "add_arguments"):
            found[info.name.replace("_", "-")] = module
    return dict(sorted(found.items()))


def command_parser(name: str) -> argparse.ArgumentParser:
    """The parser of `trajopt NAME` alone: its help is what `trajopt NAME --help` prints (the
    CLI reference in docs/ is generated from it)."""
    module = subcommands()[name]
    parser = _Parser(prog=f"trajopt {name}", description=module.__doc__)
    module.add_arguments(parser)
    return parser


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="trajopt", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name, module in subcommands().items():
        p = sub.add_parser(name, help=getattr(module, "HELP", ""), description=module.__doc__)
        module.add_arguments(p)
        p.set_defaults(_run=module.run)
    return parser


def main(argv: list[str] | None = None) -> int:
    from trajopt.model.load import RobotDescriptionError

    try:
        args = build_parser().parse_args(argv)
        if not getattr(args, "_run", None):
            raise UsageError("trajopt: a COMMAND is required (trajopt --help lists them)")
        return int(args._run(args) or 0)
    except (UsageError, RobotDescriptionError, ValueError, FileNotFoundError) as exc:
        print(f"error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except (WorkFailed, RuntimeError, ArithmeticError, MemoryError, OSError) as exc:
        if os.environ.get("TRAJOPT_TRACEBACK"):
            raise
        kind = "" if isinstance(exc, WorkFailed) else f"{type(exc).__name__}: "
        print(f"error: {kind}{_one_line(exc) or 'no details'}", file=sys.stderr)
        return EXIT_WORK_FAILED
    except KeyboardInterrupt:
        print("interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
