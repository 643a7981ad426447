"""The documentation's commands, links and files exist and parse: a newcomer who copies a line
from the README or docs/ gets the command it shows, not an unknown option."""

from __future__ import annotations

import re
import shlex
from pathlib import Path

import pytest

from trajopt.cli import build_parser, command_parser, subcommands

ROOT = Path(__file__).resolve().parents[1]
PAGES = [ROOT / "README.md", *sorted((ROOT / "docs").glob("*.md"))]
HAND_WRITTEN = [p for p in PAGES if p.name not in ("cli.md", "studies.md")]


def _usable(lines: list[str]) -> list[str]:
    lines = [ln.removeprefix(".venv/bin/") for ln in lines]
    return [ln for ln in lines if ln.startswith("trajopt ") and "..." not in ln and "[" not in ln
            and "COMMAND" not in ln]


def shown_commands(page: Path) -> list[str]:
    """Whole `trajopt ...` command lines of the page's bash blocks, comments dropped."""
    lines = []
    for block in re.findall(r"```(?:bash|console)\n(.*?)```", page.read_text(), re.S):
        lines += [ln.split(" #")[0].strip() for ln in block.splitlines()]
    return _usable(lines)


def mentioned_commands(page: Path) -> list[str]:
    """`trajopt COMMAND --option ...` in the prose: a command and options it must know."""
    return _usable(re.findall(r"`(trajopt [^`]+)`", page.read_text()))


COMMANDS = sorted({(p.name, c) for p in HAND_WRITTEN for c in shown_commands(p)})
MENTIONS = sorted({(p.name, c) for p in HAND_WRITTEN for c in mentioned_commands(p)})


def test_the_docs_show_commands() -> None:
    assert len(COMMANDS) >= 5 and len(MENTIONS) >= 15


@pytest.mark.parametrize(("page", "command"), COMMANDS)
def test_each_shown_command_parses(page: str, command: str) -> None:
    args = shlex.split(command)[1:]
    if args[-1] in ("--help", "-h"):
        return
    parsed = build_parser().parse_args(args)  # raises UsageError naming a bad option
    assert parsed.command == args[0]


@pytest.mark.parametrize(("page", "mention"), MENTIONS)
def test_each_mentioned_option_exists(page: str, mention: str) -> None:
    words = shlex.split(mention)[1:]
    sub = subcommands()
    assert words[0] in sub, f"no command {words[0]!r}"
    options = set(re.findall(r"(--[a-z][\w-]*)", command_parser(words[0]).format_help()))
    unknown = [w for w in words if w.startswith("--") and w.split("=")[0] not in options]
    assert not unknown, f"trajopt {words[0]} has no {unknown}"


@pytest.mark.parametrize("page", PAGES, ids=lambda p: p.name)
def test_local_links_and_named_files_exist(page: Path) -> None:
    text = page.read_text()
    missing = []
    for target in re.findall(r"\]\(([^)#:]+)(?:#[^)]*)?\)", text):
        if not (page.parent / target).exists():
            missing.append(target)
    for name in re.findall(r"`((?:examples|problems|benchmarks|docs)/[\w./-]+\.(?:py|ipynb|md|yaml|urdf))`", text):
        if not (ROOT / name).exists():
            missing.append(name)
    assert not missing, f"{page.name} names missing files: {missing}"
