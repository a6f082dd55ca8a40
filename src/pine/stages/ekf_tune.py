"""pine ekf-tune: Optuna tuning of the EKF noise on the innovation likelihood; best Q as a config file."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from pine import tracking
from pine.data import chronological_split
from pine.ekf import model, run_ekf
from pine.ekf import tune as ekf_tune
from pine.metrics import force_metrics
from pine.simulated import load_dataset, truth_of
from pine.stages.report import StageResult


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: the study (each trial logged on the stage's run as it ends), the best
    noise as a config file in ``out``; returns the result to report."""
    out = Path(out)
    table, meta, ship, label = load_dataset(cfg)
    ekf_cfg = model.settings(cfg.ekf)
    sigmas = meta.get("sensor_sigmas")
    study_name = cfg.tune.study_name or f"ekf-tune-{ship.name}-{label}"
    storage = tracking.optuna_storage_url(cfg.tracking, cfg.tune.storage)
    with tracking.stage_run(cfg, "ekf-tune", run_name=study_name) as parent:
        study, best, before, best_cfg = _tune(cfg, table, ship, ekf_cfg, sigmas, study_name, storage)
        header = (
            f"EKF noise tuned by pine ekf-tune: study {study_name!r} in {storage}, {len(study.trials)} trials,\n"
            f"best mean innovation NLL {study.best_value:.6g} on the first {cfg.train_fraction:.0%} of {label} ({ship.name}); no ground truth used.\n"
            f"Use: pine ekf 'hydra.searchpath=[file://{out.resolve()}]' ekf={cfg.output}"
        )
        path = out / "ekf" / f"{cfg.output}.yaml"
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(ekf_tune.to_yaml_config(best_cfg, header))
        metrics = {
            "tune/best_nll": float(study.best_value),
            "tune/trials": float(len(study.trials)),
            "tune/new_trials": float(len(study.trials) - before),
            **{f"best/{k}": float(v) for k, v in best.items()},
            **_evaluate(table, ship, sigmas, {"base": ekf_cfg, "tuned": best_cfg}),
        }
    shown = {k: round(v, 4) for k, v in metrics.items() if k.endswith("/r2")}
    return StageResult(
        "ekf-tune",
        metrics,
        run_id=parent.info.run_id,
        artifacts=[(path, "ekf")],
        set_tags={"pine.optuna_study": study_name, "pine.optuna_storage": storage},
        notes=[
            f"study {study_name}: {len(study.trials)} trials, best NLL {study.best_value:.4f} -> {path}; {shown}"
        ],
    )


def _tune(cfg: DictConfig, table, ship, ekf_cfg: dict, sigmas, study_name: str, storage: str):
    """(study, best params, trials before this run, best EKF settings): the Optuna study on the training part,
    resumed from ``storage``; each trial's NLL is logged on the active run."""
    import optuna

    t_cfg = cfg.tune
    train, _ = chronological_split(table, float(cfg.train_fraction))
    params = (
        list(t_cfg.params)
        if t_cfg.params
        else ekf_tune.default_params(model.get_order(ekf_cfg), bool(t_cfg.tune_R))
    )
    optuna.logging.set_verbosity(optuna.logging.WARNING)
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
        study, train, ship, ekf_cfg, params, int(t_cfg.n_trials), float(t_cfg.decades), sigmas, [log_trial]
    )
    r_sig = ekf_tune.resolved_r_sigma(train, ekf_cfg, ship, sigmas)
    _, scale = model.ship_numbers(ship, ekf_cfg["units"])
    best_cfg = ekf_tune.apply_params(ekf_cfg, best, r_sig, scale)
    best_cfg["smoother"] = ekf_cfg["smoother"]
    return study, best, before, best_cfg


def _evaluate(table, ship, sigmas, filters: dict) -> dict:
    """Evaluation only (not used by the search): each filter (the hand-set, the tuned) on the whole run."""
    truth = truth_of(table)
    metrics = {}
    for tag, c in filters.items():
        res = run_ekf(table, ship, {**c, "smoother": "none"}, sensor_sigmas=sigmas)
        metrics[f"{tag}/ekf/innovation/nll"] = res.metrics["ekf/innovation/nll"]
        if truth is not None:
            metrics.update(
                {f"{tag}/{k}": v for k, v in force_metrics(truth, res.forces, "ekf", res.valid).items()}
            )
    return metrics
