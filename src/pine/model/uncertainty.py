"""The uncertainty of PINE's estimates: a standard deviation per force beside each estimate (``model.uncertainty``).

``variance`` (default): a variance head fitted after training on held-out residuals (see Calibration). For
force f its variance is

    sigma_f^2 = c_f^2 exp(a_f) v_f (1 + w_f . |z|)^2 + s_label,f^2,          w_f = softplus(b_f) >= 0,

with z the current state the estimate comes from, standardized by its mean and spread on the calibration
data (kept in the head): for PINE the newest sample of each input channel (a window model's in-model filter
state X, Y, N and their rates at t; a pointwise model's features), for a Kalman estimate its forward filter's
force chain at t. The error grows with the size and the rate of the forces (the transients at a rudder
reversal, where a causal estimate errs most, and a larger maneuver than the training one), never below
c_f^2 exp(a_f) v_f; v_f = 1 for PINE, the filter's variance (the diagonal of P) for a Kalman estimate. (a_f,
b_f) minimise the Gaussian negative log-likelihood of the residuals against the pseudo-labels (the L_d labels,
or the eq. 1-3 targets when lambda_d = 0). The labels are estimates too: ``s_label,f`` is their own standard
deviation (the EKF or RTS covariance column ``X_ekf_std`` ... of the labelled table, its RMS over the
calibration data), added because the residual against a label misses the label's error against the truth (for
a label that is the optimal smoother of all the data, the residual is orthogonal to the label's error, so the
variances add). No ground truth is used, so the same fit runs on a voyage log.

Chosen by measurement (README "Real-time PINE"): against an ensemble (members of a full-batch linear or small
network trained from other seeds agree to within a few per cent of their error: they fit the same labels), and
against a head on every input feature of the window (90 for a 5 s lag: too wide on the 20/20 zigzag), on the
estimates X, Y, N alone (no rates: too narrow for the EKF's X) and a constant variance (too narrow on X and N
at the rudder reversals). It adds no cost to a stream.

Calibration (:func:`band_scale`): the NLL fit matches the mean square of the residuals, not the 95 % band of
heavy-tailed ones, so each force's head part is then multiplied by the scale c_f that makes the nominal band
cover 95 % of the calibration residuals (split-conformal: c_f = q_0.95(|r| / sigma_head) / 1.96). The
calibration residuals are held out from the network that made them: cross-fitted over the whole training run
(``model.calibration_folds`` = k >= 2: each contiguous fold estimated by a network trained on the rest, a
guard of one window kept out; the real-time experiments), so they represent the whole run rather than its
last quarter, or the validation split's (``model.calibration_folds=0``, the default of the pointwise recipes:
no extra trainings). The same head, with the filter's own variance as its base (``base_var``), calibrates the
forward EKF and the fixed-lag smoother on the training run's residuals against its RTS smoother
(:class:`pine.tradeoff.KalmanCalibration`). The numbers live in the head (``to_dict``), so the model file, the
stream, the served model and the metrics (:meth:`VarianceHead.metrics`) read one set.
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pine.errors import ConfigError
from pine.schema import EKF, FORCES, STD

KINDS = ("variance", "none")


def _softplus(b: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, b)


class VarianceHead:
    """sigma_f per force from the state x (n, k) an estimate comes from; plain data (``to_dict``, ``from_dict``)."""

    def __init__(
        self,
        a: np.ndarray,
        b: np.ndarray,
        label_std: np.ndarray,
        scale: np.ndarray | None = None,
        mean: np.ndarray | None = None,
        spread: np.ndarray | None = None,
    ):
        self.a = np.asarray(a, dtype=float)  # (3,)
        self.b = np.asarray(b, dtype=float)  # (3, k)
        self.label_std = np.asarray(label_std, dtype=float)  # (3,) [N, N, N m]
        self.scale = np.ones(3) if scale is None else np.asarray(scale, dtype=float)  # (3,) c_f
        k = self.b.shape[1]
        self.mean = np.zeros(k) if mean is None else np.asarray(mean, dtype=float)  # (k,) of the state
        self.spread = np.ones(k) if spread is None else np.asarray(spread, dtype=float)  # (k,) its std

    def _g(self, state: np.ndarray) -> np.ndarray:
        return np.abs((np.asarray(state, dtype=float) - self.mean) / self.spread)

    @classmethod
    def fit(
        cls,
        state: np.ndarray,
        residual: np.ndarray,
        label_std: np.ndarray,
        base_var: np.ndarray | None = None,
    ) -> VarianceHead:
        """Fit on the ``state`` (n, k) of held-out estimates and their ``residual`` (n, 3) against the labels
        [SI] (``base_var`` (n, 3): the variance v_f the head multiplies, default 1), then the band scale c_f."""
        from scipy.optimize import minimize
        from scipy.special import expit

        state = np.asarray(state, dtype=float)
        spread = state.std(axis=0)
        k = state.shape[1]
        head = cls(
            np.zeros(3),
            np.zeros((3, k)),
            label_std,
            None,
            state.mean(axis=0),
            # a channel constant in calibration (n in a zigzag) but for rounding: its spread is no scale
            np.where(spread > 1e-9 * np.maximum(1.0, np.abs(state.mean(axis=0))), spread, 1.0),
        )
        g = head._g(state)
        v = np.ones_like(residual, dtype=float) if base_var is None else np.asarray(base_var, dtype=float)
        for i in range(3):
            r2 = np.asarray(residual[:, i], dtype=float) ** 2 / v[:, i]
            scale = float(np.mean(r2)) or 1.0
            r2n = r2 / scale  # in units of the mean square: the optimizer sees O(1) numbers

            def nll(p, r2n=r2n):
                w = _softplus(p[1:])
                lin = 1.0 + g @ w
                # clipped: a line-search step far out must neither under- nor overflow
                s2 = np.exp(np.clip(p[0] + 2.0 * np.log(lin), -30.0, 30.0))
                f = np.mean(np.log(s2) + r2n / s2)
                d_s2 = (1.0 / s2 - r2n / (s2 * s2)) / len(r2n)  # df / d s2, per sample
                grad_a = float(np.sum(d_s2 * s2))
                grad_w = (d_s2 * 2.0 * s2 / lin) @ g
                return f, np.concatenate([[grad_a], grad_w * expit(p[1:])])

            p0 = np.concatenate([[0.0], np.full(g.shape[1], -8.0)])
            p = minimize(nll, p0, jac=True, method="L-BFGS-B").x
            head.a[i], head.b[i] = p[0] + np.log(scale), p[1:]
        head.scale = band_scale(residual, np.sqrt(head.head_var(state, base_var)))
        return head

    def head_var(self, state: np.ndarray, base_var: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) the head part exp(a_f) v_f (1 + w_f . |z|)^2, before the band scale and the label term."""
        lin = 1.0 + self._g(state) @ _softplus(self.b).T  # (n, 3)
        var = np.exp(self.a) * lin * lin
        return var if base_var is None else var * base_var

    def std(self, state: np.ndarray, base_var: np.ndarray | None = None) -> np.ndarray:
        """(n, 3) standard deviation [N, N, N m] of the estimates made from ``state`` (n, k); NaN rows stay NaN."""
        return np.sqrt(self.scale**2 * self.head_var(state, base_var) + self.label_std**2)

    def to_dict(self) -> dict:
        return {
            "kind": "variance",
            "on": "state",
            **{k: getattr(self, k).tolist() for k in ("a", "b", "label_std", "scale", "mean", "spread")},
        }

    @classmethod
    def from_dict(cls, d: Mapping | None) -> VarianceHead | None:
        if not d:
            return None
        if d.get("on") != "state":
            raise ConfigError(
                "the model's variance head is of an earlier format (on the input features): retrain the model"
            )
        return cls(
            *(np.asarray(d[k], dtype=float) for k in ("a", "b", "label_std", "scale", "mean", "spread"))
        )

    def metrics(self, prefix: str) -> dict[str, float]:
        """``{prefix}/{force}/band_scale`` and ``/label_std``: the calibration's numbers, for metrics.json."""
        out = {}
        for i, f in enumerate(FORCES):
            out[f"{prefix}/{f}/band_scale"] = float(self.scale[i])
            out[f"{prefix}/{f}/label_std"] = float(self.label_std[i])
        return out


