"""The lag-accuracy trade-off: real-time PINE against the classical estimator of the same lag.

For test stretches with a truth, :func:`classical_estimates` gives the forward EKF (lag 0), the fixed-lag
smoother at each lag (:mod:`pine.ekf.fixed_lag`) and the batch RTS smoother, each with its standard deviation
(the covariance), all from the measured states; :func:`score` turns estimates into R^2, NRMSE and the coverage
of the nominal 95 % band per force on one common set of samples (where every method has its estimate: a lag-l
estimate of the last l seconds of a record does not exist yet), so the numbers of one table compare.

Metric names: ``<method>/lag_<l>/<force>/<r2|nrmse|cov95>`` with method ``fixed_lag`` or ``pine`` and l in
seconds (``%g``); ``ekf/...`` (the forward filter, lag 0) and ``rts/...`` (batch) without a lag.
Used by ``pine lag-study`` and the simulation study of a window model (``experiment=sim_realtime``).
"""

from __future__ import annotations

import copy
import logging
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from typing import Any

import numpy as np
import pandas as pd
from omegaconf import open_dict

from pine.config import plain, typed
from pine.config.identify import IdentifyConfig
from pine.data.dataset import sample_interval
from pine.ekf import hull, run_ekf
from pine.ekf.filter import filter_table
from pine.ekf.fixed_lag import fixed_lag_smooth
from pine.ekf.tune import select_ship_model
from pine.errors import ConfigError
from pine.identify import identify
from pine.metrics import nrmse, r2_score
from pine.model.uncertainty import VarianceHead, coverage
from pine.model.window import lag_samples
from pine.schema import EKF_VALID, FORCES, STATE_COLUMNS, STD, lag_key
from pine.simulated import prepare_simulation
from pine.voyage.prepare import prepare_voyage

log = logging.getLogger("pine.tradeoff")

Estimate = dict  # force name -> (n,) array, and force name + "_std" -> (n,) array


def classical_estimates(piece: pd.DataFrame, ekf, lags_s: Sequence[float], dt: float) -> dict:
    """{"ekf": forward filter, "rts": batch RTS smoother, "fixed_lag": {lag_s: fixed-lag smoother}} of one
    contiguous ``piece`` (its measured states: ``u_raw`` ... where the table was smoothed), each an Estimate.
    ``ekf``: the EKF settings for the piece's ship and sensors (:class:`pine.ekf.model.EKFSettings`, e.g.
    :attr:`Prepared.ekf`); ``lags_s`` [s], multiples of the sample time ``dt`` [s]."""

    z = filter_table(piece, ekf)
    res = run_ekf(z, ekf.with_options(smoother="rts"), keep_filtered=True, source="test piece")
    lags = [lag_samples(float(lag), dt, "lags_s") for lag in lags_s]
    fl = fixed_lag_smooth(res, lags)
    std, std_s = res.force_std(), res.force_std(smoothed=True)
    out = {
        "ekf": {**res.forces, **{f + STD: std[f] for f in FORCES}, EKF_VALID: res.valid},
        "rts": {**res.smoothed_forces, **{f + STD: std_s[f] for f in FORCES}},
        "fixed_lag": {float(lag_s): fl[k] for lag_s, k in zip(lags_s, lags)},
        "chain": res.x[:, len(STATE_COLUMNS) :].copy(),  # (T, m) the forward filter's force chain at t
    }
    res.filtered = None  # the (T, n, n) arrays are not needed any more
    return out


def stack(e: Estimate, suffix: str = "") -> np.ndarray:
    """(n, 3) the forces (or, with ``suffix`` = STD, their standard deviations) of an Estimate."""
    return np.column_stack([np.asarray(e[f + suffix], dtype=float) for f in FORCES])


def kalman_methods(classical: Mapping) -> dict[str, Estimate]:
    """{"ekf": forward filter, "fixed_lag/lag_<l>": ...} of :func:`classical_estimates`: the Kalman estimates
    that have a reference with more future (the batch RTS) to be calibrated against."""
    return {
        "ekf": classical["ekf"],
        **{f"fixed_lag/{lag_key(k)}": e for k, e in classical["fixed_lag"].items()},
    }


