"""pine identify: MMG coefficients from a labelled run, bootstrap intervals, validation maneuvers predicted.

Writes coefficients.csv (name, status, prior, identified, 95 % interval, reference, relative error, source),
ship/identified.yaml (a complete ship config: ``pine simulate-maneuver --config-dir <run dir> ship=identified``),
metrics.json, one overlay figure per validation maneuver; all logged to MLflow.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from pine import plots, tracking
from pine.config.identify import IdentifyConfig
from pine.data.dataset import forces_of, read_dataset
from pine.data.simulated import data_path, read_or_simulate, truth_of
from pine.errors import ConfigError
from pine.identify import LABELS, Identified, check_controls, identify
from pine.identify.predict import compare, initial_state, predict_history
from pine.metrics import force_metrics
from pine.runtime import log, plain
from pine.schema import EKF, FORCES, PROPELLER, RUDDER, STATE_COLUMNS, TIME, TRUE, VELOCITIES
from pine.ship import MMGCoefficients
from pine.simulator.mmg import MMGModel

_MMG_FIELDS = {f.name for f in dataclasses.fields(MMGCoefficients)}


def run(cfg: DictConfig, out: Path) -> dict:
    """The stage on a composed config, writing into ``out``. Returns the metrics."""
    out = Path(out)
    t0 = time.perf_counter()
    ship = instantiate(cfg.ship)
    icfg = OmegaConf.to_object(cfg.identify) if isinstance(cfg.identify, DictConfig) else cfg.identify
    source = data_path(cfg) or "<simulated training run>"
    table, meta, label = read_or_simulate(cfg, ship, data_path(cfg), cfg.maneuver)
    check_controls(table, source)  # before any work or MLflow run
    with tracking.stage_run(cfg, "identify", run_name=f"{ship.name}-{label}-{icfg.labels}-{icfg.prior}"):
        metrics: dict[str, float] = {}
        table = _with_labels(cfg, icfg, ship, table, meta, source, metrics)
        truth, suffix = truth_of(table), LABELS.get(icfg.labels)
        if truth is not None and suffix and all(f + suffix in table.columns for f in FORCES):
            metrics.update(force_metrics(truth, forces_of(table, suffix), "labels"))  # label quality
        t1 = time.perf_counter()
        result = identify(table, ship, icfg, source)
        metrics["time/identify_s"] = time.perf_counter() - t1
        metrics.update(result.metrics)
        out.mkdir(parents=True, exist_ok=True)
        result.table.to_csv(out / "coefficients.csv", index=False)
        ship_yaml = _write_ship(result, out / "ship" / "identified.yaml")
        t2 = time.perf_counter()
        metrics.update(_validate(cfg, ship, result, out))
        metrics["time/predict_s"] = time.perf_counter() - t2
        metrics["time/stage_s"] = time.perf_counter() - t0
        tracking.write_metrics_json(metrics, out)
        import mlflow

        mlflow.log_artifact(str(out / "coefficients.csv"))
        mlflow.log_artifact(str(ship_yaml), "ship")
        shown = {
            k: round(v, 3)
            for k, v in metrics.items()
            if "/error" in k and "overshoot_" in k or "diameter" in k
        }
        log.info("wrote %s; %s", out / "coefficients.csv", shown)
    return metrics


def _with_labels(
    cfg, icfg: IdentifyConfig, ship, table: pd.DataFrame, meta: dict, source: str, metrics
) -> pd.DataFrame:
    """The run with the force labels of ``identify.labels``: the EKF (+ RTS) is run when the table lacks them."""
    suffix = LABELS.get(icfg.labels)
    if icfg.labels not in ("ekf", "rts") or f"X{suffix}" in table.columns:
        return table
    if icfg.labels == "rts" and cfg.ekf.smoother != "rts":
        raise ConfigError("identify.labels=rts needs the RTS smoother: set ekf.smoother=rts")
    from pine.ekf import run_ekf
    from pine.ekf.smoothing import with_rts_states
    from pine.ekf.tune import auto_tune

    t0 = time.perf_counter()
    sigmas = meta.get("sensor_sigmas")
    ekf_cfg, tune_metrics = auto_tune(table, ship, cfg.ekf, sigmas)  # ekf.tune.mode=auto: on this run
    metrics.update(tune_metrics)
    res = run_ekf(table, ship, ekf_cfg, sensor_sigmas=sigmas, source=source)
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


def _validate(cfg, ship, result: Identified, out: Path) -> dict[str, float]:
    """Each validation maneuver predicted open loop by the identified model from the measured initial state and
    the measured rudder and revolutions; figures against the truth (or the measurement)."""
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
    params = MMGModel(result.identified_ship()).params
    metrics: dict[str, float] = {}
    for name, (table, psi_check) in runs.items():
        s0 = initial_state(table, cfg.predict.initial_window_s)
        pred = predict_history(params, table, s0, cfg.predict.max_step)
        ref, kind = _reference(table)
        figures = compare(pred.table, ref, psi_check)
        metrics.update({f"predict/{name}/{k}": v for k, v in figures.items()})
        if pred.diverged_at is not None:
            metrics[f"predict/{name}/diverged_at_s"] = pred.diverged_at
        pred.table.to_csv(out / f"predicted_{name}.csv", index=False)
        if cfg.figures and cfg.predict.figures:
            fig = plots.prediction_figure(ref, pred.table, f"{ship.label or ship.name}: {name}", kind)
            fig.savefig(out / f"predicted_{name}.png", dpi=110)
            tracking.log_figure(fig, f"predicted_{name}.png")
    return metrics