def band_scale(residual: np.ndarray, std: np.ndarray, level: float = 0.95) -> np.ndarray:
    """(3,) c_f = q_level(|r_f| / std_f) / z_level: the factor on ``std`` (n, 3) whose nominal band covers
    ``level`` of the held-out ``residual`` (n, 3) (split-conformal; finite rows only)."""
    from scipy.stats import norm

    z = float(norm.ppf(0.5 + level / 2.0))
    out = np.ones(3)
    for i in range(3):
        u = np.abs(np.asarray(residual[:, i], dtype=float)) / np.asarray(std[:, i], dtype=float)
        u = u[np.isfinite(u)]
        if len(u):
            out[i] = float(np.quantile(u, level)) / z
    return out


def label_std(table, lambda_d: float) -> np.ndarray:
    """(3,) RMS over ``table`` of the pseudo-labels' own standard deviation (columns X_ekf_std ... when the
    labelled table carries them, else 0): the labels' error the residuals cannot see."""
    cols = [f + EKF + STD for f in FORCES]
    if lambda_d <= 0 or not all(c in table.columns for c in cols):
        return np.zeros(3)
    return np.array([float(np.sqrt(np.nanmean(table[c].to_numpy(float) ** 2))) for c in cols])


def coverage(truth: np.ndarray, estimate: np.ndarray, std: np.ndarray, z: float = 1.959964) -> float:
    """Share of samples whose truth lies in estimate +- z std (z = 1.96: the nominal 95 % band)."""
    ok = np.isfinite(truth) & np.isfinite(estimate) & np.isfinite(std)
    if not ok.any():
        return float("nan")
    return float(np.mean(np.abs(truth[ok] - estimate[ok]) <= z * std[ok]))
