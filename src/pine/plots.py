"""Figures of the paper (Fig. 3-9) and parity plots. Each returns a matplotlib Figure (Agg backend)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pine.schema import FORCES

FORCE_LABELS = {"X": "X [kN]", "Y": "Y [kN]", "N": "N [MN m]"}
FORCE_SCALE = {"X": 1e-3, "Y": 1e-3, "N": 1e-6}


def states_figure(tables: Mapping[str, object], title: str = "") -> plt.Figure:
    """Fig. 3/7 style: u, v, r, psi (and delta, X, Y, N when present) against time, one line per table."""
    panels = [
        ("u", "u [m/s]", 1.0),
        ("v", "v [m/s]", 1.0),
        ("r", "r [deg/s]", 180 / math.pi),
        ("psi", "psi [deg]", 180 / math.pi),
    ]
    any_tab = next(iter(tables.values()))
    if "delta" in any_tab:
        panels.append(("delta", "delta [deg]", 180 / math.pi))
    panels += [(f, FORCE_LABELS[f], FORCE_SCALE[f]) for f in FORCES if f in any_tab]
    fig, axes = plt.subplots(len(panels), 1, figsize=(9, 1.7 * len(panels)), sharex=True)
    for ax, (col, label, scale) in zip(np.atleast_1d(axes), panels):
        for name, tab in tables.items():
            if col in tab:
                ax.plot(np.asarray(tab["t"]), np.asarray(tab[col]) * scale, lw=0.9, label=name)
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    np.atleast_1d(axes)[0].legend(loc="upper right", fontsize=8)
    np.atleast_1d(axes)[-1].set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def forces_figure(
    t,
    truth: Mapping[str, np.ndarray] | None,
    estimates: Mapping[str, Mapping[str, np.ndarray]],
    title: str = "",
    t_label: str = "t [s]",
    band_z: float | None = None,
) -> plt.Figure:
    """Fig. 4/6/9 style: X, Y, N of each method (and the truth when known) against time; with ``band_z``, each
    estimate's band +- band_z std where the method has ``<force>_std`` entries."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 7) if band_z is None else (10, 7.5), sharex=True)
    t = np.asarray(t, dtype=float)
    for ax, f in zip(axes, FORCES):
        if truth is not None:
            ax.plot(t, np.asarray(truth[f]) * FORCE_SCALE[f], "k-", lw=1.6, label="truth")
        for name, est in estimates.items():
            e = np.asarray(est[f], dtype=float) * FORCE_SCALE[f]
            (line,) = ax.plot(t, e, lw=0.9, label=name)
            if band_z is not None and f + "_std" in est:
                s = band_z * np.asarray(est[f + "_std"], dtype=float) * FORCE_SCALE[f]
                ax.fill_between(t, e - s, e + s, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_ylabel(FORCE_LABELS[f])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel(t_label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def parity_figure(
    truth: Mapping[str, np.ndarray], estimates: Mapping[str, Mapping[str, np.ndarray]], title: str = ""
) -> plt.Figure:
    """Estimated against true force, one panel per component, one colour per method."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, f in zip(axes, FORCES):
        tv = np.asarray(truth[f]) * FORCE_SCALE[f]
        for name, est in estimates.items():
            ax.plot(tv, np.asarray(est[f]) * FORCE_SCALE[f], ".", ms=1.5, alpha=0.5, label=name)
        lo, hi = float(tv.min()), float(tv.max())
        ax.plot([lo, hi], [lo, hi], "k--", lw=1)
        ax.set_xlabel(f"true {FORCE_LABELS[f]}")
        ax.set_ylabel(f"estimated {FORCE_LABELS[f]}")
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, markerscale=6)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def loss_figure(
    histories: Mapping[str, Mapping[str, Sequence[float]]],
    title: str = "",
    keys: Sequence[str] = ("train/loss", "val/loss"),
) -> plt.Figure:
    """Fig. 5/8 style: loss curves per configuration (log scale). ``histories[name][key] = [(epoch, value), ...]``."""
    fig, ax = plt.subplots(figsize=(7, 4))
    for name, hist in histories.items():
        for key in keys:
            pts = hist.get(key)
            if pts:
                e, v = zip(*pts)
                ax.semilogy(e, v, lw=1, label=f"{name} {key}")
    ax.set_xlabel("epoch")
    ax.set_ylabel("loss (normalised units)")
    ax.grid(alpha=0.3, which="both")
    ax.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def bands_figure(
    t,
    truth: Mapping[str, np.ndarray] | None,
    estimates: Mapping[str, Mapping[str, np.ndarray]],
    title: str = "",
    z: float = 1.96,
    t_label: str = "t [s]",
) -> plt.Figure:
    """X, Y, N of each method with its nominal 95 % band (estimate +- z std, from the ``<force>_std`` entries)."""
    return forces_figure(t, truth, estimates, title, t_label, band_z=z)


def tradeoff_figure(metrics: Mapping[str, float], lags_s: Sequence[float], title: str = "") -> plt.Figure:
    """R^2 and NRMSE per force against the lag: forward EKF / fixed-lag smoother and PINE, the batch RTS
    smoother as a line (metric names of :mod:`pine.tradeoff`)."""
    from pine.tradeoff import lag_key

    fig, axes = plt.subplots(2, 3, figsize=(12, 6.5), sharex=True)
    lags = [float(v) for v in lags_s]
    x = [max(v, 0.3) for v in lags]  # log axis: lag 0 drawn at 0.3 s
    for col, f in enumerate(FORCES):
        for row, what in enumerate(("r2", "nrmse")):
            ax = axes[row, col]
            kf = [
                metrics.get(f"{'ekf' if v == 0 else 'fixed_lag/' + lag_key(v)}/{f}/{what}", np.nan)
                for v in lags
            ]
            pn = [metrics.get(f"pine/{lag_key(v)}/{f}/{what}", np.nan) for v in lags]
            ax.semilogx(x, kf, "o-", label="EKF / fixed-lag smoother")
            ax.semilogx(x, pn, "s-", label="PINE")
            if f"rts/{f}/{what}" in metrics:
                ax.axhline(metrics[f"rts/{f}/{what}"], color="k", ls="--", lw=1, label="batch RTS")
            ax.set_title(f"{f}: {'R²' if what == 'r2' else 'NRMSE'}")
            ax.grid(alpha=0.3, which="both")
            if row == 1:
                ax.set_xlabel("lag [s] (0 drawn at 0.3)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
