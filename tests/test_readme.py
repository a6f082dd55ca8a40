"""Every ``pine <stage> ...`` command in README.md's code blocks still works: the CLI composes its config and
checks it against the schemas (``pine.cli.refusal``, what ``pine`` runs before any stage work) without running
the stage.

Rules for reading the README's fenced code blocks:

- a line whose first command word (after a ``|``, if any) is ``pine`` is a command; a trailing ``\\`` joins the
  next line; ``# ...`` is a comment (shell rules, :func:`shlex.split`);
- ``$ pine ...`` is a transcript of a refused command: it must be refused with exactly the README's next line;
- a command with a placeholder the reader fills in (``<run id>``, ``<run dir>``, a trailing ``...``) is
  skipped, since it names no real value; every other command must be accepted;
- examples use the stage names, not the old aliases (``pine simulation`` is ``pine simulation-study``).
"""

from __future__ import annotations

import re
import shlex
from dataclasses import dataclass
from pathlib import Path

import pytest

from pine.cli import refusal
from pine.config.stages import STAGES

README = Path(__file__).resolve().parents[1] / "README.md"
PLACEHOLDER = re.compile(r"<[^<>]+>|\.\.\.")
COMMAND = re.compile(
    r"^(\$ )?([^#]*\|\s*)?pine\s"
)  # pine first, after a prompt or a pipe; prose lines are not


@dataclass(frozen=True)
class Command:
    line: int  # README line number (1-based) where the command starts
    argv: tuple[str, ...]  # after "pine"
    refused_with: str | None  # a transcript's expected line; None: the command must be accepted
    placeholder: bool


def readme_commands() -> list[Command]:
    lines = README.read_text().splitlines()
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
                        start + 1,
                        tuple(tokens[1:]),
                        lines[i + 1] if transcript else None,
                        bool(PLACEHOLDER.search(" ".join(tokens))),
                    )
                )
        i += 1
    return out


COMMANDS = readme_commands()


def test_the_readme_has_commands_of_every_stage():
    """The extraction finds the README's examples (a broken parser would silently check nothing)."""
    checked = [c for c in COMMANDS if not c.placeholder]
    assert len(checked) >= 35, len(checked)
    assert {s.name for s in STAGES} <= {c.argv[0] for c in checked}
    assert sum(c.refused_with is not None for c in COMMANDS) >= 3
    assert len(COMMANDS) - len(checked) <= 4, [c for c in COMMANDS if c.placeholder]


@pytest.mark.parametrize("cmd", [c for c in COMMANDS if not c.placeholder], ids=lambda c: f"L{c.line}")
def test_readme_command_composes_and_passes_its_schema(cmd):
    aliases = {a for s in STAGES for a in s.aliases}
    assert cmd.argv[0] not in aliases, (
        f"README line {cmd.line}: use the stage name, not the alias {cmd.argv[0]!r}"
    )
    assert refusal(list(cmd.argv)) == cmd.refused_with, f"README line {cmd.line}: pine {' '.join(cmd.argv)}"
