"""Which EKF forces PINE fits as pseudo-labels (the L_d term, eq. 14): the one home of the ``labels`` choice.

``fit_pine`` reads the pseudo-labels from the columns X_ekf, Y_ekf, N_ekf. ``labels: ekf`` keeps the forward
filter there (the paper); ``labels: rts`` puts the RTS-smoothed forces X_rts, Y_rts, N_rts (``ekf.smoother=rts``)
into those columns, so the training tables carry the smoothed labels while the EKF metrics and figures of a
stage, computed from its own labelled tables, stay the forward filter.
"""

from __future__ import annotations

import pandas as pd

from pine.errors import ConfigError
from pine.schema import EKF, FORCES, RTS, STD, suffixed

LABELS = ("ekf", "rts")


def check_labels(labels: str, key: str = "labels") -> str:
    """``labels`` when it is ekf or rts; else a ValueError naming the config ``key``."""
    labels = str(labels)
    if labels not in LABELS:
        raise ConfigError(
            f"{key} must be ekf (forward filter, the paper) or rts (RTS-smoothed EKF forces), got {labels!r}"
        )
    return labels


def with_labels(table: pd.DataFrame, labels: str, key: str = "labels") -> pd.DataFrame:
    """``table`` with the pseudo-labels ``labels`` in X_ekf, Y_ekf, N_ekf: unchanged for ekf; for rts a copy
    with X_ekf := X_rts, ... (raises ValueError naming ``key`` when the RTS forces are missing)."""
    if check_labels(labels, key) == "ekf":
        return table
    missing = [c for c in suffixed(FORCES, RTS) if c not in table.columns]
    if missing:
        raise ConfigError(f"{key}=rts needs the RTS smoother ({missing[0]!r} missing): set ekf.smoother=rts")
    out = table.copy()
    for f in FORCES:
        out[f + EKF] = out[f + RTS]  # the column fit_pine reads as pseudo-label
        if f + RTS + STD in out.columns:  # and its standard deviation (the variance head's label error)
            out[f + EKF + STD] = out[f + RTS + STD]
    return out
