"""Zero-phase smoothing of the measured u, v, r that PINE sees (stages ``voyage`` and ``simulation``).

The EKF always runs on the measured states; this is a step after it, for the PINE inputs and the eq. 1-3
targets of L_p only. ``with_rts_states(table, res)`` copies the EKF's RTS-smoothed u, v, r into columns
u_rts, v_rts, r_rts; ``smooth_states(table, smooth, dt)`` replaces u, v, r by a Gaussian of the measured
values mixed with those RTS states. Both smoothers are non-causal, so a PINE fed this way is an offline
estimator: it needs the whole record (or a look-ahead of a few sigma) before it can estimate a sample.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from pine.config import typed
from pine.config.voyage import SmoothConfig
from pine.errors import ConfigError
from pine.schema import RAW, RTS
from pine.schema import VELOCITIES as STATES  # the states smoothed


def with_rts_states(table: pd.DataFrame, res) -> pd.DataFrame:
    """``table`` (T rows, as given to the EKF) with u_rts, v_rts, r_rts [m/s, m/s, rad/s] from ``res.x_smooth``
    (an EKFResult of ekf.smoother=rts); unchanged when the EKF ran without the smoother."""
    if res.x_smooth is None:
        return table
    out = table.copy()
    for c in STATES:
        out[c + RTS] = res.x_smooth[:, res.state_names.index(c)]
    return out


def smooth_config(smooth: SmoothConfig | Mapping[str, Any] | float) -> SmoothConfig:
    """The ``smooth`` option (a node, a mapping, or one sigma [s]) read once through its schema, for the
    pieces of one run (:func:`smooth_states` takes the result as it is)."""
    return (
        typed(SmoothConfig, smooth)
        if isinstance(smooth, (Mapping, SmoothConfig))
        else SmoothConfig(sigma_s=smooth)
    )


def smooth_states(
    piece: pd.DataFrame,
    smooth: SmoothConfig | Mapping[str, Any] | float | None,
    dt: float = 1.0,
    key: str = "voyage.smooth",
) -> pd.DataFrame:
    """Copy of one contiguous ``piece`` with u, v, r replaced by smoothed values (zero phase, so non-causal: an
    offline step); the measured values stay in u_raw, v_raw, r_raw. ``smooth`` = the stage's config ``key``
    (``voyage.smooth``, ``simulation.smooth``; null: unchanged) = {sigma_s: {u, v, r} [s] (or one number),
    rts_weight: w in [0, 1] (or one per state {u, v, r}; default 0)}: the states are (1 - w) * Gaussian(measured, sigma) + w * the EKF's
    RTS-smoothed states (columns u_rts, v_rts, r_rts, ekf.smoother=rts). ``dt`` [s] is the sample interval.

    Why: at 1 Hz the sensor noise of u, v, r is far larger than the slow voyage accelerations, so the PINE
    inputs and the eq. 1-3 targets need an average over tens of seconds. Gaussian, not Savitzky-Golay: a
    savgol-smoothed series still passes noise in its side lobes, which the finite differences of the history
    features and of L_p amplify (measured on the synthetic voyage, eq. 1-3 by central differences, test R^2
    X/Y/N: savgol 241/181/121 0.26/0.92/0.80, Gaussian 40/25/15 s 0.94/0.98/0.90, RTS states 0.96/0.98/0.88,
    their mean 0.955/0.986/0.903: the two smoothers' errors are partly independent)."""
    if not smooth:
        return piece
    from scipy.ndimage import gaussian_filter1d

    sc = smooth_config(smooth)
    sig, w_all = sc.sigma_s, sc.rts_weight
    per_state = (
        {**dict.fromkeys(STATES, 0.0), **w_all}
        if isinstance(w_all, Mapping)
        else dict.fromkeys(STATES, w_all)
    )
    ws = {c: float(per_state[c] or 0.0) for c in STATES}
    for c, w in ws.items():
        if not 0.0 <= w <= 1.0:
            raise ConfigError(
                f"{key}.rts_weight must be in [0, 1], got {w}"
                + (f" for {c}" if isinstance(w_all, Mapping) else "")
            )
    if max(ws.values()) > 0 and "u" + RTS not in piece:
        raise ConfigError(f"{key}.rts_weight > 0 needs the RTS-smoothed states: set ekf.smoother=rts")
    out = piece.copy()
    for c in STATES:
        w = ws[c]
        s_c = float(sig[c]) if isinstance(sig, Mapping) else float(sig)
        raw = out[c].to_numpy(float)
        out[c + RAW] = raw
        g = gaussian_filter1d(raw, s_c / dt, mode="nearest") if s_c > 0 else raw
        out[c] = (1.0 - w) * g + w * out[c + RTS].to_numpy(float) if w > 0 else g
    return out
