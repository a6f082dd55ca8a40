"""Time-base repair, segmentation, resampling and train/test selection of voyage states.

Rules (documented, counted, never silent):

* **Time stamps.** The log is sorted by time with a stable sort, so fixes whose time is earlier than the
  fix before them (``backwards_time``) are moved to their place, not dropped. Of several fixes with the
  same time stamp the first one in file order is kept and the others are dropped (``duplicate_time``).
* **Gaps.** Consecutive fixes further apart than ``voyage.max_gap`` [s] end a segment; nothing is ever
  interpolated across such a gap. Segments shorter than ``voyage.min_segment`` [s] are dropped with a warning.
* **Resampling.** Inside a segment, signals are linearly interpolated onto t0 + k dt; angles only as their
  unwrapped values (psi), velocities as body components u, v (so no 359->0 wrap is ever interpolated).
"""

from __future__ import annotations

import logging
from collections.abc import Mapping
from typing import Any

import numpy as np
import pandas as pd

from pine.config import typed
from pine.config.voyage import VoyageConfig
from pine.errors import VoyageInputError

log = logging.getLogger("pine.voyage")
# the name in messages about a log handed over as a table, not read from a file (readers pass the file)
IN_MEMORY = "(a voyage log table given in memory, no file)"


def clean_times(
    log_df: pd.DataFrame, counts: dict, notes: list[str], source: str = IN_MEMORY
) -> pd.DataFrame:
    """Sort by ``time`` (stable) and keep the first fix of each duplicated time stamp. Updates ``counts``."""
    t = log_df["time"].to_numpy()
    backwards = int((t[1:] < t[:-1]).sum()) if len(t) > 1 else 0
    out = log_df.sort_values("time", kind="stable")
    dup = out["time"].duplicated(keep="first")
    counts["backwards_time"] = backwards
    counts["duplicate_time"] = int(dup.sum())
    if backwards:
        msg = f"{source}: {backwards} fixes have a time earlier than the fix before them: re-ordered by time (stable sort)"
        notes.append(msg)
        log.warning(msg)
    if dup.any():
        msg = f"{source}: {int(dup.sum())} fixes repeat an earlier time stamp: the first fix of each time stamp is kept"
        notes.append(msg)
        log.warning(msg)
    return out[~dup].reset_index(drop=True)


def split_segments(t: np.ndarray, max_gap: float) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of runs whose consecutive time steps are <= ``max_gap`` [s]. ``t`` (n,) increasing."""
    if len(t) == 0:
        return []
    breaks = np.flatnonzero(np.diff(t) > max_gap) + 1
    edges = np.concatenate([[0], breaks, [len(t)]])
    return [(int(a), int(b)) for a, b in zip(edges[:-1], edges[1:])]


def resample(
    t: np.ndarray, columns: Mapping[str, np.ndarray], dt: float
) -> tuple[np.ndarray, dict[str, np.ndarray]]:
    """Linear interpolation of ``columns`` (each (n,), continuous: angles unwrapped) onto ``t[0] + k dt``.

    NaN samples of a column are skipped (interpolated over within the segment); a column with fewer than
    2 finite samples stays NaN.
    """
    grid = t[0] + dt * np.arange(int(np.floor((t[-1] - t[0]) / dt + 1e-9)) + 1)
    out = {}
    for name, values in columns.items():
        values = np.asarray(values, dtype=float)
        ok = np.isfinite(values)
        out[name] = np.interp(grid, t[ok], values[ok]) if ok.sum() >= 2 else np.full(len(grid), np.nan)
    return grid, out


def runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """Index ranges [start, stop) of the True runs of a boolean array."""
    m = np.concatenate([[False], np.asarray(mask, bool), [False]])
    d = np.diff(m.astype(int))
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _ts(value) -> pd.Timestamp | None:
    if value is None or (isinstance(value, str) and not value.strip()):
        return None
    ts = pd.Timestamp(str(value))
    return ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")


def select_range(states: pd.DataFrame, start=None, end=None) -> pd.DataFrame:
    """Rows of ``states`` whose ``time`` lies in [start, end] (UTC strings or Timestamps; None = open)."""
    sel = np.ones(len(states), bool)
    t0, t1 = _ts(start), _ts(end)
    if t0 is not None:
        sel &= (states["time"] >= t0).to_numpy()
    if t1 is not None:
        sel &= (states["time"] <= t1).to_numpy()
    return states[sel]


def split_train_test(
    states: pd.DataFrame, voyage_cfg: Mapping[str, Any], source: str = IN_MEMORY
) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Train and test rows by the time ranges ``voyage.train`` and ``voyage.test`` ({start, end} UTC).

    With no ranges, the voyage is cut at ``voyage.train_fraction`` of its duration: train before, test after.
    ``voyage_cfg``: the ``voyage`` node or a mapping (missing keys: pine.config.voyage.VoyageConfig).
    Returns (train, test, info) where info holds the ranges actually used.
    """
    vc = typed(VoyageConfig, voyage_cfg)
    train_rng, test_rng = vc.train, vc.test
    if not any((train_rng.start, train_rng.end, test_rng.start, test_rng.end)):
        frac = vc.train_fraction
        t0, t1 = states["time"].iloc[0], states["time"].iloc[-1]
        cut = t0 + (t1 - t0) * frac
        train = states[(states["time"] <= cut).to_numpy()]
        test = states[(states["time"] > cut).to_numpy()]
        info = {
            "train": [str(t0), str(cut)],
            "test": [str(cut), str(t1)],
            "rule": f"train_fraction={frac:g} of the voyage duration",
        }
    else:
        train = select_range(states, train_rng.start, train_rng.end)
        test = select_range(states, test_rng.start, test_rng.end)
        info = {
            "train": [str(train_rng.start), str(train_rng.end)],
            "test": [str(test_rng.start), str(test_rng.end)],
            "rule": "time ranges",
        }
    for name, part in (("train", train), ("test", test)):
        if len(part) == 0:
            span = f"{states['time'].iloc[0]} .. {states['time'].iloc[-1]}"
            raise VoyageInputError(
                source,
                f"the {name} time range {info[name]} holds no sample of the voyage ({span}); set voyage.{name}.start/end",
            )
    return train.reset_index(drop=True), test.reset_index(drop=True), info


def contiguous_pieces(table: pd.DataFrame, min_len: int, drop_low_speed: bool = True) -> list[pd.DataFrame]:
    """Split a states table into contiguous pieces: one per ``segment``, cut again at low-speed samples
    (kept out of training) when ``drop_low_speed``. Pieces shorter than ``min_len`` samples are left out."""
    pieces = []
    for _, seg in table.groupby("segment", sort=True):
        seg = seg.reset_index(drop=True)
        ok = (
            ~seg["low_speed"].to_numpy(bool)
            if drop_low_speed and "low_speed" in seg
            else np.ones(len(seg), bool)
        )
        for a, b in runs(ok):
            if b - a >= min_len:
                pieces.append(seg.iloc[a:b].reset_index(drop=True))
    return pieces
