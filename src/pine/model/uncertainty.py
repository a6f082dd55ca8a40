"""The uncertainty of PINE's estimates: a standard deviation per force beside each estimate (``model.uncertainty``).

``variance`` (default): a variance head fitted after training on the validation split, where the network has
not been fitted. For force f its variance is

    sigma_f^2(x) = exp(a_f) (1 + w_f . |z|)^2 + s_label,f^2,          w_f = softplus(b_f) >= 0,

with z the standardized input features (the model's own normalization): the error grows with how far the
inputs are from their mean (large rates and forces: the transients where a causal estimate errs most, and
inputs beyond the training range), never below exp(a_f). (a_f, b_f) minimise the Gaussian negative
log-likelihood of the residuals of the validation split against its pseudo-labels (the L_d labels, or the
eq. 1-3 targets when lambda_d = 0). The labels are estimates too: ``s_label,f`` is their own standard deviation
(the EKF or RTS covariance column ``X_ekf_std`` ... of the labelled table, its RMS over the validation split),
added because the residual against a label misses the label's error against the truth. No ground truth is
used, so the same fit runs on a voyage log.

Chosen by measurement against an ensemble: members of a full-batch linear or small network trained from other
seeds agree to within a few per cent of their error (they fit the same labels), so their spread says little
about the error; the variance head is one small fit and adds no cost to a stream (README "Real-time PINE").
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pine.schema import FORCES, STD

KINDS = ("variance", "none")


def _softplus(b: np.ndarray) -> np.ndarray:
    return np.logaddexp(0.0, b)


class VarianceHead:
    """sigma_f(x) per force from the standardized features; plain data (``to_dict`` / ``from_dict``)."""

    def __init__(self, a: np.ndarray, b: np.ndarray, label_std: np.ndarray):
        self.a = np.asarray(a, dtype=float)  # (3,)
        self.b = np.asarray(b, dtype=float)  # (3, k)
        self.label_std = np.asarray(label_std, dtype=float)  # (3,) [N, N, N m]

    @classmethod
    def fit(cls, z: np.ndarray, residual: np.ndarray, label_std: np.ndarray) -> VarianceHead:
        """Fit on standardized features ``z`` (n, k) and residuals (n, 3) [SI] of the validation split."""
        from scipy.optimize import minimize
        from scipy.special import expit

        g = np.abs(np.asarray(z, dtype=float))
        a_all, b_all = [], []
        for i in range(3):
            r2 = np.asarray(residual[:, i], dtype=float) ** 2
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
            a_all.append(p[0] + np.log(scale))
            b_all.append(p[1:])
        return cls(np.array(a_all), np.array(b_all), label_std)

    def std(self, z: np.ndarray) -> np.ndarray:
        """(n, 3) standard deviation [N, N, N m] for standardized features ``z`` (n, k); NaN rows stay NaN."""
        g = np.abs(np.asarray(z, dtype=float))
        lin = 1.0 + g @ _softplus(self.b).T  # (n, 3)
        var = np.exp(self.a) * lin * lin + self.label_std**2
        return np.sqrt(var)

    def to_dict(self) -> dict:
        return {
            "kind": "variance",
            "a": self.a.tolist(),
            "b": self.b.tolist(),
            "label_std": self.label_std.tolist(),
        }

    @classmethod
    def from_dict(cls, d: Mapping | None) -> VarianceHead | None:
        if not d:
            return None
        return cls(np.asarray(d["a"]), np.asarray(d["b"]), np.asarray(d["label_std"]))


def label_std(table, lambda_d: float) -> np.ndarray:
    """(3,) RMS over ``table`` of the pseudo-labels' own standard deviation (columns X_ekf_std ... when the
    labelled table carries them, else 0): the labels' error the residuals cannot see."""
    from pine.schema import EKF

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
