"""Checks of the benchmark scripts: the headline floors that used to be asserted by tests on realistic workloads.

A script collects ``check(name, ok, detail)`` calls and ends with ``finish()``: every check printed as PASS or
FAIL, exit status 1 when one failed (``make bench`` and ``make bench-quick`` stop there).
"""

from __future__ import annotations

import sys

_RESULTS: list[tuple[str, bool, str]] = []


def check(name: str, ok: bool, detail: str = "") -> bool:
    _RESULTS.append((name, bool(ok), detail))
    return bool(ok)


def finish() -> None:
    failed = [r for r in _RESULTS if not r[1]]
    for name, ok, detail in _RESULTS:
        print(f"check {'PASS' if ok else 'FAIL'}: {name}" + (f" ({detail})" if detail else ""))
    if failed:
        sys.exit(1)
