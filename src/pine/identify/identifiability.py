"""What the data decided: condition number, variance inflation, the share of each coefficient the data (not the
prior) determined, the bootstrap correlations, and which of the undetermined ones a prediction depends on.

The data share of a parameter is the diagonal of the resolution matrix of the regularised least squares,
``(G + lam P)^-1 G`` with G the data's information (the weighted residual's Jacobian, J^T J / T) and P the prior's
precision (S^2): 1 where the data alone fixes the parameter, 0 where the prior does (e.g. Menke, *Geophysical
Data Analysis*, the model resolution matrix). A parameter a prediction depends on moves that prediction's forces
(its regressor column times its value, along the predicted maneuver) by more than ``tol`` of their RMS.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pine.identify.regression import Problem, Solution
from pine.identify.regressors import parameter_values, regressors
from pine.schema import FORCES

# a parameter the data decides less than this share of, or whose variance inflation exceeds VIF_LIMIT (its
# column nearly lies in the span of the others), is "not separated by the data"
UNDETERMINED = 0.5
VIF_LIMIT = 1e6
NULL_SPACE = 1e-12


@dataclass
class Identifiability:
    """``table``: one row per free parameter (parameter, vif: of the unregularised normal equations, vif_resolved:
    the same within the directions the data resolves, data_share, prior, identified, moved: the relative move
    from the prior); ``correlation``: the bootstrap correlation matrix (parameters x parameters; empty
    without a bootstrap); ``condition_number``: of the column-scaled information matrix."""

    table: pd.DataFrame
    correlation: pd.DataFrame
    condition_number: float

    def undetermined(self, share: float = UNDETERMINED, vif: float = VIF_LIMIT) -> list[str]:
        """The parameters the data did not separate: decided less than ``share`` by the data (the prior did the
        rest), or inflated above ``vif`` within the directions the data resolves."""
        t = self.table
        return t.loc[(t["data_share"] < share) | (t["vif_resolved"] > vif), "parameter"].tolist()


def identifiability(P: Problem, sol: Solution, draws: np.ndarray | None, vif: dict) -> Identifiability:
    """The report of one identification (``draws``: the bootstrap's parameter vectors, (refits, k + q) or None)."""
    J, _ = P.jacobian(sol)
    T = P.R.y.shape[1]
    G = J.T @ J / T
    prior_precision = np.concatenate([P.S**2, P.S_eta**2])
    resolution = np.linalg.solve(G + sol.lam * np.diag(prior_precision), G)
    d = np.sqrt(np.maximum(np.diag(G), 1e-300))
    eig, V = np.linalg.eigh(G / np.outer(d, d))
    cond = float(eig[-1] / max(eig[0], 1e-300))
    # variance inflation within the directions the data resolves at all (eigenvalues above NULL_SPACE of the
    # largest): an exact null direction is the prior's (the data share says so) and would inflate every
    # parameter with a round-off loading on it
    kept = eig > NULL_SPACE * eig[-1]
    separation = np.sum(V[:, kept] ** 2 / eig[kept][None, :], axis=1)
    names = [*P.linear, *P.inflow]
    values = np.concatenate([sol.theta, sol.eta])
    p0 = np.concatenate([P.theta0, P.eta0])
    moved = np.where(np.abs(p0) > 0, (values - p0) / np.maximum(np.abs(p0), 1e-300), np.nan)
    table = pd.DataFrame(
        {
            "parameter": names,
            "vif": [vif.get(n, math.nan) for n in names],
            "vif_resolved": separation,
            "data_share": np.clip(np.diag(resolution), 0.0, 1.0),
            "prior": p0,
            "identified": values,
            "moved": moved,
        }
    )
    if draws is not None and len(draws) > 2:
        spread = draws.std(axis=0)
        ok = spread > 0
        corr = np.full((len(names), len(names)), np.nan)
        corr[np.ix_(ok, ok)] = np.corrcoef(draws[:, ok], rowvar=False)
        correlation = pd.DataFrame(corr, index=names, columns=names)
    else:
        correlation = pd.DataFrame()
    return Identifiability(table, correlation, cond)


def dependence(
    coefficients: dict, parameters, ship, t, u, v, r, delta, n, tol: float = 0.01
) -> dict[str, float]:
    """{parameter: share} of the linear ``parameters`` a maneuver's forces depend on under the model of
    ``coefficients`` (a complete MMG set): the RMS of the parameter's column times its value along the maneuver
    (t [s], u, v [m/s], r [rad/s], delta [rad], n [rps], (T,) each) relative to the RMS of the model's forces
    there, the largest over the three equations; only shares above ``tol``."""
    values = parameter_values(coefficients, ship.L)
    zeros = np.zeros_like(np.asarray(u, dtype=float))
    R = regressors(ship, coefficients, t, u, v, r, delta, n, dict.fromkeys(FORCES, zeros))
    total = (
        np.sqrt(np.mean(R.held_part({k: values[k] for k in R.columns if k in values}) ** 2, axis=1)) + 1e-12
    )
    out = {}
    for name in parameters:
        if name not in R.columns:
            continue
        share = float(np.max(np.sqrt(np.mean((values[name] * R.columns[name]) ** 2, axis=1)) / total))
        if share > tol:
            out[name] = share
    return out


def warning(report: Identifiability, depends: dict[str, float], maneuver: str) -> str | None:
    """One line naming the parameters the data could not separate that the prediction of ``maneuver`` depends on,
    or None when there are none."""
    table = report.table.set_index("parameter")
    weak = [p for p in report.undetermined() if p in depends]
    if not weak:
        return None
    shown = ", ".join(
        f"{p} (data share {table.loc[p, 'data_share']:.2f}, VIF {table.loc[p, 'vif_resolved']:.0e})"
        for p in weak
    )
    return (
        f"identify: the training runs cannot separate {shown}: the prior decided them, and the {maneuver} "
        "prediction depends on them; add a maneuver that excites them (e.g. a turning circle for the cubic terms)"
    )
