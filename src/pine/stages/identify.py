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
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from pine import plots, tracking
from pine.config import load_option, plain
from pine.config.identify import IdentifyConfig
from pine.data.dataset import forces_of, read_dataset
from pine.ekf import run_ekf
from pine.ekf.smoothing import with_rts_states
from pine.ekf.tune import auto_tune
from pine.errors import ConfigError
from pine.identify import LABELS, Identified, check_controls, identify, rudder_held
from pine.identify.identifiability import dependence, warning
from pine.identify.labels import with_pine_labels
from pine.identify.neural import check_config, fit_neural
from pine.identify.predict import compare, initial_state, predict_history, predict_with
from pine.metrics import force_metrics
from pine.paths import resolve_path
from pine.schema import EKF, FORCES, KNOT, PROPELLER, RTS, RUDDER, STATE_COLUMNS, TIME, TRUE, VELOCITIES
from pine.ship import MMGCoefficients
from pine.simulated import data_path, read_or_simulate, truth_of
from pine.simulator.mmg import MMGModel
from pine.stages.report import StageResult
from pine.voyage.current import WATER, water_relative
from pine.voyage.prepare import voyage_pieces

log = logging.getLogger("pine")

_MMG_FIELDS = {f.name for f in dataclasses.fields(MMGCoefficients)}


