"""Estimate writers: one line per estimate, flushed at once (CSV or JSON lines: time, X, Y, N and, for a model with
an uncertainty head, X_std, Y_std, N_std beside them, then ``valid``: false while the model's filter warms up)."""

from __future__ import annotations

import json
import sys
from datetime import datetime, timezone
from pathlib import Path
from typing import IO

from pine.errors import ConfigError
from pine.schema import VALID  # the last field of each line

FIELDS = ("time", "X", "Y", "N")
STD_FIELDS = ("X_std", "Y_std", "N_std")


def format_time(t: float, time_format: str) -> str | float:
    if time_format == "posix":
        return round(float(t), 6)
    return (
        datetime.fromtimestamp(float(t), tz=timezone.utc)
        .isoformat(timespec="milliseconds")
        .replace("+00:00", "Z")
    )


class EstimateWriter:
    """Writes ``time, X, Y, N`` ([ISO 8601 UTC or POSIX s], [N], [N], [N m]) to a file or stdout.

    ``fmt``: ``csv`` (header first) or ``jsonl``. Every line is flushed so a reader downstream sees it at once.
    ``with_std``: the columns X_std, Y_std, N_std [N, N, N m] follow (one standard deviation of each estimate).
    Every line ends with ``valid`` (csv ``true``/``false``, jsonl a boolean): false on a warm-up estimate.
    """

    def __init__(
        self,
        fmt: str = "csv",
        path: str | Path | None = None,
        time_format: str = "iso",
        with_std: bool = False,
    ):
        if fmt not in ("csv", "jsonl"):
            raise ConfigError(f"output.format={fmt!r}: choose csv or jsonl")
        if time_format not in ("iso", "posix"):
            raise ConfigError(f"output.time_format={time_format!r}: choose iso or posix")
        self.fmt, self.time_format = fmt, time_format
        self.path = None if path in (None, "", "-") else Path(path)
        if self.path is not None:
            self.path.parent.mkdir(parents=True, exist_ok=True)
        self._fh: IO[str] = open(self.path, "w", encoding="utf-8") if self.path else sys.stdout
        self.count = 0
        self.fields = FIELDS + (STD_FIELDS if with_std else ()) + (VALID,)
        if fmt == "csv":
            self._fh.write(",".join(self.fields) + "\n")
            self._fh.flush()

    def write(self, t: float, X: float, Y: float, N: float, *std: float, valid: bool = True) -> None:
        ts = format_time(t, self.time_format)
        values = (X, Y, N, *std)[: len(self.fields) - 2]
        if self.fmt == "csv":
            flag = "true" if valid else "false"
            self._fh.write(f"{ts}," + ",".join(f"{v:.9g}" for v in values) + f",{flag}\n")
        else:
            row = dict(zip(self.fields, (ts, *(float(v) for v in values))))
            self._fh.write(json.dumps({**row, VALID: bool(valid)}) + "\n")
        self._fh.flush()
        self.count += 1

    def close(self) -> None:
        if self.path is not None and not self._fh.closed:
            self._fh.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