@dataclass
class KalmanCalibration:
    """The calibrated standard deviation of each Kalman estimate (forward EKF, fixed-lag smoother of each lag):
    a variance head (:class:`pine.model.uncertainty.VarianceHead`) on the filter's own variance, fitted on a
    training run's residuals against that run's batch RTS smoother (training may use the future), over the
    forward filter's force chain (X, Y, N and their rates at t), so the band widens where the forces are large
    and change fast (the rudder reversals), which a stationary Q does not see. The RTS has
    no reference beyond itself and keeps its covariance."""

    heads: dict

    @classmethod
    def fit(cls, classical: Mapping) -> KalmanCalibration:
        """Fit on the :func:`classical_estimates` of a training run."""
        rts = classical["rts"]
        ref, label = stack(rts), np.sqrt(np.nanmean(stack(rts, STD) ** 2, axis=0))
        return cls(
            {
                name: VarianceHead.fit(classical["chain"], stack(e) - ref, label, base_var=stack(e, STD) ** 2)
                for name, e in kalman_methods(classical).items()
            }
        )

    def apply(self, classical: Mapping) -> dict:
        """:func:`classical_estimates` of another run with the calibrated standard deviations."""
        out = {**classical, "fixed_lag": dict(classical["fixed_lag"])}
        for name, e in kalman_methods(classical).items():
            S = self.heads[name].std(classical["chain"], base_var=stack(e, STD) ** 2)
            cal = {**e, **{f + STD: S[:, i] for i, f in enumerate(FORCES)}}
            if name == "ekf":
                out["ekf"] = cal
            else:
                lag = next(k for k in out["fixed_lag"] if f"fixed_lag/{lag_key(k)}" == name)
                out["fixed_lag"][lag] = cal
        return out

    def metrics(self) -> dict[str, float]:
        """``<method>/calibration/<force>/band_scale`` ... of every head."""
        out = {}
        for name, head in self.heads.items():
            out.update(head.metrics(f"{name}/calibration"))
        return out


def concat(estimates: Sequence[Estimate]) -> Estimate:
    """One Estimate of several pieces, end to end."""
    keys = estimates[0].keys()
    return {k: np.concatenate([np.asarray(e[k], dtype=float) for e in estimates]) for k in keys}


def common_rows(truth: Estimate, estimates: Sequence[Estimate]) -> np.ndarray:
    """Mask of the samples where the truth and every estimate exist (finite), past the forward filter's warm-up
    where an estimate carries its flags (``ekf_valid``, :mod:`pine.ekf.warmup`): the scored rows."""
    ok = np.ones(len(truth[FORCES[0]]), dtype=bool)
    for e in [truth, *estimates]:
        for f in FORCES:
            ok &= np.isfinite(np.asarray(e[f], dtype=float))
        if EKF_VALID in e:
            ok &= np.asarray(e[EKF_VALID], dtype=float) > 0
    return ok


def score(truth: Estimate, est: Estimate, rows: np.ndarray, prefix: str) -> dict[str, float]:
    """``{prefix}/{force}/{r2,nrmse}`` on ``rows`` and, when ``est`` carries standard deviations, ``cov95``."""
    out = {}
    for f in FORCES:
        tv, ev = np.asarray(truth[f])[rows], np.asarray(est[f])[rows]
        out[f"{prefix}/{f}/r2"] = r2_score(tv, ev)
        out[f"{prefix}/{f}/nrmse"] = nrmse(tv, ev)
        if f + STD in est:
            out[f"{prefix}/{f}/cov95"] = coverage(tv, ev, np.asarray(est[f + STD])[rows])
    return out


def table(metrics: Mapping[str, float], lags_s: Sequence[float], what: str = "r2") -> str:
    """Markdown table: one row per lag (and batch), X / Y / N of the fixed-lag smoother and of PINE."""
    head = f"| lag [s] | fixed-lag smoother {what} X / Y / N | PINE {what} X / Y / N |"
    rows = [head, "|---|---|---|"]

    def cell(prefix: str) -> str:
        vals = [metrics.get(f"{prefix}/{f}/{what}") for f in FORCES]
        if any(v is None for v in vals):
            return "–"
        return " / ".join(f"{v:.4f}" if what != "cov95" else f"{v:.3f}" for v in vals)

    for lag in lags_s:
        key = lag_key(lag)
        classical = "ekf" if float(lag) == 0 else f"fixed_lag/{key}"
        rows.append(
            f"| {float(lag):g}{' (forward EKF)' if float(lag) == 0 else ''} | {cell(classical)} | {cell(f'pine/{key}')} |"
        )
    rows.append(f"| batch (RTS) | {cell('rts')} | – |")
    return "\n".join(rows)


@dataclass
class Prepared:
    """A stage's data for the trade-off: ``data`` (what train_model reads: SimulationData or VoyageData), the
    contiguous test ``pieces``, the test run's sensor sigmas (None: R from the config), the sample time and a
    name for titles; ``ekf`` / ``train_ekf``: the ``ekf`` config resolved once for the ship and the test /
    training run's sensors (:func:`pine.ekf.model.resolve`), what the classical estimators and the window
    models' in-model filter take."""

    data: Any
    pieces: list
    sensor_sigmas: Mapping | None
    dt: float
    name: str
    train_piece: Any = None  # the whole contiguous training run (the Kalman calibration's data)
    train_sigmas: Mapping | None = None  # its sensor sigmas (None: R from the config or the data)
    ekf: Any = None  # EKFSettings for the test pieces
    train_ekf: Any = None  # EKFSettings for the training run
    metrics: dict = field(default_factory=dict)  # ship_model/* of ekf.ship_model.source=train