@dataclass(frozen=True)
class TrainingRun:
    """One training run: its ``name`` (the maneuver's, or the file's stem), the contract ``table``, its ``meta``
    (sensors and their sigmas) and the ``source`` messages name."""

    name: str
    table: pd.DataFrame
    meta: dict
    source: str
    label: str  # what the run names are made of (maneuver-sensors, or the file's stem)


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: labels (each training run filtered on its own), the identification from
    all of them and the validation maneuvers none of them is, inside the stage's run (PINE's and the neural
    model's trainings log there as they come), models written into ``out``; returns the result to report
    (coefficients.csv, identifiability.csv, predictions.csv, the identified ship, the predictions, figures)."""
    out = Path(out)
    t0 = time.perf_counter()
    ship = instantiate(cfg.ship)
    icfg = OmegaConf.to_object(cfg.identify) if isinstance(cfg.identify, DictConfig) else cfg.identify
    runs, holdout = _training_runs(cfg, ship, icfg)
    sources = _check_inputs(cfg, icfg, runs)  # before any work or MLflow run
    result = StageResult("identify", {}, artifacts=[(out / "ship" / "identified.yaml", "ship")])
    label = "+".join(r.label for r in runs)
    with tracking.stage_run(
        cfg, "identify", run_name=f"{ship.name}-{label}-{icfg.labels}-{icfg.prior}"
    ) as run_:
        metrics: dict[str, float] = {}
        runs = label_runs(cfg, icfg, ship, runs, sources, metrics, out, result)
        runs, holdout = through_the_water(runs, holdout)
        metrics["identify/through_water"] = float(any(WATER[0] in r.table for r in runs))
        validation = _validation_runs(cfg, ship, {r.name for r in runs}, result)
        out.mkdir(parents=True, exist_ok=True)
        rows = []
        for s in sources:
            primary = s == icfg.labels
            m = _identify_and_predict(
                cfg,
                dataclasses.replace(icfg, labels=s),
                ship,
                runs,
                validation,
                out,
                result if primary else None,
                holdout,
            )
            metrics.update(m if primary else {f"compare/{s}/{k}": v for k, v in m.items()})
            rows.append(estimator_row(s, m))
        if len(sources) > 1:
            result.tables["estimators.csv"] = pd.DataFrame(rows)
        if icfg.neural.enabled:  # the polynomial against the neural model, both from the primary labels
            neural = _neural(cfg, icfg, ship, runs[0], validation, out, result)
            metrics.update(neural)
            result.tables["models.csv"] = _models(icfg, metrics, neural)
        result.tables["predictions.csv"] = prediction_table(metrics, list(validation))
        metrics["time/stage_s"] = time.perf_counter() - t0
    shown = {
        k: round(v, 3)
        for k, v in metrics.items()
        if ("/error" in k and "overshoot_" in k or "diameter" in k) and not k.startswith("compare/")
    }
    return dataclasses.replace(
        result,
        metrics=metrics,
        run_id=run_.info.run_id,
        notes=[*result.notes, f"wrote {out / 'coefficients.csv'}; {shown}"],
    )


def through_the_water(
    runs: list[TrainingRun], holdout: list[pd.DataFrame]
) -> tuple[list[TrainingRun], list[pd.DataFrame]]:
    """The labelled runs and held-out pieces with u, v (and u_rts, v_rts) through the water where a voyage log's
    current was estimated (:func:`pine.voyage.current.water_relative`; unchanged elsewhere): the MMG's forces
    are those of the water-relative velocities, while the EKF's labels, from the over-ground motion, stay the
    total forces (in a steady current du - v r is the same over ground and through the water)."""
    return [dataclasses.replace(r, table=water_relative(r.table)) for r in runs], [
        water_relative(p) for p in holdout
    ]


def label_runs(
    cfg, icfg: IdentifyConfig, ship, runs: list[TrainingRun], sources, metrics, out: Path, products
) -> list[TrainingRun]:
    """Every training run with the labels of every source, each run filtered on its own (the EKF runs once per
    run, PINE trains once)."""
    for s in sources:
        lcfg = dataclasses.replace(icfg, labels=s)
        runs = [
            dataclasses.replace(r, table=_with_labels(cfg, lcfg, ship, r, metrics, out, products))
            for r in runs
        ]
    return runs


def _training_runs(
    cfg: DictConfig, ship, icfg: IdentifyConfig
) -> tuple[list[TrainingRun], list[pd.DataFrame]]:
    """(the training runs, the held-out stretches): a voyage log config's training stretch and test pieces
    (:func:`pine.voyage.prepare.voyage_pieces`); else no held-out stretch and the datasets of ``data.paths``,
    or the maneuvers of ``identify.maneuvers`` simulated with the sensors, or the one run of ``data.path`` /
    ``maneuver`` (today's single run)."""
    if "reader" in cfg.data:  # a voyage log: the same preparation as pine voyage's
        if icfg.maneuvers:
            raise ConfigError(
                "a voyage log (data=...) and identify.maneuvers: give the training runs one way"
            )
        vp = voyage_pieces(cfg, ship)
        for note in vp.notes:
            log.info("identify: %s", note)
        name = f"{cfg.data.name}-train"
        train = TrainingRun(name, vp.train_piece.reset_index(drop=True), {}, f"{vp.source} (train)", name)
        return [train], [p.reset_index(drop=True) for p in vp.test_pieces]
    return _dataset_runs(cfg, ship, icfg), []


def _dataset_runs(cfg: DictConfig, ship, icfg: IdentifyConfig) -> list[TrainingRun]:
    if cfg.data.paths and icfg.maneuvers:
        raise ConfigError("data.paths and identify.maneuvers: give the training runs one way, not both")
    if cfg.data.paths:
        out = []
        for path in cfg.data.paths:
            table, meta, name = read_or_simulate(cfg, ship, str(path), None)
            out.append(TrainingRun(name, table, meta, str(path), name))
        return out
    if icfg.maneuvers:
        out = []
        for option in icfg.maneuvers:
            mcfg = load_option("maneuver", str(option))
            table, meta, label = read_or_simulate(cfg, ship, None, mcfg)
            out.append(TrainingRun(meta["maneuver"], table, meta, f"<simulated {meta['maneuver']}>", label))
        return out
    path = data_path(cfg)
    table, meta, label = read_or_simulate(cfg, ship, path, cfg.maneuver)
    name = Path(path).stem if path else meta["maneuver"]
    return [TrainingRun(name, table, meta, path or "<simulated training run>", label)]


def _check_inputs(cfg: DictConfig, icfg: IdentifyConfig, runs: list[TrainingRun]) -> list[str]:
    """The label sources (the primary first), once the controls of every run, the compared sources and the
    neural model's config are known to be usable."""
    for r in runs:
        check_controls(r.table, r.source)
    sources = [icfg.labels, *(s for s in cfg.compare_labels if s != icfg.labels)]
    for s in sources[1:]:
        if s not in LABELS:
            raise ConfigError(f"compare_labels: {s!r} is not a label source ({', '.join(LABELS)})")
    if len(runs) > 1 and "pine" in sources:
        raise ConfigError(
            "identify.labels=pine trains PINE on one run: give one training run, or use rts labels"
        )
    rudder_held(icfg)  # identify.rudder refused before the labelling, not after it
    if icfg.neural.enabled:
        if len(runs) > 1:
            raise ConfigError("identify.neural.enabled=true trains on one run: give one training run")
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
    cfg, icfg: IdentifyConfig, ship, runs: list[TrainingRun], validation, out: Path, products, holdout=()
) -> dict[str, float]:
    """One label source: its label quality, the identification from every training run and the validation
    maneuvers' figures; with ``products`` (the stage's result) also ship/identified.yaml, and coefficients.csv,
    identifiability.csv, predicted_<maneuver>.csv and figures for the reporter."""
    metrics: dict[str, float] = {}
    tables = [r.table for r in runs]
    truths, suffix = [truth_of(t) for t in tables], LABELS.get(icfg.labels)
    if (
        all(tr is not None for tr in truths)
        and suffix
        and all(f + suffix in t for t in tables for f in FORCES)
    ):
        truth = {f: np.concatenate([tr[f] for tr in truths]) for f in FORCES}
        labels = {f: np.concatenate([forces_of(t, suffix)[f] for t in tables]) for f in FORCES}
        metrics.update(force_metrics(truth, labels, "labels"))  # label quality over every run
    t1 = time.perf_counter()
    result = identify([(r.table, r.source) for r in runs], ship, icfg)
    metrics["time/identify_s"] = time.perf_counter() - t1
    metrics.update(result.metrics)
    if products is not None:
        products.tables["coefficients.csv"] = result.table
        _write_ship(result, out / "ship" / "identified.yaml")
    t2 = time.perf_counter()
    params = MMGModel(result.identified_ship()).params
    predict = lambda run, s0: predict_history(params, run, s0, cfg.predict.max_step)  # noqa: E731
    metrics.update(_validate(cfg, ship, predict, validation, products))
    if holdout:
        metrics.update(_holdout(cfg, predict, holdout, products))
    metrics["time/predict_s"] = time.perf_counter() - t2
    metrics.update(_identifiability(cfg, ship, result, validation, products))
    return metrics


