"""Evaluation metrics used by every stage.

R^2 = 1 - SS_res / SS_tot and NRMSE = RMSE / std(truth) (population std), so NRMSE = sqrt(1 - R^2)
for the same data; this is how the paper's Table 3 is computed.
"""

from __future__ import annotations

import numpy as np

from pine.schema import FORCES


def r2_score(truth, estimate) -> float:
    """Coefficient of determination of ``estimate`` against ``truth`` (arrays (n,))."""
    truth = np.asarray(truth, dtype=float)
    estimate = np.asarray(estimate, dtype=float)
    ss_res = float(np.sum((truth - estimate) ** 2))
    ss_tot = float(np.sum((truth - truth.mean()) ** 2))
    if ss_tot == 0.0:
        return float("nan")
    return 1.0 - ss_res / ss_tot


def rmse(truth, estimate) -> float:
    truth = np.asarray(truth, dtype=float)
    estimate = np.asarray(estimate, dtype=float)
    return float(np.sqrt(np.mean((truth - estimate) ** 2)))


def nrmse(truth, estimate) -> float:
    """RMSE divided by the (population) standard deviation of the truth."""
    std = float(np.std(np.asarray(truth, dtype=float)))
    if std == 0.0:
        return float("nan")
    return rmse(truth, estimate) / std


def force_metrics(truth: dict, estimate: dict, prefix: str, valid=None) -> dict[str, float]:
    """``{prefix}/{X,Y,N}/{r2,nrmse}`` for mappings force name -> array (n,), on the samples where the estimate
    exists (a fixed-lag estimator has none yet for the last lag seconds of a record: NaN there).

    ``valid`` (n,) bool (a forward filter's flags, false while it warms up: pine.ekf.warmup): ``r2``, ``nrmse``
    are over the valid samples (the headline), and ``r2_all``, ``nrmse_all`` over every sample beside them."""
    out = {}
    keep = np.ones(len(np.asarray(truth[FORCES[0]])), bool) if valid is None else np.asarray(valid, bool)
    for f in FORCES:
        t, e = np.asarray(truth[f], dtype=float), np.asarray(estimate[f], dtype=float)
        rows = np.isfinite(e)
        out[f"{prefix}/{f}/r2"] = r2_score(t[rows & keep], e[rows & keep]) if (rows & keep).any() else np.nan
        out[f"{prefix}/{f}/nrmse"] = nrmse(t[rows & keep], e[rows & keep]) if (rows & keep).any() else np.nan
        if valid is not None:
            out[f"{prefix}/{f}/r2_all"] = r2_score(t[rows], e[rows])
            out[f"{prefix}/{f}/nrmse_all"] = nrmse(t[rows], e[rows])
    return out
