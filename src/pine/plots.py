"""Figures of the paper (Fig. 3-9) and parity plots. Each returns a matplotlib Figure (Agg backend)."""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from pine.schema import FORCES, lag_key

FORCE_LABELS = {"X": "X [kN]", "Y": "Y [kN]", "N": "N [MN m]"}
FORCE_SCALE = {"X": 1e-3, "Y": 1e-3, "N": 1e-6}


def save_figure(fig: plt.Figure, path) -> None:
    """Write the PNG ``path`` (the run dir) and log that same file as an artifact of the active MLflow run."""
    import mlflow

    fig.savefig(path, dpi=110)
    plt.close(fig)
    if mlflow.active_run() is not None:
        mlflow.log_artifact(str(path))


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


# One style per method, so that none hides another: distinct colours and dash patterns, the earlier (wider) line
# drawn below the later (narrower) one, so two estimates that agree show as a dashed line on a solid one.
STYLES = (
    {"color": "tab:blue", "ls": "-", "lw": 2.2},
    {"color": "tab:orange", "ls": (0, (6, 2)), "lw": 1.7},
    {"color": "tab:green", "ls": (0, (2, 1.5)), "lw": 1.4},
    {"color": "tab:red", "ls": (0, (5, 1.5, 1, 1.5)), "lw": 1.2},
    {"color": "tab:purple", "ls": (0, (1, 1)), "lw": 1.1},
    {"color": "tab:brown", "ls": (0, (8, 2, 1, 2, 1, 2)), "lw": 1.0},
)


def style(i: int) -> dict:
    """The line style of the i-th method of a figure (cycles after len(STYLES))."""
    return STYLES[i % len(STYLES)]


def _error_scale(ax, truth, estimates, f: str, scale: float) -> list[str]:
    """Scale an error panel to the methods whose RMS error is within 5x the smallest, so that one far-off method
    does not flatten the others into a line; the others are left out of the panel and their names returned (the
    force panel shows them)."""
    errs = {n: (np.asarray(e[f]) - np.asarray(truth)) * scale for n, e in estimates.items()}
    rms = {n: float(np.sqrt(np.mean(e**2))) for n, e in errs.items()}
    if not rms or min(rms.values()) <= 0:
        return []
    near = [n for n in errs if rms[n] <= 5 * min(rms.values())]
    lim = 1.15 * max(float(np.percentile(np.abs(errs[n]), 99.5)) for n in near)
    if lim > 0:
        ax.set_ylim(-lim, lim)
    off = [n for n in errs if n not in near]
    for line in list(ax.lines):
        if line.get_label() in off:
            line.remove()  # drawn clipped it would cover the panel; its force panel shows it whole
    return off


