"""pine identify: MMG coefficients from a labelled run, bootstrap intervals, validation maneuvers predicted.

Writes coefficients.csv (name, status, prior, identified, 95 % interval, reference, relative error, source),
ship/identified.yaml (a complete ship config: ``pine simulate-maneuver --config-dir <run dir> ship=identified``),
metrics.json, one overlay figure per validation maneuver; all logged to MLflow. With
``identify.neural.enabled=true`` also the neural variant (pine.identify.neural): neural_model/ (a simulator
model: ``pine simulate simulator.hydrodynamics=<run dir>/neural_model``), its predictions
(predicted_<maneuver>_neural.*) and models.csv, the polynomial and the neural model side by side.
"""

from __future__ import annotations

import dataclasses
import logging
import math
import time
from pathlib import Path

import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from pine import plots, tracking
from pine.config import plain
from pine.config.identify import IdentifyConfig
from pine.data.dataset import forces_of, read_dataset
from pine.ekf import run_ekf
from pine.ekf.smoothing import with_rts_states
from pine.ekf.tune import auto_tune
from pine.errors import ConfigError
from pine.identify import LABELS, Identified, check_controls, identify
from pine.identify.labels import with_pine_labels
from pine.identify.neural import check_config, fit_neural
from pine.identify.predict import compare, initial_state, predict_history, predict_with
from pine.metrics import force_metrics
from pine.schema import EKF, FORCES, PROPELLER, RTS, RUDDER, STATE_COLUMNS, TIME, TRUE, VELOCITIES
from pine.ship import MMGCoefficients
from pine.simulated import data_path, read_or_simulate, truth_of
from pine.simulator.mmg import MMGModel
from pine.stages.report import StageResult

log = logging.getLogger("pine")