def prepare(cfg) -> Prepared:
    """The data of ``cfg`` as its owning stage prepares it: a voyage data config (it names a log ``reader``) by
    :func:`pine.voyage.prepare.prepare_voyage` (test = its contiguous test pieces), else the simulation study's
    :func:`pine.simulated.prepare_simulation` (test = the test run). The test stretches must carry a truth.
    ``ekf.ship_model.source=train``: the data labelled by the model-free filter, then the model-based filter
    identified on the training run (:func:`_with_identified_model`; its metrics in ``Prepared.metrics``)."""
    if cfg.ekf.ship_model.source == "train":
        prepared, metrics = _with_identified_model(_prepare(_without_ship_model(cfg)), cfg.ekf.ship_model)
        return replace(prepared, metrics=metrics)
    return _prepare(cfg)


def _prepare(cfg) -> Prepared:
    if "reader" in cfg.data:
        data = prepare_voyage(cfg)
        prepared = Prepared(
            data,
            list(data.test_pieces),
            None,
            float(data.dt),
            f"{cfg.data.name}, {data.ship.name}",
            data.train_lab,
        )
    else:
        data = prepare_simulation(cfg)
        meta = data.meta["test"]
        name = f"{meta.get('source', 'test run')}, {meta.get('sensors', '')} sensors, {data.ship.name}"
        prepared = Prepared(
            data,
            [data.test],
            meta.get("sensor_sigmas"),
            sample_interval(data.test, "test run"),
            name,
            data.train_full,
            data.meta["train"].get("sensor_sigmas"),
        )
    if not all(all(f in p.columns for f in FORCES) for p in prepared.pieces):
        raise ConfigError(
            "the lag study scores against the true forces: the test data have no X, Y, N columns"
        )
    ekf = data.ekf_settings  # cfg.ekf as the data preparation resolved it; each run's sensors below
    prepared.ekf = ekf.for_sensors(prepared.sensor_sigmas)
    prepared.train_ekf = ekf.for_sensors(prepared.train_sigmas)
    return prepared


def _without_ship_model(cfg):
    """A copy of ``cfg`` whose filter is the model-free one (``ekf.ship_model.source=none``): what the data
    preparation labels with before :func:`_with_identified_model` identifies the model."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.ekf.ship_model.source = "none"
    return out


def _with_identified_model(prepared: Prepared, ship_model: Mapping) -> tuple[Prepared, dict[str, float]]:
    """``prepared`` (made with :func:`_without_ship_model`) with the model-based filter for
    ``ekf.ship_model.source=train``: the MMG coefficients identified on the training run with its RTS labels
    (:func:`pine.identify.identify`, the defaults of ``pine identify``; training may use the future), the
    residual's q_scale chosen on that run (:func:`pine.ekf.tune.select_ship_model`), for the classical
    estimators and the window models' in-model filter; unless the model fits one of its forces on the training
    run below ``min_fit_r2`` (one warning line, the filter stays model-free). Metrics ``ship_model/{used,
    identify_s, fit/...}``."""
    t0 = time.perf_counter()
    train = prepared.train_piece
    result = identify(train, prepared.data.ship, typed(IdentifyConfig, None), "training run")
    fit = {k: v for k, v in result.metrics.items() if k.startswith("fit/")}
    weak = [f for f in ship_model["forces"] if fit[f"fit/{f}/r2"] < float(ship_model["min_fit_r2"])]
    if weak:  # a model that does not fit its own training run would lead the filter astray
        log.warning(
            "ekf.ship_model.source=train: the model identified on the training run fits %s with R^2 %s below "
            "ekf.ship_model.min_fit_r2=%g: the filter stays model-free",
            ", ".join(weak),
            ", ".join(f"{fit[f'fit/{f}/r2']:.3f}" for f in weak),
            float(ship_model["min_fit_r2"]),
        )
        metrics = {"ship_model/used": 0.0, "ship_model/identify_s": time.perf_counter() - t0}
        return prepared, metrics | {f"ship_model/{k}": v for k, v in fit.items()}
    model = hull.of_ship(result.identified_ship(), "identified on the training run", ship_model["forces"])
    base = prepared.data.ekf_settings
    values = {**base.values, "ship_model": {**plain(ship_model), "source": "train"}}
    settings = replace(base, hull=model).with_values(values)
    settings, metrics = select_ship_model(filter_table(train, settings), settings, prepared.dt)
    metrics["ship_model/identify_s"] = time.perf_counter() - t0
    metrics["ship_model/used"] = 1.0
    metrics.update({f"ship_model/{k}": v for k, v in fit.items()})
    out = replace(
        prepared,
        ekf=settings.for_sensors(prepared.sensor_sigmas),
        train_ekf=settings.for_sensors(prepared.train_sigmas),
    )
    return out, metrics


def truth_of(piece: pd.DataFrame) -> Estimate:
    return {f: piece[f].to_numpy(dtype=float) for f in FORCES}
