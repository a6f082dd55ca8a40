"""A text log's lines and its POSIX times as UTC: what the NMEA 0183, NMEA 2000 and AIS readers share."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd

from pine.errors import VoyageInputError


def _utc(posix_s) -> pd.Series:
    """POSIX seconds -> datetime64[ns, UTC], rounded to the microsecond (the float's last bits are not time)."""
    us = np.round(np.asarray(posix_s, dtype=float) * 1e6).astype("int64")
    return pd.Series(pd.to_datetime(us, unit="us", utc=True)).astype("datetime64[ns, UTC]")


def _text_lines(path: Path, source: str) -> list[str]:
    if not path.exists():
        raise VoyageInputError(source, "no such file")
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    if not lines:
        raise VoyageInputError(source, "the file is empty")
    return lines