_MMG_FIELDS = {f.name for f in dataclasses.fields(MMGCoefficients)}


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: labels, identification and validation inside the stage's run (PINE's
    and the neural model's trainings log there as they come), models written into ``out``; returns the
    result to report (coefficients.csv, the identified ship, the predictions and their figures, the tables)."""
    out = Path(out)
    t0 = time.perf_counter()
    ship = instantiate(cfg.ship)
    icfg = OmegaConf.to_object(cfg.identify) if isinstance(cfg.identify, DictConfig) else cfg.identify
    source = data_path(cfg) or "<simulated training run>"
    table, meta, label = read_or_simulate(cfg, ship, data_path(cfg), cfg.maneuver)
    sources = _check_inputs(cfg, icfg, table, source)  # before any work or MLflow run
    result = StageResult("identify", {}, artifacts=[(out / "ship" / "identified.yaml", "ship")])
    with tracking.stage_run(
        cfg, "identify", run_name=f"{ship.name}-{label}-{icfg.labels}-{icfg.prior}"
    ) as run_:
        metrics: dict[str, float] = {}
        for s in sources:  # the EKF runs once, PINE trains once
            table = _with_labels(
                cfg, dataclasses.replace(icfg, labels=s), ship, table, meta, source, metrics, out, result
            )
        runs = _validation_runs(cfg, ship)
        out.mkdir(parents=True, exist_ok=True)
        rows = []
        for s in sources:
            primary = s == icfg.labels
            m = _identify_and_predict(
                cfg,
                dataclasses.replace(icfg, labels=s),
                ship,
                table,
                source,
                runs,
                out,
                result if primary else None,
            )
            metrics.update(m if primary else {f"compare/{s}/{k}": v for k, v in m.items()})
            rows.append(estimator_row(s, m))
        if len(sources) > 1:
            result.tables["estimators.csv"] = pd.DataFrame(rows)
        if icfg.neural.enabled:  # the polynomial against the neural model, both from the primary labels
            neural = _neural(cfg, icfg, ship, table, source, runs, out, result)
            metrics.update(neural)
            result.tables["models.csv"] = _models(icfg, metrics, neural)
        metrics["time/stage_s"] = time.perf_counter() - t0
    shown = {
        k: round(v, 3)
        for k, v in metrics.items()
        if ("/error" in k and "overshoot_" in k or "diameter" in k) and not k.startswith("compare/")
    }
    return dataclasses.replace(
        result, metrics=metrics, run_id=run_.info.run_id, notes=[f"wrote {out / 'coefficients.csv'}; {shown}"]
    )


def _check_inputs(cfg: DictConfig, icfg: IdentifyConfig, table: pd.DataFrame, source: str) -> list[str]:
    """The label sources (the primary first), once the controls, the compared sources and the neural model's
    config are known to be usable."""
    check_controls(table, source)
    sources = [icfg.labels, *(s for s in cfg.compare_labels if s != icfg.labels)]
    for s in sources[1:]:
        if s not in LABELS:
            raise ConfigError(f"compare_labels: {s!r} is not a label source ({', '.join(LABELS)})")
    if icfg.neural.enabled:
        check_config(icfg)
    return sources


def _models(icfg: IdentifyConfig, metrics: dict, neural: dict) -> pd.DataFrame:
    """models.csv: the polynomial against the neural model, both from the primary labels."""
    plain_neural = {k.removeprefix("neural/"): v for k, v in neural.items()}
    plain_neural.update({k: v for k, v in metrics.items() if k.startswith("labels/")})
    return pd.DataFrame(
        [
            {"model": "polynomial", **estimator_row(icfg.labels, metrics)},
            {"model": "neural", **estimator_row(icfg.labels, plain_neural)},
        ]
    )


def _identify_and_predict(
    cfg, icfg: IdentifyConfig, ship, table: pd.DataFrame, source: str, runs, out: Path, products
) -> dict[str, float]:
    """One label source: its label quality, the identification and the validation maneuvers' figures; with
    ``products`` (the stage's result) also ship/identified.yaml, and coefficients.csv,
    predicted_<maneuver>.csv and figures for the reporter."""
    metrics: dict[str, float] = {}
    truth, suffix = truth_of(table), LABELS.get(icfg.labels)
    if truth is not None and suffix and all(f + suffix in table.columns for f in FORCES):
        metrics.update(force_metrics(truth, forces_of(table, suffix), "labels"))  # label quality
    t1 = time.perf_counter()
    result = identify(table, ship, icfg, source)
    metrics["time/identify_s"] = time.perf_counter() - t1
    metrics.update(result.metrics)
    if products is not None:
        products.tables["coefficients.csv"] = result.table
        _write_ship(result, out / "ship" / "identified.yaml")
    t2 = time.perf_counter()
    params = MMGModel(result.identified_ship()).params
    predict = lambda run, s0: predict_history(params, run, s0, cfg.predict.max_step)  # noqa: E731
    metrics.update(_validate(cfg, ship, predict, runs, products))
    metrics["time/predict_s"] = time.perf_counter() - t2
    return metrics


# the estimator comparison (estimators.csv): label source -> the model it yields, by its predictions
_ROW = {
    "os1_error_deg": "predict/zigzag_20_20/overshoot_1_deg/error",
    "os2_error_deg": "predict/zigzag_20_20/overshoot_2_deg/error",
    "td_error_pct": "predict/turning_35/tactical_diameter_m/error_pct",
    "turn_reached": "predict/turning_35/predicted_fraction",
    **{f"{c}_error_pct": f"coef/{c}/rel_error_pct" for c in ("Y_v", "Y_r", "N_v", "N_r")},
    "lambda": "fit/lambda",
    "max_vif": "fit/max_vif",
    "identify_s": "time/identify_s",
}


def estimator_row(labels: str, metrics: dict) -> dict:
    """One row of estimators.csv: the label source, its label R^2 against the truth (1 for the truth itself;
    NaN without one), the validation figures of the model it yields (NaN where not reached), the linear
    coefficients' errors."""
    row: dict = {"labels": labels}
    for f in FORCES:
        row[f"label_{f}_r2"] = 1.0 if labels == "truth" else metrics.get(f"labels/{f}/r2", math.nan)
    row.update({k: metrics.get(m, math.nan) for k, m in _ROW.items()})
    return row


def _with_labels(
    cfg,
    icfg: IdentifyConfig,
    ship,
    table: pd.DataFrame,
    meta: dict,
    source: str,
    metrics,
    out: Path,
    products,
) -> pd.DataFrame:
    """The run with the force labels of ``identify.labels``: the EKF (+ RTS) is run when the table lacks them;
    for ``pine``, PINE is trained on the run's RTS labels first (pine.identify.labels.with_pine_labels) and
    saved to ``out/pine_model``."""
    suffix = LABELS.get(icfg.labels)
    if icfg.labels not in ("ekf", "rts", "pine") or f"X{suffix}" in table.columns:
        return table
    if icfg.labels in ("rts", "pine") and cfg.ekf.smoother != "rts":
        raise ConfigError(f"identify.labels={icfg.labels} needs the RTS smoother: set ekf.smoother=rts")
    if f"X{RTS}" not in table.columns:
        table = _ekf_labels(cfg, ship, table, meta, source, metrics)
    if icfg.labels != "pine":
        return table

    table, fit, pine_metrics = with_pine_labels(cfg, ship, table, meta, source)
    metrics.update(pine_metrics)
    fit.model.save(out / "pine_model")
    products.artifacts.append((out / "pine_model", "pine_model"))
    return table


def _ekf_labels(cfg, ship, table: pd.DataFrame, meta: dict, source: str, metrics) -> pd.DataFrame:
    """The run with the EKF's (and, with ekf.smoother=rts, the smoother's) forces and states."""
    t0 = time.perf_counter()
    sigmas = meta.get("sensor_sigmas")
    ekf_cfg, tune_metrics = auto_tune(table, ship, cfg.ekf, sigmas)  # ekf.tune.mode=auto: on this run
    metrics.update(tune_metrics)
    res = run_ekf(table, ekf_cfg, source=source)
    metrics["time/ekf_s"] = time.perf_counter() - t0
    labelled = with_rts_states(res.label(table), res)
    for c in VELOCITIES:  # the forward filter's own states go with its forces
        labelled[c + EKF] = res.x[:, res.state_names.index(c)]
    return labelled


def _write_ship(result: Identified, path: Path) -> Path:
    """A complete ship config with the identified MMG set (the particulars and mass properties of the ship)."""
    ship = result.ship
    keys = (
        "label",
        "L",
        "B",
        "d",
        "rho",
        "m",
        "x_G",
        "I_zz",
        "U0_kn",
        "rudder_rate_deg_s",
        "D_P",
        "H_R",
        "A_R",
    )
    node = {
        "defaults": ["schema", "_self_"],
        "name": f"{ship.name}-identified",
        **{k: getattr(ship, k) for k in keys},
        "mmg": {
            k: (v if isinstance(v, str) else float(v))
            for k, v in result.coefficients.items()
            if k in _MMG_FIELDS
        },
    }
    node["label"] = f"{ship.label or ship.name}, identified (pine identify)"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(OmegaConf.to_yaml(OmegaConf.create(node)))
    return path


def _reference(table: pd.DataFrame) -> tuple[pd.DataFrame, str]:
    """The exact states of a simulated run (``<col>_true``) or its measured ones, with t, delta, n."""
    exact = all(c + TRUE in table.columns for c in STATE_COLUMNS)
    ref = pd.DataFrame({c: table[c + TRUE] if exact else table[c] for c in STATE_COLUMNS})
    for c in (TIME, RUDDER, PROPELLER):
        ref[c] = table[c].to_numpy()
    return ref, "truth" if exact else "measured"


def _validation_runs(cfg, ship) -> dict[str, tuple[pd.DataFrame, float | None]]:
    """name -> (run, check angle [deg] or None): each validation maneuver simulated with the reference ship (and
    the sensors), and each measured run of validation_data."""
    runs: dict[str, tuple[pd.DataFrame, float | None]] = {}
    if cfg.validation and ship.mmg is None:
        log.warning(
            "ship %r has no reference mmg: validation maneuvers skipped (give validation_data)", ship.name
        )
    elif cfg.validation:
        for name, mcfg in cfg.validation.items():
            table, _, _ = read_or_simulate(cfg, ship, None, mcfg)
            psi = plain(mcfg).get("psi_deg")
            runs[str(name)] = (table, None if psi is None else float(psi))
    for path in cfg.validation_data or []:
        path = Path(str(path)).expanduser()
        runs[path.stem] = (read_dataset(path)[0], None)
    return runs


def _validate(cfg, ship, predict, runs, products=None, tag: str = "") -> dict[str, float]:
    """Each validation run predicted open loop by ``predict(run, s0)`` (a Prediction) from the measured initial
    state and the measured rudder and revolutions; with ``products`` (the stage's result), the predictions and
    figures against the truth (or the measurement) as ``predicted_<run><tag>`` for the reporter."""
    metrics: dict[str, float] = {}
    for name, (table, psi_check) in runs.items():
        s0 = initial_state(table, cfg.predict.initial_window_s)
        pred = predict(table, s0)
        ref, kind = _reference(table)
        figures = compare(pred.table, ref, psi_check)
        metrics.update({f"predict/{name}/{k}": v for k, v in figures.items()})
        if pred.diverged_at is not None:
            metrics[f"predict/{name}/diverged_at_s"] = pred.diverged_at
        if products is None:
            continue
        products.local_tables[f"predicted_{name}{tag}.csv"] = pred.table
        if cfg.figures and cfg.predict.figures:
            what = " (neural model)" if tag else ""
            products.figures[f"predicted_{name}{tag}.png"] = plots.prediction_figure(
                ref, pred.table, f"{ship.label or ship.name}: {name}{what}", kind
            )
    return metrics


def _neural(
    cfg, icfg: IdentifyConfig, ship, table: pd.DataFrame, source: str, runs, out: Path, products
) -> dict:
    """The neural variant on the primary labels: trained (pine.identify.neural), saved to ``out/neural_model``
    (usable as ``simulator.hydrodynamics``), the validation maneuvers predicted with it; metrics ``neural/*``."""
    fit = fit_neural(table, ship, icfg, cfg.loss.lambda_d, cfg.loss.lambda_p, source)
    fit.net.save(out / "neural_model", fit.info)
    products.artifacts.append((out / "neural_model", "neural_model"))
    t0 = time.perf_counter()
    metrics = dict(fit.metrics)
    predict = lambda run, s0: predict_with(fit.hydro, run, s0, cfg.predict.max_step)  # noqa: E731
    metrics.update(_validate(cfg, ship, predict, runs, products, "_neural"))
    metrics["time/predict_s"] = time.perf_counter() - t0
    return {f"neural/{k}": v for k, v in metrics.items()}
