"""pine ekf-tune: Optuna tuning of the EKF noise on the innovation likelihood; best Q as a config file."""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pine import tracking
from pine.data import chronological_split
from pine.ekf import model, run_ekf
from pine.ekf import tune as ekf_tune
from pine.metrics import force_metrics
from pine.simulated import load_dataset, truth_of

log = logging.getLogger("pine")


def run(cfg: DictConfig, out: Path) -> dict:
    """The stage on a composed config, writing into ``out``. Returns the metrics."""
    import mlflow
    import optuna

    out = Path(out)
    table, meta, ship, label = load_dataset(cfg)
    ekf_cfg = model.settings(cfg.ekf)
    sigmas = meta.get("sensor_sigmas")
    train, _ = chronological_split(table, float(cfg.train_fraction))
    t_cfg = cfg.tune
    params = (
        list(t_cfg.params)
        if t_cfg.params
        else ekf_tune.default_params(model.get_order(ekf_cfg), bool(t_cfg.tune_R))
    )
    study_name = t_cfg.study_name or f"ekf-tune-{ship.name}-{label}"
    storage = ekf_tune.storage_url(cfg.tracking, t_cfg.storage)
    optuna.logging.set_verbosity(optuna.logging.WARNING)

    with tracking.stage_run(cfg, "ekf-tune", run_name=study_name):
        study = optuna.create_study(
            study_name=study_name,
            storage=storage,
            load_if_exists=True,
            direction="minimize",
            sampler=optuna.samplers.TPESampler(seed=int(t_cfg.seed), multivariate=True),
        )
        before = len(study.trials)

        def log_trial(study_, trial):
            if trial.value is not None:
                tracking.log_metrics(
                    {"tune/nll": trial.value, "tune/best_nll": study_.best_value}, step=trial.number
                )

        best = ekf_tune.optimize(
            study,
            train,
            ship,
            ekf_cfg,
            params,
            int(t_cfg.n_trials),
            float(t_cfg.decades),
            sigmas,
            [log_trial],
        )
        r_sig = ekf_tune.resolved_r_sigma(train, ekf_cfg, ship, sigmas)
        _, scale = model.ship_numbers(ship, ekf_cfg["units"])
        best_cfg = ekf_tune.apply_params(ekf_cfg, best, r_sig, scale)
        best_cfg["smoother"] = ekf_cfg["smoother"]
        header = (
            f"EKF noise tuned by pine ekf-tune: study {study_name!r} in {storage}, {len(study.trials)} trials,\n"
            f"best mean innovation NLL {study.best_value:.6g} on the first {cfg.train_fraction:.0%} of {label} ({ship.name}); no ground truth used.\n"
            f"Use: pine ekf 'hydra.searchpath=[file://{out.resolve()}]' ekf={cfg.output}"
        )
        path = out / "ekf" / f"{cfg.output}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(ekf_tune.to_yaml_config(best_cfg, header))
        mlflow.log_artifact(str(path), "ekf")
        mlflow.set_tags({"pine.optuna_study": study_name, "pine.optuna_storage": storage})

        metrics = {
            "tune/best_nll": float(study.best_value),
            "tune/trials": float(len(study.trials)),
            "tune/new_trials": float(len(study.trials) - before),
        }
        metrics.update({f"best/{k}": float(v) for k, v in best.items()})
        # evaluation only (not used by the search): the hand-set and the tuned filter on the whole run
        truth = truth_of(table)
        for tag, c in (("base", ekf_cfg), ("tuned", best_cfg)):
            c = {**c, "smoother": "none"}
            res = run_ekf(table, ship, c, sensor_sigmas=sigmas)
            metrics[f"{tag}/ekf/innovation/nll"] = res.metrics["ekf/innovation/nll"]
            if truth is not None:
                metrics.update({f"{tag}/{k}": v for k, v in force_metrics(truth, res.forces, "ekf").items()})
        tracking.write_metrics_json(metrics, out)
        log.info(
            "study %s: %d trials, best NLL %.4f -> %s; %s",
            study_name,
            len(study.trials),
            study.best_value,
            path,
            {k: round(v, 4) for k, v in metrics.items() if k.endswith("/r2")},
        )
    return metrics
