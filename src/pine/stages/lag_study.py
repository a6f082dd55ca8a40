"""``pine lag-study``: the lag-accuracy trade-off of real-time PINE against the classical estimator of each lag.

Data as ``pine simulation-study`` (``data=simulated``: the 10/10 run trains, the 20/20 run tests) or as ``pine
voyage`` (a voyage data config, e.g. ``data=synthetic_voyage``), prepared by the library
(:func:`pine.tradeoff.prepare`). On the test stretches: the forward EKF, the fixed-lag smoother at every lag of
``lags_s`` and the batch RTS smoother (:func:`pine.tradeoff.classical_estimates`), and one window model per lag
(the ``model`` config with ``model.lag_s`` = the lag, :func:`pine.model.train_model`). Scored on the samples where
every method has its estimate (:func:`pine.tradeoff.score`): R^2, NRMSE and the coverage of the nominal 95 %
band per force. Writes ``metrics.json``, ``tradeoff.md`` (the tables), ``tradeoff.csv``,
``predictions_test.parquet`` (every estimate with its standard deviation), ``tradeoff.png`` (R^2 and NRMSE
against the lag), ``bands_lag_<l>.png`` and the models; all logged to MLflow (experiment ``pine-lag_study``).
"""

from __future__ import annotations

import copy
import logging
import time
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, open_dict

from pine import plots, tracking, tradeoff
from pine.data import write_dataset
from pine.errors import ConfigError
from pine.model import train_model
from pine.schema import FORCES, STD, lag_key
from pine.stages.report import StageResult

log = logging.getLogger("pine.lag_study")


