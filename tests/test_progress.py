"""Progress lines: on at a terminal, off in logs and tests; done/total, the note and an ETA."""

from __future__ import annotations

import io

from pine.progress import Progress


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_line_at_a_terminal_and_silence_in_a_log():
    tty = _Tty()
    p = Progress("search tiny", 10, stream=tty)
    p.update(3, "best 0.07")
    p.close()
    text = tty.getvalue()
    assert text.startswith("\rsearch tiny: 3/10  best 0.07  elapsed 0:00  ETA 0:00") and text.endswith("\n")
    log = io.StringIO()  # not a terminal: "auto" stays silent
    q = Progress("search tiny", 10, stream=log)
    q.update(3, "best 0.07")
    q.step("train PINE")
    q.close()
    assert log.getvalue() == "" and q.done == 4


def test_stage_steps_are_whole_lines():
    tty = _Tty()
    p = Progress("pine voyage", 3, stream=tty)
    p.step("read the log")
    p.step("train PINE")
    lines = tty.getvalue().splitlines()
    assert lines[0].startswith("pine voyage: 0/3  read the log") and lines[1].startswith(
        "pine voyage: 1/3  train PINE"
    )
