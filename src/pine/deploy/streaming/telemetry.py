"""What a stream counts and times: fixes used and dropped per rule, latencies in constant memory."""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np


class LatencyHistogram:
    """Durations [s] in log-spaced bins (1 us .. 100 s, 2.3 % wide) plus the exact maximum: quantiles in
    constant memory, however many values are added."""

    LO, DECADES, PER_DECADE = 1e-6, 8, 100

    def __init__(self):
        self.counts = np.zeros(self.DECADES * self.PER_DECADE + 2, dtype=np.int64)
        self.n = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        if seconds <= self.LO:
            i = 0
        else:
            i = min(int(math.log10(seconds / self.LO) * self.PER_DECADE) + 1, len(self.counts) - 1)
        self.counts[i] += 1
        self.n += 1
        if seconds > self.max:
            self.max = seconds

    def clear(self) -> None:
        self.counts[:] = 0
        self.n, self.max = 0, 0.0

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [s]: the upper edge of the bin that holds it (never above the maximum)."""
        if not self.n:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(self.counts), q * self.n, side="left"))
        upper = self.LO * 10.0 ** (i / self.PER_DECADE)
        return float(min(upper, self.max))

    def summary(self, name: str) -> dict:
        if not self.n:
            return {}
        return {
            f"{name}_ms_median": self.quantile(0.5) * 1e3,
            f"{name}_ms_p99": self.quantile(0.99) * 1e3,
            f"{name}_ms_max": self.max * 1e3,
        }


@dataclass
class StreamStats:
    estimates: int = 0
    fixes: int = 0  # fixes the assembler delivered
    fixes_used: int = 0  # fixes that passed the row and time rules
    gaps: int = 0
    warmup: int = 0
    nonfinite: int = 0
    dropped: Counter = field(default_factory=Counter)  # fixes dropped, per rule (invalid_*, time_*)
    events: Counter = field(default_factory=Counter)  # time_outlier, time_resync, clock_back, clock_jumps
    step: LatencyHistogram = field(default_factory=LatencyHistogram)  # model step [s]
    latency: LatencyHistogram = field(default_factory=LatencyHistogram)  # line received -> estimate flushed

    def summary(self) -> dict:
        out = {
            "estimates": self.estimates,
            "fixes": self.fixes,
            "fixes_used": self.fixes_used,
            "gaps": self.gaps,
            "warmup": self.warmup,
            "nonfinite": self.nonfinite,
        }
        for reason in ("time_repeat", "time_back"):
            out[reason] = int(self.dropped[reason])
        for reason in ("time_outlier", "time_resync", "clock_back", "clock_jumps"):
            out[reason] = int(self.events[reason])
        out.update({k: int(v) for k, v in sorted(self.dropped.items()) if k.startswith("invalid_")})
        out.update(self.step.summary("step"))
        out.update(self.latency.summary("latency"))
        return out