def _identifiability(cfg, ship, result: Identified, validation, products) -> dict[str, float]:
    """What the data decided (pine.identify.identifiability): identifiability.csv and the bootstrap correlation
    figure; per validation maneuver, the undetermined coefficients its prediction depends on, one warning line
    each."""
    report = result.identifiability
    weak = report.undetermined()
    metrics = {"identifiability/undetermined": float(len(weak))}
    for name, (table, _) in validation.items():
        ref, _ = _reference(table)
        arrays = [ref[c].to_numpy(float) for c in (TIME, *VELOCITIES, RUDDER, PROPELLER)]
        depends = dependence(result.coefficients, list(report.table.parameter), ship, *arrays)
        metrics[f"predict/{name}/undetermined_dependence"] = float(len(set(weak) & set(depends)))
        line = warning(report, depends, name)
        if line is not None and products is not None:
            products.notes.append(line)
            log.warning(line)
    if products is not None:
        products.tables["identifiability.csv"] = report.table
        if cfg.figures and not report.correlation.empty:
            products.figures["identifiability_correlation.png"] = plots.correlation_figure(
                report.correlation, f"{ship.label or ship.name}: bootstrap correlation of the coefficients"
            )
    return metrics


# predictions.csv: one row per validation maneuver, the figure errors of the identified model
PREDICTION_COLUMNS = {
    "overshoot_1_error_deg": "overshoot_1_deg/error",
    "overshoot_2_error_deg": "overshoot_2_deg/error",
    "overshoot_1_time_error_s": "overshoot_1_time_s/error",
    "overshoot_2_time_error_s": "overshoot_2_time_s/error",
    "advance_error_pct": "advance_m/error_pct",
    "tactical_diameter_error_pct": "tactical_diameter_m/error_pct",
    "turn_rate_error_pct": "turn_rate_deg_s/error_pct",
    "drift_end_error_deg": "drift_end_deg/error",
    "heading_rmse_deg": "heading_rmse_deg",
    "predicted_fraction": "predicted_fraction",
    "undetermined_dependence": "undetermined_dependence",
}