def with_lag(cfg: DictConfig, lag_s: float) -> DictConfig:
    """A copy of ``cfg`` whose model is a window model of lag ``lag_s`` [s]."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.model.lag_s = float(lag_s)
    return out


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: the classical estimates and one window model per lag (each trained in
    a nested run), scored on the test stretches inside the stage's run; returns the result to report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    lags = [float(v) for v in cfg.lags_s]
    if not lags or any(v < 0 for v in lags):
        raise ConfigError(f"lags_s={lags}: give one or more lags >= 0 [s]")
    prepared = tradeoff.prepare(cfg)  # with ekf.ship_model.source=train, the filter's model identified there
    metrics: dict[str, float] = dict(prepared.metrics)
    pieces = prepared.pieces
    truth = tradeoff.concat([tradeoff.truth_of(p) for p in pieces])
    metrics["time/prepare_s"] = time.perf_counter() - t_start
    with tracking.stage_run(cfg, "lag_study", run_name=f"lag-study-{prepared.name}") as parent:
        t0 = time.perf_counter()
        est = _classical(cfg, prepared, lags, metrics)
        metrics["time/classical_s"] = time.perf_counter() - t0
        for lag in lags:
            est[f"pine/{lag_key(lag)}"] = _window_model(cfg, prepared, lag, out, metrics)
        rows = tradeoff.common_rows(truth, list(est.values()))
        metrics["eval/samples"] = float(rows.sum())
        metrics["eval/samples_total"] = float(len(rows))
        for key, e in est.items():
            metrics.update(tradeoff.score(truth, e, rows, key))
        text = "\n\n".join(
            f"{title}\n\n{tradeoff.table(metrics, lags, what)}"
            for title, what in (
                ("R^2", "r2"),
                ("NRMSE", "nrmse"),
                ("coverage of the nominal 95 % band", "cov95"),
            )
        )
        pred = _predictions(pieces, truth, est)
        write_dataset(pred, out / "predictions_test.parquet", {"kind": "predictions", "methods": list(est)})
        figures = _figures(cfg, metrics, lags, prepared.name, pred, truth, est) if cfg.figures else {}
        metrics["time/total_s"] = time.perf_counter() - t_start
    scores = [
        {"method": key, "force": f, **{w: metrics.get(f"{key}/{f}/{w}") for w in ("r2", "nrmse", "cov95")}}
        for key in est
        for f in FORCES
    ]
    heading = f"{int(rows.sum())} test samples of {len(rows)}"
    return StageResult(
        "lag_study",
        metrics,
        run_id=parent.info.run_id,
        texts={"tradeoff.md": f"# lag-accuracy trade-off: {prepared.name}\n\n{heading}\n\n{text}\n"},
        tables={"tradeoff.csv": pd.DataFrame(scores)},
        figures=figures,
        artifacts=[(out / "predictions_test.parquet", None)],
        set_tags={"pine.run_dir": str(out.resolve())},
        lines=[
            f"\nlag-accuracy trade-off ({prepared.name}; {int(rows.sum())} test samples)\n\n{text}",
            f"\nrun dir: {out.resolve()}   MLflow run {parent.info.run_id}   total {metrics['time/total_s']:.1f} s",
        ],
        logger="pine.lag_study",
    )


def _classical(cfg: DictConfig, prepared, lags: list[float], metrics: dict) -> dict:
    """The forward EKF, the RTS smoother and the fixed-lag smoother at every lag > 0 on the test pieces, with
    the Kalman bands calibrated on the training run against its RTS smoother (training may use the future)."""
    dt = prepared.dt
    calibration = tradeoff.KalmanCalibration.fit(
        tradeoff.classical_estimates(prepared.train_piece, prepared.train_ekf, lags, dt)
    )
    metrics.update(calibration.metrics())
    classical = [
        calibration.apply(tradeoff.classical_estimates(p, prepared.ekf, lags, dt)) for p in prepared.pieces
    ]
    est = {
        "ekf": tradeoff.concat([c["ekf"] for c in classical]),
        "rts": tradeoff.concat([c["rts"] for c in classical]),
    }
    for lag in lags:
        if lag > 0:
            est[f"fixed_lag/{lag_key(lag)}"] = tradeoff.concat([c["fixed_lag"][lag] for c in classical])
    return est


def _window_model(cfg: DictConfig, prepared, lag: float, out: Path, metrics: dict) -> dict:
    """The window model of lag ``lag`` trained in its nested run (its model logged there), saved into
    ``out/models/lag_<lag>``; its estimate on the test pieces."""
    import mlflow

    name = f"pine/{lag_key(lag)}"
    with mlflow.start_run(
        run_name=f"pine_lag_{lag:g}",
        nested=True,
        tags={"pine.stage": "lag_study", "pine.role": "training", "pine.lag_s": f"{lag:g}"},
    ):
        fit = train_model(with_lag(cfg, lag), prepared.data, name, ekf=prepared.train_ekf)
        metrics.update({f"{name}/{k}": v for k, v in fit.metrics.items() if k.startswith("calibration/")})
        fit.model.save(out / "models" / f"lag_{lag:g}")
        mlflow.log_artifacts(str(out / "models" / f"lag_{lag:g}"), "pine_model")
        estimate = tradeoff.concat([fit.model.predict(p, "test piece") for p in prepared.pieces])
    metrics[f"time/train_{lag_key(lag)}_s"] = fit.wall_s
    return estimate


def _predictions(pieces, truth, est: dict) -> pd.DataFrame:
    """predictions_test.parquet: the truth and every estimate with its standard deviation."""
    pred = pd.DataFrame({"t": np.concatenate([p["t"].to_numpy(float) for p in pieces])})
    for f in FORCES:
        pred[f] = truth[f]
    for key, e in est.items():
        col = key.replace("/", "_")
        for f in FORCES:
            pred[f"{f}_{col}"] = e[f]
            if f + STD in e:
                pred[f"{f}_{col}{STD}"] = e[f + STD]
    return pred


def _figures(cfg: DictConfig, metrics: dict, lags: list[float], name: str, pred, truth, est: dict) -> dict:
    """tradeoff.png (R^2 and NRMSE against the lag) and bands_lag_<l>.png for each of ``band_lags_s``."""
    figs = {"tradeoff.png": plots.tradeoff_figure(metrics, lags, f"lag-accuracy trade-off, {name}")}
    t = pred["t"].to_numpy(float)
    for lag in (v for v in cfg.band_lags_s if float(v) in lags):
        key = lag_key(lag)
        classical_key = "ekf" if float(lag) == 0 else f"fixed_lag/{key}"
        sel = slice(0, min(len(t), int(cfg.band_samples)))
        figs[f"bands_lag_{float(lag):g}.png"] = plots.bands_figure(
            t[sel],
            {f: truth[f][sel] for f in FORCES},
            {
                ("forward EKF" if float(lag) == 0 else f"fixed-lag smoother {lag:g} s"): {
                    k: v[sel] for k, v in est[classical_key].items()
                },
                f"PINE, lag {lag:g} s": {k: v[sel] for k, v in est[f"pine/{key}"].items()},
            },
            f"estimates with their nominal 95 % bands, lag {lag:g} s ({name})",
        )
    return figs
