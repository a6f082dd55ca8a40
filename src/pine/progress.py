"""Progress lines for long work: one line on stderr rewritten in place (done / total, a note such as the best
value so far, elapsed time and ETA). On at a terminal, off in logs and tests, like the trainer's progress bar."""

from __future__ import annotations

import sys
import time
from typing import Any, TextIO


def _clock(seconds: float) -> str:
    seconds = int(round(seconds))
    return (
        f"{seconds // 3600}:{seconds // 60 % 60:02d}:{seconds % 60:02d}"
        if seconds >= 3600
        else f"{seconds // 60}:{seconds % 60:02d}"
    )


class Progress:
    """``Progress(label, total)``; ``update(done, note)`` or ``step(note)``; ``close()`` ends the line.

    ``enabled``: "auto" (stderr is a terminal), True or False. With ``total`` the line has ``done/total`` and an
    ETA from the mean time per unit so far."""

    def __init__(
        self, label: str, total: int | None = None, enabled: Any = "auto", stream: TextIO | None = None
    ):
        self.label, self.total, self.done = label, total, 0
        self.stream = stream or sys.stderr
        self.enabled = self.stream.isatty() if enabled == "auto" else bool(enabled)
        self.t0 = time.perf_counter()
        self._width = 0

    def line(self, done: int, note: str = "") -> str:
        elapsed = time.perf_counter() - self.t0
        count = f"{done}/{self.total}" if self.total else f"{done}"
        eta = ""
        if self.total and 0 < done < self.total:
            eta = f"  ETA {_clock(elapsed / done * (self.total - done))}"
        return f"{self.label}: {count}{'  ' + note if note else ''}  elapsed {_clock(elapsed)}{eta}"

    def update(self, done: int, note: str = "") -> None:
        self.done = done
        if not self.enabled:
            return
        text = self.line(done, note)
        self.stream.write("\r" + text.ljust(self._width))
        self.stream.flush()
        self._width = len(text)

    def step(self, note: str = "") -> None:
        """A stage's step begins: a whole line ``label: done/total note`` (steps are few and the step itself may
        draw its own bar, such as the trainer's, on the next line)."""
        if self.enabled:
            self.close()
            self.stream.write(self.line(self.done, note) + "\n")
            self.stream.flush()
        self.done += 1

    def close(self) -> None:
        if self.enabled and self._width:
            self.stream.write("\n")
            self.stream.flush()
            self._width = 0