def prediction_table(metrics: dict, names: list[str]) -> pd.DataFrame:
    """predictions.csv: each validation maneuver (held out of the fit and of the choice of lambda) with the
    errors of its predicted figures (NaN where the maneuver has no such figure or the prediction did not reach
    it)."""
    rows = []
    for name in names:
        row = {"maneuver": name}
        row.update({c: metrics.get(f"predict/{name}/{k}", math.nan) for c, k in PREDICTION_COLUMNS.items()})
        rows.append(row)
    return pd.DataFrame(rows, columns=["maneuver", *PREDICTION_COLUMNS])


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
    cfg, icfg: IdentifyConfig, ship, run: TrainingRun, metrics, out: Path, products
) -> pd.DataFrame:
    """The run with the force labels of ``identify.labels``: the EKF (+ RTS) is run on it alone when the table
    lacks them (no filter state crosses from one run to the next); for ``pine``, PINE is trained on the run's
    RTS labels first (pine.identify.labels.with_pine_labels) and saved to ``out/pine_model``."""
    table, meta, source = run.table, run.meta, run.source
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
    metrics["time/ekf_s"] = metrics.get("time/ekf_s", 0.0) + time.perf_counter() - t0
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


def _validation_runs(cfg, ship, training: set[str], products) -> dict[str, tuple[pd.DataFrame, float | None]]:
    """name -> (run, check angle [deg] or None): each validation maneuver simulated with the reference ship (and
    the sensors), and each measured run of validation_data; a validation maneuver that is also a training run
    (by name) is left out with a note: it would be no held-out test."""
    runs: dict[str, tuple[pd.DataFrame, float | None]] = {}
    if cfg.validation and ship.mmg is None:
        log.warning(
            "ship %r has no reference mmg: validation maneuvers skipped (give validation_data)", ship.name
        )
    elif cfg.validation:
        for name, mcfg in cfg.validation.items():
            if str(name) in training:
                products.notes.append(
                    f"validation {name} is a training run: not predicted (no held-out test)"
                )
                continue
            table, _, _ = read_or_simulate(cfg, ship, None, mcfg)
            psi = plain(mcfg).get("psi_deg")
            runs[str(name)] = (table, None if psi is None else float(psi))
    for path in cfg.validation_data or []:
        path = resolve_path(path)  # relative to the project root, like every data path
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