def forces_figure(
    t,
    truth: Mapping[str, np.ndarray] | None,
    estimates: Mapping[str, Mapping[str, np.ndarray]],
    title: str = "",
    t_label: str = "t [s]",
) -> plt.Figure:
    """Fig. 4/6/9 style: X, Y, N of each method (and the truth when known) against time; with a truth, a second
    column shows each method's error (estimate - truth), where estimates that agree with the truth still differ."""
    cols = 2 if truth is not None else 1
    fig, axes = plt.subplots(3, cols, figsize=(9 + 5 * (cols - 1), 7.5), sharex=True, squeeze=False)
    for row, f in enumerate(FORCES):
        ax = axes[row, 0]
        scale = FORCE_SCALE[f]
        if truth is not None:
            ax.plot(t, np.asarray(truth[f]) * scale, color="0.55", lw=3.2, alpha=0.6, label="truth")
        for i, (name, est) in enumerate(estimates.items()):
            ax.plot(t, np.asarray(est[f]) * scale, label=name, **style(i))
            if truth is not None:
                err = (np.asarray(est[f]) - np.asarray(truth[f])) * scale
                axes[row, 1].plot(t, err, label=name, **style(i))
        ax.set_ylabel(FORCE_LABELS[f])
        ax.grid(alpha=0.3)
        if truth is not None:
            axes[row, 1].axhline(0.0, color="0.55", lw=1)
            axes[row, 1].set_ylabel(f"error {FORCE_LABELS[f]}")
            axes[row, 1].grid(alpha=0.3)
            off = _error_scale(axes[row, 1], truth[f], estimates, f, scale)
            if off:
                axes[row, 1].set_title("off scale: " + ", ".join(off), fontsize=8, loc="right")
    axes[0, 0].legend(loc="upper right", fontsize=8)
    if truth is not None:
        axes[0, 1].set_title("estimate - truth", fontsize=9, loc="left")
    for ax in axes[-1]:
        ax.set_xlabel(t_label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


MARKERS = ("o", "s", "^", "v", "D", "x")


def parity_figure(
    truth: Mapping[str, np.ndarray], estimates: Mapping[str, Mapping[str, np.ndarray]], title: str = ""
) -> plt.Figure:
    """Estimated against true force, one panel per component, one colour per method."""
    fig, axes = plt.subplots(1, 3, figsize=(12, 4))
    for ax, f in zip(axes, FORCES):
        tv = np.asarray(truth[f]) * FORCE_SCALE[f]
        for i, (name, est) in enumerate(estimates.items()):
            ax.plot(
                tv,
                np.asarray(est[f]) * FORCE_SCALE[f],
                MARKERS[i % len(MARKERS)],
                color=style(i)["color"],
                ms=2.5 - 0.3 * i,
                alpha=0.5,
                label=name,
            )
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
    for i, (name, hist) in enumerate(histories.items()):
        for j, key in enumerate(keys):
            pts = hist.get(key)
            if pts:
                e, v = zip(*pts)
                line = style(i) | {"ls": ("-", "--", ":")[j % 3]}  # colour = configuration, dash = key
                ax.semilogy(e, v, label=f"{name} {key}", **line)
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
    fig, axes = plt.subplots(3, 1, figsize=(10, 7.5), sharex=True)
    t = np.asarray(t, dtype=float)
    for ax, f in zip(axes, FORCES):
        if truth is not None:
            ax.plot(t, np.asarray(truth[f]) * FORCE_SCALE[f], "k-", lw=1.4, label="truth")
        for name, est in estimates.items():
            e = np.asarray(est[f], dtype=float) * FORCE_SCALE[f]
            (line,) = ax.plot(t, e, lw=0.9, label=name)
            if f + "_std" in est:
                s = z * np.asarray(est[f + "_std"], dtype=float) * FORCE_SCALE[f]
                ax.fill_between(t, e - s, e + s, color=line.get_color(), alpha=0.2, lw=0)
        ax.set_ylabel(FORCE_LABELS[f])
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel(t_label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def tradeoff_figure(metrics: Mapping[str, float], lags_s: Sequence[float], title: str = "") -> plt.Figure:
    """R^2 and NRMSE per force against the lag: forward EKF / fixed-lag smoother and PINE, the batch RTS
    smoother as a line (metric names of :mod:`pine.tradeoff`)."""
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


def correlation_figure(correlation, title: str = "") -> plt.Figure:
    """A correlation matrix (a square DataFrame, parameters on both axes, values in [-1, 1]) as a heat map."""
    names = list(correlation.columns)
    fig, ax = plt.subplots(figsize=(0.32 * len(names) + 3, 0.32 * len(names) + 2))
    image = ax.imshow(correlation.to_numpy(float), cmap="RdBu_r", vmin=-1.0, vmax=1.0)
    ax.set_xticks(range(len(names)), names, rotation=90, fontsize=7)
    ax.set_yticks(range(len(names)), names, fontsize=7)
    fig.colorbar(image, ax=ax, shrink=0.8, label="bootstrap correlation")
    ax.set_title(title, fontsize=9)
    fig.tight_layout()
    return fig


def current_figure(t, estimate: Mapping[str, np.ndarray], truth=None, title: str = "", t_label="t [s]"):
    """The sea current against time: c_north, c_east [m/s] with +-1 std bands (``estimate``: arrays (T,) c_north,
    c_east, c_north_std, c_east_std), the truth (c_north, c_east) dashed when given, and the speed log's scale
    error [%] (``log_scale``, ``log_scale_std``) below."""
    t = np.asarray(t, float)
    fig, axes = plt.subplots(3, 1, figsize=(9, 6.5), sharex=True)
    for ax, comp in zip(axes, ("c_north", "c_east")):
        c, s = np.asarray(estimate[comp], float), np.asarray(estimate[comp + "_std"], float)
        ax.fill_between(t, c - s, c + s, color="tab:blue", alpha=0.2, lw=0, label="+-1 std")
        ax.plot(t, c, color="tab:blue", lw=1.2, label="estimate")
        if truth is not None:
            ax.plot(t, np.asarray(truth[comp], float), color="k", ls="--", lw=1.0, label="truth")
        ax.set_ylabel(f"{comp} [m/s]")
        ax.grid(alpha=0.3)
    axes[0].legend(loc="upper right", fontsize=8)
    k, ks = 100 * np.asarray(estimate["log_scale"], float), 100 * np.asarray(estimate["log_scale_std"], float)
    axes[2].fill_between(t, k - ks, k + ks, color="tab:orange", alpha=0.2, lw=0)
    axes[2].plot(t, k, color="tab:orange", lw=1.2)
    axes[2].set_ylabel("log scale error [%]")
    axes[2].grid(alpha=0.3)
    axes[2].set_xlabel(t_label)
    fig.suptitle(title)
    fig.tight_layout()
    return fig
