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
) -> plt.Figure:
    """Fig. 4/6/9 style: X, Y, N of each method (and the truth when known) against time."""
    fig, axes = plt.subplots(3, 1, figsize=(9, 7), sharex=True)
    for ax, f in zip(axes, FORCES):
        if truth is not None:
            ax.plot(t, np.asarray(truth[f]) * FORCE_SCALE[f], "k-", lw=1.6, label="truth")
        for name, est in estimates.items():
            ax.plot(t, np.asarray(est[f]) * FORCE_SCALE[f], lw=0.9, label=name)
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


def prediction_figure(reference, predicted, title: str = "", reference_label: str = "truth") -> plt.Figure:
    """A predicted maneuver over its reference (tables with t, x, y, psi, delta): track (East, North) and
    heading, rudder against time."""
    fig = plt.figure(figsize=(11, 5))
    track = fig.add_subplot(1, 2, 1)
    for tab, style, label in ((reference, "k-", reference_label), (predicted, "C1--", "identified model")):
        track.plot(np.asarray(tab["y"]), np.asarray(tab["x"]), style, lw=1.2, label=label)
    track.set_xlabel("East [m]")
    track.set_ylabel("North [m]")
    track.set_aspect("equal", adjustable="datalim")
    track.grid(alpha=0.3)
    track.legend(fontsize=8)
    heading = fig.add_subplot(1, 2, 2)
    for tab, style, label in ((reference, "k-", reference_label), (predicted, "C1--", "identified model")):
        heading.plot(
            np.asarray(tab["t"]), np.degrees(np.asarray(tab["psi"])), style, lw=1.2, label=f"psi {label}"
        )
    heading.plot(
        np.asarray(reference["t"]), np.degrees(np.asarray(reference["delta"])), "C2:", lw=1.0, label="delta"
    )
    heading.set_xlabel("t [s]")
    heading.set_ylabel("[deg]")
    heading.grid(alpha=0.3)
    heading.legend(fontsize=8)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
