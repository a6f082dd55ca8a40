"""Least squares toward a prior: the linear MMG parameters in closed form, the rudder inflow by variable projection,
the regularisation strength by validation on a held-out part of the run, uncertainty by a segment bootstrap.

The objective, over the equations e = X, Y, N (weights w_e = 1 / RMS of the labels of e) and T samples:

    J(theta, eta) = sum_e w_e^2 |y_e - A_e(eta) theta - h_e(eta)|^2 / T
                    + lam (|S (theta - theta_0)|^2 + |S_eta (eta - eta_0)|^2)

theta: the linear parameters (hull coefficients, rudder products, thrust factor, see :mod:`.regressors`), eta:
the inflow coefficients that enter the rudder and thrust columns nonlinearly (flow straightening, wake); h: the
held parameters' part. S and S_eta scale each parameter by the RMS force change it makes (its column, or the
derivative of the prior model's forces by it), so lam weighs every parameter alike, in units of the normalized
force. For a given eta, theta is a ridge solution; eta is found by ``scipy.optimize.least_squares`` on that
profile (variable projection), on the samples of every ``stride``-th step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import least_squares

from pine.identify.regressors import Regressors, coefficients_from, parameter_values

# physical range of each inflow coefficient the search may move (prime units where they have one)
INFLOW_BOUNDS = {
    "gamma_R_minus": (0.0, 1.5),
    "gamma_R_plus": (0.0, 1.5),
    "l_R": (-2.0, 0.0),
    "kappa": (0.05, 1.5),
    "epsilon": (0.3, 2.0),
    "w_P0": (0.0, 0.7),
    "C1": (0.1, 10.0),
    "C2_plus": (0.5, 3.0),
    "C2_minus": (0.5, 3.0),
    "x_P": (-0.7, -0.3),
}


class NotIdentifiable(ValueError):
    """The run does not excite some free parameters: their columns lie in the span of the others."""

    def __init__(self, names: list[str], detail: str):
        super().__init__(detail)
        self.names = names


@dataclass
class Solution:
    """``theta`` (k,) in the order of ``linear``, ``eta`` (q,) in the order of ``inflow``; ``lam``."""

    theta: np.ndarray
    eta: np.ndarray
    lam: float


@dataclass
class Problem:
    """One regression: the run's regressors ``R``, the complete ``prior`` coefficient set, the free ``linear``
    parameters and ``inflow`` coefficients."""

    R: Regressors
    prior: dict
    linear: list[str]
    inflow: list[str]
    weights: np.ndarray = field(init=False)
    theta0: np.ndarray = field(init=False)
    eta0: np.ndarray = field(init=False)
    S: np.ndarray = field(init=False)
    S_eta: np.ndarray = field(init=False)
    # the last solution's (J, r): the VIF, the bootstrap and the identifiability report all need them
    _jacobian_of: tuple = field(init=False, default=(None, None, None), repr=False)

    def __post_init__(self):
        values = parameter_values(self.prior, self.R.ship.L)
        self.held_values = {k: v for k, v in values.items() if k not in self.linear}
        self.theta0 = np.array([values[k] for k in self.linear])
        self.eta0 = np.array([float(self.prior[k]) for k in self.inflow])
        self.weights = 1.0 / np.maximum(np.sqrt(np.mean(self.R.y**2, axis=1)), 1e-12)
        A = self.R.design(self.linear) * self.weights[:, None, None]
        self.S = np.maximum(np.sqrt(np.einsum("etk,etk->k", A, A) / self.R.y.shape[1]), 1e-12)
        self.S_eta = self._eta_scale()

    # --- the pieces of the objective ---------------------------------------------------------------
    def _system(self, R: Regressors, eta) -> tuple[np.ndarray, np.ndarray]:
        """(target (3, n), design (3, n, k)), both weighted, for inflow ``eta``."""
        if self.inflow:
            R = R.with_inflow({**self.prior, **dict(zip(self.inflow, eta))})
        w = self.weights
        return (R.y - R.held_part(self.held_values)) * w[:, None], R.design(self.linear) * w[:, None, None]

    def _eta_scale(self) -> np.ndarray:
        """RMS change of the weighted prior-model forces per unit change of each inflow coefficient."""
        out = []
        for i in range(len(self.inflow)):
            h = 1e-4 * max(abs(self.eta0[i]), 0.1)
            step = np.eye(len(self.inflow))[i] * h
            (yp, Ap), (ym, Am) = (
                self._system(self.R, self.eta0 + step),
                self._system(self.R, self.eta0 - step),
            )
            d = ((yp - Ap @ self.theta0) - (ym - Am @ self.theta0)) / (2 * h)
            out.append(math.sqrt(float(np.mean(np.sum(d * d, axis=0)))))
        return np.maximum(np.array(out), 1e-12)

    def ridge(self, y: np.ndarray, A: np.ndarray, lam: float) -> np.ndarray:
        """theta minimising the data term of (y, A) + lam |S (theta - theta0)|^2."""
        n = y.shape[1]
        G = np.einsum("etk,etj->kj", A, A) / n + lam * np.diag(self.S**2)
        g = np.einsum("etk,et->k", A, y) / n + lam * self.S**2 * self.theta0
        return np.linalg.solve(G, g)

    def _profile(self, R: Regressors, lam: float):
        """The residual vector of the objective as a function of eta (theta solved inside) for least_squares."""
        n = R.y.shape[1]

        def residual(eta):
            y, A = self._system(R, eta)
            theta = self.ridge(y, A, lam)
            data = (y - A @ theta).ravel() / math.sqrt(n)
            return np.concatenate(
                [
                    data,
                    math.sqrt(lam) * self.S * (theta - self.theta0),
                    math.sqrt(lam) * self.S_eta * (eta - self.eta0),
                ]
            )

        return residual

    # --- fitting --------------------------------------------------------------------------------------
    def fit(self, lam: float, rows=None, stride: int = 1, eta_start=None) -> Solution:
        """The minimiser on ``rows`` (default all): eta searched on every ``stride``-th of those rows, theta then
        solved on all of them."""
        R = self.R if rows is None else self.R.rows(rows)
        eta = self.eta0.copy() if eta_start is None else np.asarray(eta_start, dtype=float)
        if self.inflow:
            lo, hi = (np.array([INFLOW_BOUNDS[k][j] for k in self.inflow]) for j in (0, 1))
            search = R.rows(np.arange(0, R.y.shape[1], max(1, stride)))
            sol = least_squares(
                self._profile(search, lam),
                np.clip(eta, lo + 1e-9, hi - 1e-9),
                bounds=(lo, hi),
                x_scale=1.0 / self.S_eta,
                diff_step=1e-4,
            )
            eta = sol.x
        y, A = self._system(R, eta)
        return Solution(self.ridge(y, A, lam), eta, lam)

    def error(self, sol: Solution, rows) -> float:
        """Weighted RMS force error of ``sol`` on ``rows`` (the data term's square root)."""
        y, A = self._system(self.R.rows(rows), sol.eta)
        return math.sqrt(float(np.mean(np.sum((y - A @ sol.theta) ** 2, axis=0))))

    def choose(
        self, lambdas, val_fraction: float, stride: int, score=None, split=None
    ) -> tuple[Solution, dict[float, float]]:
        """lam with the smallest error on the held-out rows when fitted on the others; then the fit with that lam
        on every row. ``split``: (train rows, validation rows), default the last ``val_fraction`` of the run held
        out. The error is :meth:`error` (the force error), or ``score(solution, val_rows)`` when given (``inf``:
        unusable). Returns (solution, {lam: validation error})."""
        if split is None:
            T = self.R.y.shape[1]
            cut = int(round(T * (1.0 - val_fraction)))
            split = (np.arange(cut), np.arange(cut, T))
        train, val = split
        errors, eta = {}, None
        for lam in sorted(lambdas):
            sol = self.fit(lam, train, stride, eta)
            errors[float(lam)] = self.error(sol, val) if score is None else float(score(sol, val))
            eta = sol.eta
        best = min(errors, key=errors.get)
        return self.fit(best, None, stride, None), errors

    def coefficients(self, sol: Solution) -> dict[str, float]:
        """The complete coefficient set of ``sol`` (prior values where nothing was identified)."""
        theta = dict(zip(self.linear, sol.theta))
        return {
            **self.prior,
            **dict(zip(self.inflow, map(float, sol.eta))),
            **coefficients_from(theta, self.prior),
        }

    # --- what the run determines -----------------------------------------------------------------------
    def jacobian(self, sol: Solution) -> tuple[np.ndarray, np.ndarray]:
        """(J (3T, k + q), r (3T,)): the weighted residual's Jacobian in (theta, eta) and the residual at ``sol``
        (computed once per solution: 1 + 2q evaluations of the regressors)."""
        if self._jacobian_of[0] is sol:
            return self._jacobian_of[1], self._jacobian_of[2]
        J, r = self._jacobian(sol)
        self._jacobian_of = (sol, J, r)
        return J, r

    def _jacobian(self, sol: Solution) -> tuple[np.ndarray, np.ndarray]:
        y, A = self._system(self.R, sol.eta)
        r = (y - A @ sol.theta).reshape(-1)
        cols = [A.reshape(-1, len(self.linear))]
        for i in range(len(self.inflow)):
            h = 1e-5 * max(abs(sol.eta[i]), 0.1)
            step = np.eye(len(self.inflow))[i] * h
            (yp, Ap), (ym, Am) = self._system(self.R, sol.eta + step), self._system(self.R, sol.eta - step)
            cols.append(-(((yp - Ap @ sol.theta) - (ym - Am @ sol.theta)) / (2 * h)).reshape(-1, 1))
        return np.hstack(cols), r

    def excitation(self, sol: Solution, max_vif: float) -> dict[str, float]:
        """Variance inflation factor of every free parameter (1 / (1 - R^2) of its column on the others, from the
        unregularised normal equations); raises NotIdentifiable naming those above ``max_vif``."""
        J, _ = self.jacobian(sol)
        names = [*self.linear, *self.inflow]
        G = J.T @ J
        d = np.sqrt(np.maximum(np.diag(G), 1e-300))
        C = G / np.outer(d, d)
        w, V = np.linalg.eigh(C)
        # diag(C^-1): a zero eigenvalue inflates only the parameters its eigenvector holds
        vif = np.sum(np.where(V**2 > 1e-24, V**2 / np.maximum(w, 1e-300)[None, :], 0.0), axis=1)
        out = dict(zip(names, map(float, vif)))
        bad = [n for n, v in out.items() if v > max_vif]
        if bad:
            raise NotIdentifiable(bad, f"variance inflation {', '.join(f'{n} {out[n]:.1e}' for n in bad)}")
        return out

    def bootstrap(self, sol: Solution, segments: list[np.ndarray], refits: int, seed: int) -> np.ndarray:
        """(refits, k + q) parameter vectors refitted on resampled ``segments`` (sample index arrays, drawn with
        replacement): one Gauss-Newton step of the regularised objective from ``sol`` on the resampled rows,
        exact for theta (the objective is quadratic in it) and first order in eta."""
        J, r = self.jacobian(sol)
        k = J.shape[1]
        T = self.R.y.shape[1]
        rows_of = [np.concatenate([s + e * T for e in range(3)]) for s in segments]
        G_s = np.stack([J[i].T @ J[i] for i in rows_of])
        g_s = np.stack([J[i].T @ r[i] for i in rows_of])
        n_s = np.array([len(s) for s in segments], dtype=float)
        P = np.concatenate([self.S**2, self.S_eta**2])
        p_hat = np.concatenate([sol.theta, sol.eta])
        p0 = np.concatenate([self.theta0, self.eta0])
        rng = np.random.default_rng(seed)
        out = np.empty((refits, k))
        for b in range(refits):
            c = rng.multinomial(len(segments), np.full(len(segments), 1.0 / len(segments))).astype(float)
            n = float(c @ n_s)
            G = np.tensordot(c, G_s, 1) / n + sol.lam * np.diag(P)
            g = np.tensordot(c, g_s, 1) / n - sol.lam * P * (p_hat - p0)
            out[b] = p_hat + np.linalg.solve(G, g)
        if self.inflow:
            lo, hi = (np.array([INFLOW_BOUNDS[n][j] for n in self.inflow]) for j in (0, 1))
            out[:, len(self.linear) :] = np.clip(out[:, len(self.linear) :], lo, hi)
        return out

    def coefficients_of(self, p: np.ndarray) -> dict[str, float]:
        """The identified coefficients of a parameter vector (theta then eta), as :meth:`coefficients`."""
        k = len(self.linear)
        return self.coefficients(Solution(p[:k], p[k:], 0.0))


def segments_of(delta: np.ndarray, min_segments: int, block: int) -> list[np.ndarray]:
    """Sample index arrays of the run's maneuver segments: from one rudder reversal (a zero crossing of delta) to
    the next; fewer than ``min_segments`` of them (a turning circle, a straight run): blocks of ``block`` samples."""
    T = len(delta)
    cuts = np.flatnonzero(np.sign(delta[1:]) * np.sign(delta[:-1]) < 0) + 1
    edges = [0, *cuts.tolist(), T]
    if len(edges) - 1 < min_segments:
        edges = [*range(0, T, max(1, block)), T]
        edges = sorted(set(edges))
    return [np.arange(a, b) for a, b in zip(edges[:-1], edges[1:]) if b > a]