def _holdout(cfg, predict, pieces: list[pd.DataFrame], products=None) -> dict[str, float]:
    """The held-out stretches of a voyage cut into windows of ``predict.holdout_window_s`` (the last shorter
    than 90 % of it left out), each predicted open loop by ``predict(window, s0)`` from its measured initial
    state with the recorded rudder and revolutions: the check that works where no force truth exists.
    Heading RMSE [deg] and speed RMSE [kn] per window against the measurement (over ground, or through the
    water where the log's current was estimated: :func:`through_the_water`), beside the RMSE of the heading
    held from the window's start (the baseline a model must beat: ``holdout.csv``); metrics
    ``holdout/{windows, diverged, heading_rmse_deg/{mean, median, p95, max}, speed_rmse_kn/{mean, max},
    heading_within_2deg, heading_held_rmse_deg/mean}``."""
    width = float(cfg.predict.holdout_window_s)
    rows = []
    for i, piece in enumerate(pieces):
        t = piece[TIME].to_numpy(float)
        for k in range(int((t[-1] - t[0]) // width) + 1):
            w = piece[(t >= t[0] + k * width) & (t < t[0] + (k + 1) * width)].reset_index(drop=True)
            if len(w) < 3 or w[TIME].iloc[-1] - w[TIME].iloc[0] < 0.9 * width:
                continue
            pred = predict(w, initial_state(w, cfg.predict.initial_window_s)).table
            ok = np.isfinite(pred["psi"].to_numpy(float))
            dpsi = np.angle(np.exp(1j * (pred["psi"].to_numpy(float)[ok] - w["psi"].to_numpy(float)[ok])))
            speed_p, speed_w = (
                np.hypot(tab["u"].to_numpy(float), tab["v"].to_numpy(float))[ok] for tab in (pred, w)
            )
            psi_w = w["psi"].to_numpy(float)
            held = np.angle(np.exp(1j * (psi_w[0] - psi_w)))  # the baseline: the heading held from the start
            rows.append(
                {
                    "piece": i,
                    "start_s": float(w[TIME].iloc[0]),
                    "duration_s": float(w[TIME].iloc[-1] - w[TIME].iloc[0]),
                    "predicted_fraction": float(ok.mean()),
                    "heading_rmse_deg": math.degrees(float(np.sqrt(np.mean(dpsi**2))))
                    if ok.any()
                    else math.nan,
                    "speed_rmse_kn": float(np.sqrt(np.mean((speed_p - speed_w) ** 2))) / KNOT
                    if ok.any()
                    else math.nan,
                    "heading_held_rmse_deg": math.degrees(float(np.sqrt(np.mean(held**2)))),
                }
            )
    table = pd.DataFrame(rows)
    if products is not None:
        products.tables["holdout.csv"] = table
    if table.empty:
        return {"holdout/windows": 0.0}
    h, v = table["heading_rmse_deg"], table["speed_rmse_kn"]
    return {
        "holdout/windows": float(len(table)),
        "holdout/diverged": float((table["predicted_fraction"] < 1.0).sum()),
        "holdout/heading_rmse_deg/mean": float(h.mean()),
        "holdout/heading_rmse_deg/median": float(h.median()),
        "holdout/heading_rmse_deg/p95": float(h.quantile(0.95)),
        "holdout/heading_rmse_deg/max": float(h.max()),
        "holdout/speed_rmse_kn/mean": float(v.mean()),
        "holdout/speed_rmse_kn/max": float(v.max()),
        "holdout/heading_within_2deg": float((h <= 2.0).mean()),
        "holdout/heading_held_rmse_deg/mean": float(table["heading_held_rmse_deg"].mean()),
    }


def _neural(cfg, icfg: IdentifyConfig, ship, run: TrainingRun, runs, out: Path, products) -> dict:
    """The neural variant on the primary labels: trained (pine.identify.neural), saved to ``out/neural_model``
    (usable as ``simulator.hydrodynamics``), the validation maneuvers predicted with it; metrics ``neural/*``."""
    fit = fit_neural(run.table, ship, icfg, cfg.loss.lambda_d, cfg.loss.lambda_p, run.source)
    fit.net.save(out / "neural_model", fit.info)
    products.artifacts.append((out / "neural_model", "neural_model"))
    t0 = time.perf_counter()
    metrics = dict(fit.metrics)
    predict = lambda run, s0: predict_with(fit.hydro, run, s0, cfg.predict.max_step)  # noqa: E731
    metrics.update(_validate(cfg, ship, predict, runs, products, "_neural"))
    metrics["time/predict_s"] = time.perf_counter() - t0
    return {f"neural/{k}": v for k, v in metrics.items()}
