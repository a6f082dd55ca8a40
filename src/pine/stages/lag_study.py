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
from pine.schema import FORCES, STD

log = logging.getLogger("pine.lag_study")


def with_lag(cfg: DictConfig, lag_s: float) -> DictConfig:
    """A copy of ``cfg`` whose model is a window model of lag ``lag_s`` [s]."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.model.lag_s = float(lag_s)
    return out


def run(cfg: DictConfig, out: Path) -> dict:
    import mlflow

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    lags = [float(v) for v in cfg.lags_s]
    if not lags or any(v < 0 for v in lags):
        raise ConfigError(f"lags_s={lags}: give one or more lags >= 0 [s]")
    prepared = tradeoff.prepare(cfg)
    data, pieces = prepared.data, prepared.pieces
    truth = tradeoff.concat([tradeoff.truth_of(p) for p in pieces])
    metrics: dict[str, float] = {"time/prepare_s": time.perf_counter() - t_start}
    with tracking.stage_run(cfg, "lag_study", run_name=f"lag-study-{prepared.name}") as parent:
        t0 = time.perf_counter()
        # the Kalman bands calibrated on the training run against its RTS smoother (training may use the future)
        calibration = tradeoff.KalmanCalibration.fit(
            tradeoff.classical_estimates(prepared.train_piece, prepared.train_ekf, lags, prepared.dt)
        )
        metrics.update(calibration.metrics())
        classical = [
            calibration.apply(tradeoff.classical_estimates(p, prepared.ekf, lags, prepared.dt))
            for p in pieces
        ]
        metrics["time/classical_s"] = time.perf_counter() - t0
        est = {
            "ekf": tradeoff.concat([c["ekf"] for c in classical]),
            "rts": tradeoff.concat([c["rts"] for c in classical]),
        }
        for lag in lags:
            if lag > 0:
                est[f"fixed_lag/{tradeoff.lag_key(lag)}"] = tradeoff.concat(
                    [c["fixed_lag"][lag] for c in classical]
                )
        for lag in lags:
            name = f"pine/{tradeoff.lag_key(lag)}"
            run_cfg = with_lag(cfg, lag)
            with mlflow.start_run(
                run_name=f"pine_lag_{lag:g}",
                nested=True,
                tags={"pine.stage": "lag_study", "pine.role": "training", "pine.lag_s": f"{lag:g}"},
            ):
                fit = train_model(run_cfg, data, name, ekf=prepared.train_ekf)
                metrics.update(
                    {f"{name}/{k}": v for k, v in fit.metrics.items() if k.startswith("calibration/")}
                )
                fit.model.save(out / "models" / f"lag_{lag:g}")
                mlflow.log_artifacts(str(out / "models" / f"lag_{lag:g}"), "pine_model")
                est[name] = tradeoff.concat([fit.model.predict(p, "test piece") for p in pieces])
            metrics[f"time/train_{tradeoff.lag_key(lag)}_s"] = fit.wall_s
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
        (out / "tradeoff.md").write_text(
            f"# lag-accuracy trade-off: {prepared.name}\n\n{int(rows.sum())} test samples of {len(rows)}\n\n{text}\n"
        )
        flat = [
            {
                "method": key,
                "force": f,
                **{w: metrics.get(f"{key}/{f}/{w}") for w in ("r2", "nrmse", "cov95")},
            }
            for key in est
            for f in FORCES
        ]
        pd.DataFrame(flat).to_csv(out / "tradeoff.csv", index=False)
        pred = pd.DataFrame({"t": np.concatenate([p["t"].to_numpy(float) for p in pieces])})
        for f in FORCES:
            pred[f] = truth[f]
        for key, e in est.items():
            col = key.replace("/", "_")
            for f in FORCES:
                pred[f"{f}_{col}"] = e[f]
                if f + STD in e:
                    pred[f"{f}_{col}{STD}"] = e[f + STD]
        write_dataset(pred, out / "predictions_test.parquet", {"kind": "predictions", "methods": list(est)})
        for name in ("tradeoff.md", "tradeoff.csv", "predictions_test.parquet"):
            mlflow.log_artifact(str(out / name))
        if cfg.figures:
            plots.save_figure(
                plots.tradeoff_figure(metrics, lags, f"lag-accuracy trade-off, {prepared.name}"),
                out / "tradeoff.png",
            )
            t = pred["t"].to_numpy(float)
            for lag in (v for v in cfg.band_lags_s if float(v) in lags):
                key = tradeoff.lag_key(lag)
                classical_key = "ekf" if float(lag) == 0 else f"fixed_lag/{key}"
                sel = slice(0, min(len(t), int(cfg.band_samples)))
                fig = plots.bands_figure(
                    t[sel],
                    {f: truth[f][sel] for f in FORCES},
                    {
                        ("forward EKF" if float(lag) == 0 else f"fixed-lag smoother {lag:g} s"): {
                            k: v[sel] for k, v in est[classical_key].items()
                        },
                        f"PINE, lag {lag:g} s": {k: v[sel] for k, v in est[f"pine/{key}"].items()},
                    },
                    f"estimates with their nominal 95 % bands, lag {lag:g} s ({prepared.name})",
                )
                plots.save_figure(fig, out / f"bands_lag_{float(lag):g}.png")
        metrics["time/total_s"] = time.perf_counter() - t_start
        tracking.write_metrics_json(metrics, out)
        mlflow.set_tag("pine.run_dir", str(out.resolve()))
        run_id = parent.info.run_id
    print(f"\nlag-accuracy trade-off ({prepared.name}; {int(rows.sum())} test samples)\n\n{text}")
    print(f"\nrun dir: {out.resolve()}   MLflow run {run_id}   total {metrics['time/total_s']:.1f} s")
    return metrics
