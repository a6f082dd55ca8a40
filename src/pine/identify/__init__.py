"""Maneuvering-model identification (``pine identify``): the MMG coefficients of a ship from a run's states, rudder,
revolutions and force labels, by least squares toward a prior, with bootstrap intervals over maneuver segments.

:func:`identify` is the whole regression of one run: the prior (:func:`prior_coefficients`; ``empirical`` reads
the main particulars only, never the ship config's ``mmg`` block), the labelled run (:func:`labelled_run`), the
regressors (:mod:`.regressors`), the fit with its regularisation chosen on a held-out part of the run and the
inflow searched (:mod:`.regression`), the excitation check, the segment bootstrap. The predictions of the
validation maneuvers are :mod:`.predict`. No MLflow calls here.

Added masses are held by default: the labels are eq. 1-3, i.e. m times the acceleration, so (m + m_x, m + m_y,
I_zz + J_z) and the force polynomial share one scale per equation that no run determines; the prediction
depends on their ratio only, so an added-mass error is mostly absorbed by the identified forces.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pine.config import typed
from pine.config.identify import IdentifyConfig
from pine.errors import ConfigError, InputError
from pine.identify.empirical import empirical_coefficients
from pine.identify.identifiability import Identifiability, identifiability
from pine.identify.predict import predict_history
from pine.identify.regression import INFLOW_BOUNDS, NotIdentifiable, Problem, Solution, segments_of
from pine.identify.regressors import (
    ADDED_MASSES,
    GROUPS,
    HULL,
    RUDDER,
    RUDDER_PRODUCTS,
    THRUST_FACTOR,
    linear_parameters,
    parameter_values,
    regressors,
    with_coefficients,
)
from pine.schema import EKF, FORCES, PINE, PROPELLER, RTS, TIME, TRUE, VELOCITIES
from pine.schema import RUDDER as DELTA
from pine.ship import MMGCoefficients, Ship
from pine.simulator.mmg import MMGModel

log = logging.getLogger("pine.identify")

LABELS = {"rts": RTS, "ekf": EKF, "pine": PINE, "truth": ""}  # label source -> force column suffix
PRIORS = ("empirical", "zero", "config")
SELECT = ("force", "prediction")  # how the regularisation strength is chosen (identify.select)
RUDDER_MODELS = ("fitted", "semi_empirical")  # identify.rudder
# the inflow coefficients of the rudder model (held with identify.rudder=semi_empirical); the wake stays free
RUDDER_INFLOW = tuple(k for k in INFLOW_BOUNDS if k not in ("w_P0", "x_P"))
NUMERIC = tuple(f.name for f in dataclasses.fields(MMGCoefficients) if f.name != "wake_model")


@dataclass
class Identified:
    """One identification: ``coefficients`` (every MMGCoefficients field), ``table`` (one row per coefficient:
    name, status identified|held, prior, identified, ci_low, ci_high, reference, rel_error_pct, source),
    ``metrics``, ``vif`` {parameter: variance inflation}, ``lambda_errors`` {lam: validation error},
    ``identifiability`` what the data decided (:mod:`.identifiability`)."""

    coefficients: dict
    table: pd.DataFrame
    metrics: dict
    vif: dict
    lambda_errors: dict
    ship: Ship
    identifiability: Identifiability | None = None

    def identified_ship(self) -> Ship:
        """The ship with the identified MMG set (what the predictions simulate)."""
        return with_coefficients(
            dataclasses.replace(self.ship, name=f"{self.ship.name}-identified"), self.coefficients
        )


def prior_coefficients(ship: Ship, prior: str) -> tuple[dict, dict, bool]:
    """(values, sources, zero_linear) of ``prior``: every MMGCoefficients field. ``empirical`` and ``zero`` use
    :func:`pine.identify.empirical.empirical_coefficients` (main particulars only); ``zero`` moves the linear
    parameters' prior to 0 (zero_linear True); ``config`` is the ship config's own mmg block."""
    if prior not in PRIORS:
        raise ConfigError(f"identify.prior={prior}: must be one of {', '.join(PRIORS)}")
    if prior == "config":
        values = dataclasses.asdict(ship.require_mmg())
        return values, dict.fromkeys(values, "ship config"), False
    emp = empirical_coefficients(ship)
    return {k: v for k, (v, _) in emp.items()}, {k: s for k, (_, s) in emp.items()}, prior == "zero"


def check_controls(table: pd.DataFrame, source: str) -> None:
    """InputError naming the rudder angle or the revolutions when the run lacks them."""
    if DELTA not in table.columns:
        raise InputError(
            source,
            "the rudder angle is missing: every free coefficient needs it (the labels hold the rudder force, "
            "which would go into the hull terms); without it nothing is identifiable",
            column=DELTA,
        )
    if PROPELLER not in table.columns:
        raise InputError(
            source,
            "the propeller revolutions [rps] are missing: the propeller terms (t_P) and the rudder inflow need "
            "them; without them nothing is identifiable",
            column=PROPELLER,
        )


def labelled_run(
    table: pd.DataFrame, labels: str, source: str, trim_s: float = 0.0
) -> tuple[np.ndarray, ...]:
    """(t, u, v, r, delta, n, X, Y, N) of a run for the label source ``labels``, ``trim_s`` seconds dropped at
    both ends: the forces ``X<suffix>``; the states u, v, r with the same suffix where the table has them (u_rts
    of the RTS smoother, u_true of the simulator for truth; PINE's labels go with the RTS states, the smoother's
    estimate that its labels were trained on), else the measured ones. Raises InputError naming a missing
    column or a non-finite value in the kept rows."""
    if labels not in LABELS:
        raise ConfigError(f"identify.labels={labels}: must be one of {', '.join(LABELS)}")
    suffix = LABELS[labels]
    check_controls(table, source)
    for f in FORCES:
        if f + suffix not in table.columns:
            how = {
                "rts": "ekf.smoother=rts",
                "ekf": "the EKF",
                "pine": "a PINE model's estimates",
                "truth": "a simulation",
            }
            raise InputError(
                source, f"identify.labels={labels} needs this force column ({how[labels]})", column=f + suffix
            )
    state_suffix = {"truth": TRUE, "pine": RTS}.get(labels, suffix)
    states = [table[c + state_suffix] if c + state_suffix in table.columns else table[c] for c in VELOCITIES]
    cols = [table[TIME], *states, table[DELTA], table[PROPELLER], *(table[f + suffix] for f in FORCES)]
    out = tuple(np.asarray(c, dtype=float) for c in cols)
    t = out[0]
    keep = (t >= t[0] + trim_s) & (t <= t[-1] - trim_s)  # a PINE history model has no estimate at row 0
    for name, a in zip((TIME, *VELOCITIES, DELTA, PROPELLER, *FORCES), out):
        bad = np.flatnonzero(~np.isfinite(a) & keep)
        if bad.size:
            raise InputError(
                source, f"{bad.size} non-finite values (first shown)", column=name, row=int(bad[0])
            )
    return tuple(a[keep] for a in out)


def free_parameters(cfg: IdentifyConfig) -> tuple[set[str], list[str]]:
    """(free coefficient names, inflow names) of the config; ConfigError names an unknown group or name."""
    unknown = [g for g in cfg.free if g not in GROUPS]
    if unknown:
        raise ConfigError(f"identify.free: unknown group {unknown[0]!r} (groups: {', '.join(GROUPS)})")
    bad = [k for k in cfg.inflow if k not in INFLOW_BOUNDS]
    if bad:
        raise ConfigError(
            f"identify.inflow: {bad[0]!r} is not an inflow coefficient ({', '.join(INFLOW_BOUNDS)})"
        )
    bad = [k for k in cfg.hold if k not in NUMERIC]
    if bad:
        raise ConfigError(f"identify.hold: {bad[0]!r} is not an MMG coefficient")
    free = {c for g in cfg.free for c in GROUPS[g]} - set(cfg.hold)
    if set(RUDDER) & set(cfg.hold):  # the three rudder products come together
        free -= set(RUDDER)
    return free, [k for k in cfg.inflow if k not in cfg.hold]


def _names_of(parameters) -> list[str]:
    """Coefficient names of regression parameters (a rudder product names the rudder coefficients)."""
    out: list[str] = []
    for p in parameters:
        names = list(RUDDER) if p in RUDDER_PRODUCTS else ["t_P"] if p == THRUST_FACTOR else [p]
        out += [n for n in names if n not in out]
    return out


@dataclass
class Runs:
    """Several labelled runs side by side, each filtered and labelled on its own: ``arrays`` (t, u, v, r, delta,
    n, X, Y, N) concatenated, (T,) each; ``bounds`` the [start, stop) sample range of each run in them;
    ``psi`` each run's heading [rad] (for open-loop scores), ``sources`` their names. Every column the
    regression uses is a pointwise function of one sample, so nothing crosses the seam between two runs."""

    arrays: tuple[np.ndarray, ...]
    bounds: list[tuple[int, int]]
    psi: list[np.ndarray]
    sources: list[str]

    def run(self, i: int) -> tuple[np.ndarray, ...]:
        """(t, u, v, r, psi, delta, n) of run ``i`` (the open-loop score's argument)."""
        a, b = self.bounds[i]
        t, u, v, r, delta, n = (x[a:b] for x in self.arrays[:6])
        return t, u, v, r, self.psi[i], delta, n

    def split(self, val_fraction: float) -> tuple[np.ndarray, np.ndarray]:
        """(train rows, validation rows): the last ``val_fraction`` of every run is held out."""
        train, val = [], []
        for a, b in self.bounds:
            cut = a + int(round((b - a) * (1.0 - val_fraction)))
            train.append(np.arange(a, cut))
            val.append(np.arange(cut, b))
        return np.concatenate(train), np.concatenate(val)


def as_runs(table, source: str = "<run>") -> list[tuple[pd.DataFrame, str]]:
    """``[(table, source), ...]`` of one table, or of a list of tables or ``(table, source)`` pairs."""
    if isinstance(table, pd.DataFrame):
        return [(table, source)]
    return [(r, f"<run {i}>") if isinstance(r, pd.DataFrame) else tuple(r) for i, r in enumerate(table)]


def labelled_runs(runs: list[tuple[pd.DataFrame, str]], labels: str, trim_s: float) -> Runs:
    """:func:`labelled_run` of each run (each checked on its own: columns, length, ahead revolutions), side by side."""
    parts, psi, bounds, start = [], [], [], 0
    for table, source in runs:
        arrays = labelled_run(table, labels, source, trim_s)
        t, n = arrays[0], arrays[5]
        if len(t) < 50:
            raise InputError(source, f"{len(t)} samples after trimming {trim_s:g} s at both ends: too short")
        if not np.all(n > 0):
            raise InputError(
                source,
                "propeller revolutions must be positive (ahead)",
                column=PROPELLER,
                row=int(np.argmin(n > 0)),
            )
        parts.append(arrays)
        psi.append(heading_of(table, labels, trim_s))
        bounds.append((start, start + len(t)))
        start += len(t)
    arrays = tuple(np.concatenate(cols) for cols in zip(*parts))
    return Runs(arrays, bounds, psi, [s for _, s in runs])


def rudder_held(cfg: IdentifyConfig) -> IdentifyConfig:
    """``identify.rudder=semi_empirical``: the rudder's coefficients and its inflow held at the prior (from the
    main particulars), only the hull (and what else ``free`` names) identified; ``fitted``: ``cfg`` itself."""
    if cfg.rudder not in RUDDER_MODELS:
        raise ConfigError(f"identify.rudder={cfg.rudder}: must be one of {', '.join(RUDDER_MODELS)}")
    if cfg.rudder == "fitted":
        return cfg
    return dataclasses.replace(
        cfg,
        free=[g for g in cfg.free if g != "rudder"],
        inflow=[k for k in cfg.inflow if k not in RUDDER_INFLOW],
    )


def identify(table, ship: Ship, cfg: IdentifyConfig | None = None, source: str = "<run>") -> Identified:
    """Identify the MMG coefficients of ``ship`` from one labelled run or several (``table``: a contract table with
    delta, n and the forces of ``cfg.labels``; or a list of tables or ``(table, source)`` pairs, each filtered on
    its own). The regression, the choice of the regularisation (on the last ``val_fraction`` of every run) and the
    bootstrap (segments of every run) use them all. ``ship.mmg``, when present, is only the reference the errors
    are measured against (and the prior with ``prior=config``). Raises InputError for missing columns or runs
    that do not excite a free coefficient."""
    cfg = rudder_held(typed(IdentifyConfig, cfg))
    runs = as_runs(table, source)
    prior, sources, zero_linear = prior_coefficients(ship, cfg.prior)
    free, inflow = free_parameters(cfg)
    data = labelled_runs(runs, cfg.labels, cfg.trim_s)
    where = ", ".join(data.sources)
    P = _problem(ship, prior, free, inflow, zero_linear, data, cfg, where)
    sol, errors = _choose(P, ship, data, cfg)
    vif = _excitation(P, sol, cfg, where)
    coefficients = P.coefficients(sol)
    identified = [*_names_of(P.linear), *inflow]
    draws = _bootstrap_draws(P, sol, data, cfg)
    intervals = _intervals(P, draws, identified)
    out = _coefficient_table(ship, prior, sources, coefficients, identified, inflow, intervals, zero_linear)
    metrics = {
        "fit/lambda": sol.lam,
        "fit/val_error": errors[sol.lam],
        **{f"fit/val_error/{lam:g}": e for lam, e in errors.items()},  # the selection curve
        "fit/samples": float(len(data.arrays[0])),
        "fit/runs": float(len(runs)),
        "fit/identified": float(len(identified)),
        "fit/max_vif": max(vif.values()) if vif else 0.0,
        **_force_fit(P, sol),
    }
    for row in out.itertuples():
        if row.status == "identified" and math.isfinite(row.rel_error_pct):
            metrics[f"coef/{row.name}/rel_error_pct"] = row.rel_error_pct
    report = identifiability(P, sol, draws, vif)
    metrics["fit/condition_number"] = report.condition_number
    return Identified(coefficients, out, metrics, vif, errors, ship, report)


def _problem(ship, prior, free, inflow, zero_linear, data: Runs, cfg: IdentifyConfig, where: str) -> Problem:
    """The regression of the stacked runs toward the prior; InputError naming the parameters no run excites."""
    R = regressors(ship, prior, *data.arrays[:6], dict(zip(FORCES, data.arrays[6:])))
    P = Problem(R, prior, linear_parameters(free), inflow)
    if zero_linear:
        P.theta0 = np.zeros_like(P.theta0)
    quiet = _unexcited(P, cfg.min_excitation)
    if quiet:
        names = _names_of(quiet)
        raise InputError(
            where,
            f"the run does not excite {', '.join(names)} (a change of the prior's size moves the forces by less "
            f"than {cfg.min_excitation:g} of their RMS): hold them (identify.hold=[{','.join(names)}]) or use a "
            "maneuver that moves them",
        )
    return P


def _choose(P: Problem, ship: Ship, data: Runs, cfg: IdentifyConfig) -> tuple[Solution, dict[float, float]]:
    """The regularisation strength chosen on the held-out end of every run (identify.select), then the fit on all."""
    if cfg.select not in SELECT:
        raise ConfigError(f"identify.select={cfg.select}: must be one of {', '.join(SELECT)}")
    split = data.split(cfg.val_fraction)
    score = _open_loop_error(P, ship, data) if cfg.select == "prediction" else None
    sol, errors = P.choose(cfg.lambdas, cfg.val_fraction, cfg.stride, score, split)
    if not math.isfinite(errors[sol.lam]):  # every strength's prediction diverged: the force error decides
        log.warning("identify.select=prediction: every held-out prediction diverged; choosing by force error")
        sol, errors = P.choose(cfg.lambdas, cfg.val_fraction, cfg.stride, None, split)
    return sol, errors


def _excitation(P: Problem, sol: Solution, cfg: IdentifyConfig, where: str) -> dict[str, float]:
    """The variance inflation of every free parameter; InputError naming those above identify.max_vif."""
    try:
        return P.excitation(sol, math.inf if cfg.max_vif is None else cfg.max_vif)
    except NotIdentifiable as exc:
        names = _names_of(exc.names)
        raise InputError(
            where,
            f"the run cannot separate {', '.join(names)} (variance inflation above {cfg.max_vif:.0e}, their "
            f"columns are linearly dependent): hold them (identify.hold=[{','.join(names)}]) or use a maneuver "
            "that moves them independently",
        ) from None


def _coefficient_table(
    ship, prior, sources, coefficients, identified, inflow, intervals, zero_linear
) -> pd.DataFrame:
    """One row per MMG coefficient: name, status, prior, identified, 95 % interval, reference, error, source."""
    rows = []
    reference = dataclasses.asdict(ship.mmg) if ship.mmg is not None else {}
    for name in NUMERIC:
        status = "identified" if name in identified else "held"
        lo, hi = intervals.get(name, (math.nan, math.nan))
        ref = float(reference[name]) if name in reference else math.nan
        value = float(coefficients[name])
        rel = 100.0 * (value - ref) / abs(ref) if ref and math.isfinite(ref) else math.nan
        p0 = 0.0 if zero_linear and name in identified and name not in inflow else float(prior[name])
        rows.append((name, status, p0, value, lo, hi, ref, rel, sources.get(name, "")))
    columns = [
        "name",
        "status",
        "prior",
        "identified",
        "ci_low",
        "ci_high",
        "reference",
        "rel_error_pct",
        "source",
    ]
    return pd.DataFrame(rows, columns=columns)


def heading_of(table: pd.DataFrame, labels: str, trim_s: float) -> np.ndarray:
    """The heading [rad] of the rows :func:`labelled_run` keeps: exact for truth labels, else the measured one
    (it needs no filter), unwrapped."""
    t = table[TIME].to_numpy(float)
    keep = (t >= t[0] + trim_s) & (t <= t[-1] - trim_s)
    col = "psi" + TRUE if labels == "truth" and "psi" + TRUE in table.columns else "psi"
    return np.unwrap(table[col].to_numpy(float)[keep])


def open_loop_score(predict, run, rows) -> float:
    """A model's open-loop error over ``rows`` of ``run`` (t, u, v, r, psi, delta, n): ``predict(table, s0)`` (a
    Prediction) from the first row's state with the recorded rudder and revolutions; heading RMSE / std(heading)
    + yaw-rate RMSE / std(yaw rate), ``inf`` when it diverges."""
    t, u, v, r, psi, delta, n = run
    table = pd.DataFrame({TIME: t[rows], DELTA: delta[rows], PROPELLER: n[rows]})
    i = rows[0]
    pred = predict(table, np.array([u[i], v[i], r[i], 0.0, 0.0, psi[i]]))
    if pred.diverged_at is not None:
        return math.inf
    e_psi = np.sqrt(np.mean((pred.table["psi"].to_numpy() - psi[rows]) ** 2)) / np.std(psi[rows])
    e_r = np.sqrt(np.mean((pred.table["r"].to_numpy() - r[rows]) ** 2)) / np.std(r[rows])
    return float(e_psi + e_r)


def _open_loop_error(P: Problem, ship: Ship, data: Runs, max_step: float = 0.2):
    """score(solution, rows) for :meth:`Problem.choose`: the mean over the runs of :func:`open_loop_score` of the
    solution's MMG model on each run's part of ``rows`` (each predicted from its own first held-out state)."""

    def score(sol: Solution, rows) -> float:
        params = MMGModel(with_coefficients(ship, P.coefficients(sol))).params
        scores = []
        for i, (a, b) in enumerate(data.bounds):
            local = rows[(rows >= a) & (rows < b)] - a
            if len(local) > 1:
                predict = lambda table, s0: predict_history(params, table, s0, max_step)  # noqa: E731
                scores.append(open_loop_score(predict, data.run(i), local))
        return float(np.mean(scores)) if scores else math.inf

    return score


def _unexcited(P: Problem, tol: float) -> list[str]:
    """Free parameters whose change by the prior's magnitude (1 where the prior is 0) moves the weighted forces
    (RMS 1 per equation) by less than ``tol``: the run does not excite them."""
    values = parameter_values(P.prior, P.R.ship.L)
    size = np.array(
        [abs(values[k]) or 1.0 for k in P.linear] + [abs(float(P.prior[k])) or 1.0 for k in P.inflow]
    )
    moved = np.concatenate([P.S, P.S_eta]) * size
    return [k for k, m in zip([*P.linear, *P.inflow], moved) if not m >= tol]


def _force_fit(P: Problem, sol: Solution) -> dict[str, float]:
    """R^2 of the identified model's forces against the labels, per equation (prime system)."""
    _, r = P.jacobian(sol)  # the residual at sol, computed once with the Jacobian (Problem.jacobian)
    res = r.reshape(len(FORCES), -1)
    labels = P.R.y * P.weights[:, None]
    out = {}
    for i, f in enumerate(FORCES):
        ss = float(np.sum((labels[i] - labels[i].mean()) ** 2))
        out[f"fit/{f}/r2"] = 1.0 - float(np.sum(res[i] ** 2)) / ss if ss > 0 else math.nan
    return out


def _bootstrap_draws(P: Problem, sol: Solution, data: Runs, cfg: IdentifyConfig) -> np.ndarray | None:
    """(refits, k + q) parameter vectors over ``cfg.bootstrap`` resamples of the maneuver segments of every run
    (a segment never spans two runs); None without a bootstrap."""
    if cfg.bootstrap <= 0:
        return None
    segments = []
    for a, b in data.bounds:
        t, delta = data.arrays[0][a:b], data.arrays[4][a:b]
        dt = float(np.median(np.diff(t)))
        segments += [s + a for s in segments_of(delta, cfg.min_segments, max(1, round(cfg.block_s / dt)))]
    return P.bootstrap(sol, segments, cfg.bootstrap, cfg.seed)


def _intervals(P: Problem, draws: np.ndarray | None, names) -> dict[str, tuple[float, float]]:
    """95 % percentile intervals of the coefficients ``names`` over the bootstrap draws."""
    if draws is None:
        return {}
    values = [P.coefficients_of(p) for p in draws]
    return {k: tuple(np.percentile([d[k] for d in values], [2.5, 97.5]).tolist()) for k in names}


__all__ = ["Identified", "identify", "labelled_run", "prior_coefficients", "ADDED_MASSES", "HULL"]
