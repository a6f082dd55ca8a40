"""Every ``pine <stage> ...`` command in the fenced code blocks of README.md and of every docs/*.md page still
works: the CLI composes its config and checks it against the schemas (``pine.cli.refusal``, what ``pine`` runs
before any stage work) without running the stage.

Rules for reading a page's fenced code blocks:

- a line whose first command word (after a ``|``, if any) is ``pine`` is a command; a trailing ``\\`` joins the
  next line; ``# ...`` is a comment (shell rules, :func:`shlex.split`);
- ``$ pine ...`` is a transcript of a refused command: it must be refused with exactly the page's next line;
- a command with a placeholder the reader fills in (``<run id>``, ``<run dir>``, a trailing ``...``) is
  skipped, since it names no real value; every other command must be accepted;
- a command that needs an optional extra (``hydra/launcher=ray``: ``pip install -e ".[ray]"``) is skipped with
  the reason when the extra's Hydra plugin is not installed, and checked when it is;
- examples use the stage names, not the old aliases (``pine simulation`` is ``pine simulation-study``).

The README itself stays short (at most 300 lines) and every docs page it links to exists.
"""

from __future__ import annotations

import importlib.util
import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from pine.cli import refusal
from pine.config.stages import STAGES

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
PAGES = [README, *sorted((ROOT / "docs").glob("*.md"))]
README_MAX_LINES = 300
PLACEHOLDER = re.compile(r"<[^<>]+>|\.\.\.")
COMMAND = re.compile(
    r"^(\$ )?([^#]*\|\s*)?pine\s"
)  # pine first, after a prompt or a pipe; prose lines are not
# hydra/launcher=<name> -> the plugin module an optional extra installs (joblib is a core dependency)
OPTIONAL_LAUNCHERS = {
    "ray": ("hydra_plugins.hydra_ray_launcher", '.venv/bin/pip install -e ".[ray]"'),
    "submitit_slurm": ("hydra_plugins.hydra_submitit_launcher", '.venv/bin/pip install -e ".[slurm]"'),
}


@dataclass(frozen=True)
class Command:
    page: str  # path relative to the project root: README.md, docs/ekf.md
    line: int  # line number (1-based) where the command starts
    argv: tuple[str, ...]  # after "pine"
    refused_with: str | None  # a transcript's expected line; None: the command must be accepted
    placeholder: bool

    @property
    def where(self) -> str:
        return f"{self.page}:{self.line}"


def page_commands(path: Path) -> list[Command]:
    lines = path.read_text().splitlines()
    page = path.relative_to(ROOT).as_posix()
    out, in_block, i = [], False, 0
    while i < len(lines):
        start, text = i, lines[i]
        if text.lstrip().startswith("```"):
            in_block = not in_block
        elif in_block and COMMAND.match(text):
            while text.rstrip().endswith("\\") and i + 1 < len(lines):
                i += 1
                text = text.rstrip()[:-1] + " " + lines[i].strip()
            transcript = text.startswith("$ ")
            tokens = shlex.split(text[2:] if transcript else text, comments=True)
            if "|" in tokens:
                tokens = tokens[len(tokens) - tokens[::-1].index("|") :]
            if (
                len(tokens) > 1 and tokens[0] == "pine" and not tokens[1].endswith(":")
            ):  # "pine x: ..." is output
                out.append(
                    Command(
                        page,
                        start + 1,
                        tuple(tokens[1:]),
                        lines[i + 1] if transcript else None,
                        bool(PLACEHOLDER.search(" ".join(tokens))),
                    )
                )
        i += 1
    return out


def missing_extra(argv: tuple[str, ...]) -> str | None:
    """Why a command cannot be checked here: the optional launcher it names is not installed (None: it can)."""
    for arg in argv:
        name = arg.removeprefix("hydra/launcher=") if arg.startswith("hydra/launcher=") else None
        if name in OPTIONAL_LAUNCHERS:
            module, install = OPTIONAL_LAUNCHERS[name]
            try:
                found = importlib.util.find_spec(module) is not None
            except ModuleNotFoundError:  # not even the hydra_plugins namespace
                found = False
            if not found:
                return (
                    f"hydra/launcher={name} needs the optional extra ({install}): {module} is not installed"
                )
    return None


COMMANDS = [c for page in PAGES for c in page_commands(page)]
CHECKED = [c for c in COMMANDS if not c.placeholder]


def test_the_pages_have_commands_of_every_stage():
    """The extraction finds the examples of README.md and docs/ (a broken parser would silently check nothing)."""
    assert len(CHECKED) >= 35, len(CHECKED)
    assert {s.name for s in STAGES} <= {c.argv[0] for c in CHECKED}
    assert sum(c.refused_with is not None for c in COMMANDS) >= 3
    assert len(COMMANDS) - len(CHECKED) <= 4, [c.where for c in COMMANDS if c.placeholder]
    assert {c.page for c in CHECKED} >= {"README.md"}, "the README shows no pine command"


@pytest.mark.parametrize("cmd", CHECKED, ids=lambda c: c.where)
def test_page_command_composes_and_passes_its_schema(cmd):
    aliases = {a for s in STAGES for a in s.aliases}
    assert cmd.argv[0] not in aliases, f"{cmd.where}: use the stage name, not the alias {cmd.argv[0]!r}"
    reason = missing_extra(cmd.argv)
    if reason:
        pytest.skip(f"{cmd.where}: {reason}")
    assert refusal(list(cmd.argv)) == cmd.refused_with, f"{cmd.where}: pine {' '.join(cmd.argv)}"


def test_an_optional_launcher_skips_only_without_its_plugin(monkeypatch):
    argv = ("simulation-study", "-m", "seed=0,1", "hydra/launcher=ray")
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: None)
    assert "pip install" in missing_extra(argv)
    assert missing_extra(("simulation-study", "-m", "seed=0,1", "hydra/launcher=joblib")) is None

    def no_namespace(name, *a):
        raise ModuleNotFoundError(name)

    monkeypatch.setattr(importlib.util, "find_spec", no_namespace)
    assert "hydra_ray_launcher" in missing_extra(argv)
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *a: object())
    assert missing_extra(argv) is None


def test_the_readme_is_short_and_its_docs_links_exist():
    text = README.read_text()
    n = len(text.splitlines())
    assert n <= README_MAX_LINES, (
        f"README.md has {n} lines (at most {README_MAX_LINES}: the rest goes to docs/)"
    )
    links = re.findall(r"\]\((docs/[^)#\s]+)(?:#[^)]*)?\)", text)
    assert links, "the README links to no docs page"
    missing = sorted({link for link in links if not (ROOT / link).is_file()})
    assert not missing, f"README.md links to docs pages that do not exist: {missing}"
    pages = {p.relative_to(ROOT).as_posix() for p in PAGES[1:]}
    unlinked = sorted(pages - set(links))
    assert not unlinked, f"docs pages the README's index does not link: {unlinked}"
