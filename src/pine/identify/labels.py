"""PINE force labels of a run for the identification (``identify.labels=pine``): the platform's PINE trained on
the run itself, then its estimates on the whole run.

The training is :func:`pine.model.train_model`, the one of ``pine simulation`` (its ``model``, ``loss``,
``trainer``, ``physics`` and ``seed`` config nodes), on the run split chronologically, with the RTS-smoothed EKF
forces as the L_d pseudo-labels (:func:`pine.data.labels.with_labels`) and, when ``smooth`` is set, PINE's
u, v, r smoothed as in the simulation study (:func:`pine.ekf.smoothing.smooth_states`). Training may use the
future: the estimates on the training split are in-sample, as the EKF's and the smoother's are.
"""

from __future__ import annotations

import time

import pandas as pd

from pine.data.dataset import chronological_split, sample_interval
from pine.data.labels import with_labels
from pine.ekf.smoothing import smooth_states
from pine.errors import InputError
from pine.model import train_model
from pine.schema import FORCES, PINE, RTS
from pine.simulated import SimulationData


def with_pine_labels(cfg, ship, table: pd.DataFrame, meta: dict, source: str = "<run>"):
    """(``table`` with X_pine, Y_pine, N_pine [N, N, N m] (NaN where the model has no input, e.g. its history's
    first row), the training's FitResult, metrics ``pine/val/*`` and ``time/pine_train_s``).

    ``table``: the run with the RTS labels X_rts ... (ekf.smoother=rts) and u_rts, v_rts, r_rts; ``cfg``: a
    stage config with the ``model``, ``loss``, ``trainer``, ``physics``, ``seed``, ``ekf``, ``smooth`` and
    ``pine_train_fraction`` nodes; ``meta``: the run's metadata (its ``sensor_sigmas`` for a window model)."""
    missing = [f + RTS for f in FORCES if f + RTS not in table.columns]
    if missing:
        raise InputError(source, "identify.labels=pine trains PINE on the RTS labels", column=missing[0])
    inputs = table
    if cfg.smooth:  # PINE's u, v, r and its eq. 1-3 targets smoothed; the regression keeps the RTS states
        inputs = smooth_states(table, cfg.smooth, sample_interval(table), key="smooth")
    fit_table = with_labels(inputs, "rts")
    train, val = chronological_split(fit_table, cfg.pine_train_fraction)
    data = SimulationData(ship, fit_table, train, val, inputs, meta={"train": meta})
    t0 = time.perf_counter()
    fit = train_model(cfg, data, "pine")
    metrics = {f"pine/{k}": v for k, v in fit.metrics.items() if k.startswith("val/")}
    metrics["time/pine_train_s"] = time.perf_counter() - t0
    estimates = fit.model.predict(inputs, source)
    out = table.copy()
    for f in FORCES:
        out[f + PINE] = estimates[f]
    return out, fit, metrics
