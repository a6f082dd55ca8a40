"""Checks of the benchmark scripts: the headline floors that used to be asserted by tests on realistic workloads.

A script collects ``check(name, ok, detail)`` calls and ends with ``finish()``: every check printed as PASS or
FAIL, exit status 1 when one failed (``make bench`` and ``make bench-quick`` stop there).
"""

from __future__ import annotations

import argparse
import os
import sys

_RESULTS: list[tuple[str, bool, str]] = []


def start_fixed_workload(description: str) -> argparse.Namespace:
    """The start of a benchmark whose workload has one size: ``--quick`` accepted (make bench-quick runs the
    same run), torch on one thread (small networks are fastest there), the machine and its load printed."""
    ap = argparse.ArgumentParser(description=description)
    ap.add_argument("--quick", action="store_true", help="accepted for make bench-quick: the same run")
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (1 min) at start")
    return args


def check(name: str, ok: bool, detail: str = "") -> bool:
    _RESULTS.append((name, bool(ok), detail))
    return bool(ok)


def finish() -> None:
    failed = [r for r in _RESULTS if not r[1]]
    for name, ok, detail in _RESULTS:
        print(f"check {'PASS' if ok else 'FAIL'}: {name}" + (f" ({detail})" if detail else ""))
    if failed:
        sys.exit(1)
