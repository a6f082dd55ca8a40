"""How much of the machine a process uses: torch's intra-op threads and the threads a pack of networks trains on.

Small networks are fastest on one torch thread (two threads were 12x slower on a 2-core machine), so every
stage runs torch on one thread; a pack of several networks (:mod:`pine.model.packed`) spreads its networks over
Python threads instead, one per core this process may use, shared among the worker processes that run beside it.
"""

from __future__ import annotations

import os
from typing import Any

from pine.errors import ConfigError

AUTO = "auto"


def cores() -> int:
    """The CPU cores this process may run on (its affinity mask; cgroup CPU limits are not seen)."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # pragma: no cover - not Linux
        return os.cpu_count() or 1


def workers() -> int:
    """Worker processes sharing this machine's cores (``PINE_WORKERS``, e.g. two ``pine search`` on one study)."""
    return max(1, int(os.environ.get("PINE_WORKERS", "1")))


def pack_threads(setting: Any = AUTO) -> int:
    """The Python threads a pack trains on: ``trainer.pack_threads`` as given, or for ``auto`` the cores of this
    process divided among :func:`workers` (at least 1)."""
    if setting is None or str(setting) == AUTO:
        return max(1, cores() // workers())
    n = int(setting)
    if n < 1:
        raise ConfigError(f"trainer.pack_threads must be >= 1 or auto, got {setting!r}")
    return n


def setup_threads(n: int | None = None) -> None:
    """Torch on ``n`` threads (``PINE_NUM_THREADS`` overrides; default 1: small networks are fastest on one)."""
    import torch  # here: the CLI and the config checks run without torch

    n = int(os.environ.get("PINE_NUM_THREADS", n or 1))
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)
