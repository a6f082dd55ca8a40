"""What a voyage log reader read, kept and dropped: the read report."""

from __future__ import annotations

import logging
from collections import Counter
from dataclasses import dataclass, field

from pine.voyage.vessel import VesselInfo

log = logging.getLogger("pine.voyage")


@dataclass
class ReadReport:
    """What one reader read, kept and dropped (counts per reason) and the notes it wants the user to see."""

    source: str
    reader: str
    read: int = 0  # rows (CSV/Parquet) or lines (NMEA) read
    kept: int = 0  # fixes in the voyage log
    dropped: Counter = field(default_factory=Counter)
    repaired: Counter = field(default_factory=Counter)  # rows kept after a documented repair, per reason
    notes: list[str] = field(default_factory=list)
    vessel: VesselInfo | None = None  # AIS static data of the vessel read (a ship derived from the log)
    sources: dict = field(default_factory=dict)  # quantity -> the talker / device used (NMEA 0183, NMEA 2000)

    def drop(self, reason: str, count: int = 1) -> None:
        if count:
            self.dropped[reason] += int(count)

    def note(self, message: str, level: int = logging.INFO) -> None:
        self.notes.append(message)
        log.log(level, "%s: %s", self.source, message)

    def metrics(self, prefix: str = "ingest") -> dict[str, float]:
        out = {f"{prefix}/read": float(self.read), f"{prefix}/kept": float(self.kept)}
        out.update({f"{prefix}/dropped/{k}": float(v) for k, v in sorted(self.dropped.items())})
        out.update({f"{prefix}/repaired/{k}": float(v) for k, v in sorted(self.repaired.items())})
        return out

    def summary(self) -> str:
        drops = ", ".join(f"{k}={v}" for k, v in sorted(self.dropped.items())) or "none"
        return f"{self.reader} reader: read {self.read}, kept {self.kept} fixes; dropped: {drops}"
