"""``pine finetune``: start from a registered PINE model, train on another ship's data, compare with scratch.

Data: the target ship's runs as in ``pine simulation`` (``data.train``/``data.test`` contract datasets, or
simulated ``train_maneuver``/``test_maneuver`` of ``ship``), EKF-labelled and split 75/25
chronologically by the same library code (:func:`pine.simulated.prepare_simulation`); or a voyage data
config (``data=synthetic_voyage``, ``data=nbp1406_nmea``, ...: the one voyage data preparation of ``pine voyage``,
:func:`pine.voyage.prepare.prepare_voyage`, smoothing and RTS labels included, so both train on the same tables).

Three models are evaluated on the target ship's validation split and test run: the base model as it is
(zero-shot), the fine-tuned model (``trainer.epochs`` epochs from the base weights) and a scratch model of
the same architecture trained with the same budget (epochs, optimizer, data, seed). ``metrics.json`` holds
all three and ``compare/*`` (fine-tuned minus scratch, < 0: fine-tuning is better) on yardsticks in SI that do not
depend on a model's normalization: NRMSE against the truth (simulations), against the eq. 1-3 targets and the EKF
labels of the validation split (``val/nrmse_phys_mean``, ``val/nrmse_ekf_mean``; also for voyage logs). The MLflow run carries the base model URI as the
param ``base_model`` and the tag ``pine.base_model``; the fine-tuned model is logged as ``pine_model/``
(so ``pine export source.stage=finetune`` registers it) and, with ``register.name``, registered directly.
"""

from __future__ import annotations

import logging
import time
from pathlib import Path

import numpy as np
from omegaconf import DictConfig

from pine import tracking
from pine.data import forces_of, has_forces
from pine.deploy.finetune import finetune_pine, scratch_config
from pine.deploy.registry import dt_for, frame_for, load_model, register_model
from pine.metrics import force_metrics, nrmse
from pine.model import fit_pine
from pine.schema import EKF, FORCES
from pine.simulated import prepare_simulation
from pine.stages.report import StageResult
from pine.targets import physics_forces
from pine.voyage.prepare import prepare_voyage

log = logging.getLogger("pine.finetune")


def _eval(model, table, prefix: str) -> dict:
    """Force metrics against the truth X, Y, N; ``table`` may be a list of contiguous pieces (predicted one by one)."""
    pieces = table if isinstance(table, list) else [table]
    if not pieces or not all(f in p.columns and p[f].notna().all() for p in pieces for f in FORCES):
        return {}
    preds = [model.predict(p, prefix) for p in pieces]
    truth = {f: np.concatenate([p[f].to_numpy(float) for p in pieces]) for f in FORCES}
    m = force_metrics(truth, {f: np.concatenate([np.asarray(q[f]) for q in preds]) for f in FORCES}, prefix)
    m[f"{prefix}/nrmse_mean"] = float(np.mean([m[f"{prefix}/{f}/nrmse"] for f in FORCES]))
    return m


def _eval_targets(model, table, ship, physics_cfg, prefix: str) -> dict:
    """Model-independent yardsticks in SI (each model has its own normalization, so their val/loss are in different
    units): NRMSE of the forces against the eq. 1-3 targets (``phys``) and the EKF labels (``ekf``), mean over X, Y, N."""
    pred = model.predict(table, prefix)
    out = {}
    refs = {"phys": physics_forces(table, ship, physics_cfg)}
    if has_forces(table, EKF):
        refs["ekf"] = np.column_stack(list(forces_of(table, EKF).values()))
    for name, ref in refs.items():
        vals = [nrmse(ref[:, i], np.asarray(pred[f])) for i, f in enumerate(FORCES)]
        out[f"{prefix}/nrmse_{name}_mean"] = float(np.mean(vals))
    return out


def target_data(cfg: DictConfig):
    """(ship, train, val, test) of the target ship, prepared by the library as the stage that owns the data does:
    a voyage data config (it names a log ``reader``) as ``pine voyage`` (:func:`pine.voyage.prepare.prepare_voyage`,
    ``test`` = the contiguous test pieces), else as ``pine simulation``
    (:func:`pine.simulated.prepare_simulation`)."""
    if "reader" in cfg.data:  # a voyage log config (VoyageLog), not data=simulated (SimulatedData)
        data = prepare_voyage(cfg)
        return data.ship, data.train, data.val, data.test_pieces

    data = prepare_simulation(cfg)
    return data.ship, data.train, data.val, data.test


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: base, fine-tuned and scratch models evaluated inside the stage's run (the
    two trainings as nested runs), the models written into ``out``; returns the result to report."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()

    base, base_deploy, _ = load_model(cfg.base_model, cfg.tracking)
    ship, train, val, test = target_data(cfg)
    base_uri = str(cfg.base_model)
    metrics: dict = {"time/prepare_s": time.perf_counter() - t0}
    tags = {"pine.base_model": base_uri, "pine.base_ship": base.ship.get("name", ""), "pine.ship": ship.name}
    run_name = f"finetune-{base.ship.get('name')}-to-{ship.name}"
    with tracking.stage_run(cfg, "finetune", run_name=run_name, tags=tags) as parent:
        metrics.update(_eval(base, val, "base/val"))
        metrics.update(_eval_targets(base, val, ship, cfg.physics, "base/val"))
        metrics.update(_eval(base, test, "base/test"))
        ft, sc = _train(cfg, base, train, val, ship)
        for name, fit in (("finetune", ft), ("scratch", sc)):
            metrics.update({f"{name}/{k}": v for k, v in fit.metrics.items()})
            metrics.update(_eval(fit.model, test, f"{name}/test"))
            metrics.update(_eval_targets(fit.model, val, ship, cfg.physics, f"{name}/val"))
        metrics.update(_compare(metrics))
        metrics["compare/epochs"] = int(cfg.trainer.epochs)
        metrics["finetune/inputs_refit"] = 1 if ft.info["inputs"] == "refit" else 0
        model_dir = ft.model.save(out / "models" / "finetuned")
        sc.model.save(out / "models" / "scratch")
        reg = _register(cfg, ft, base_deploy, model_dir, parent.info.run_id) if cfg.register.name else None
        if reg:
            metrics["registry/version"] = int(reg["version"])
        metrics["time/total_s"] = time.perf_counter() - t0
    return StageResult(
        "finetune",
        metrics,
        run_id=parent.info.run_id,
        artifacts=[(model_dir, "pine_model")],
        set_tags={"pine.run_dir": str(out.resolve())},
        lines=_lines(cfg, base, ship, metrics, reg),
        logger="pine.finetune",
    )


def _train(cfg: DictConfig, base, train, val, ship):
    """(fine-tuned fit, scratch fit): the same budget, data and seed, each in its nested training run."""
    import mlflow

    seed = int(cfg.seed)
    with mlflow.start_run(
        run_name="finetune",
        nested=True,
        tags={
            "pine.stage": "finetune",
            "pine.role": "training",
            "pine.method": "finetune",
            "pine.base_model": str(cfg.base_model),
        },
    ):
        ft = finetune_pine(
            base, train, val, ship, cfg.loss, cfg.trainer, cfg.physics, seed=seed, inputs=str(cfg.inputs)
        )
    with mlflow.start_run(
        run_name="scratch",
        nested=True,
        tags={"pine.stage": "finetune", "pine.role": "training", "pine.method": "scratch"},
    ):
        sc = fit_pine(
            train, val, ship, scratch_config(base, cfg.model), cfg.loss, cfg.trainer, cfg.physics, seed=seed
        )
    return ft, sc


def _compare(metrics: dict) -> dict:
    """``compare/<key>``: fine-tuned minus scratch (< 0: fine-tuning is better)."""
    return {
        f"compare/{key}": metrics[f"finetune/{key}"] - metrics[f"scratch/{key}"]
        for key in ("val/nrmse_phys_mean", "val/nrmse_ekf_mean", "val/nrmse_mean", "test/nrmse_mean")
        if f"finetune/{key}" in metrics and f"scratch/{key}" in metrics
    }


def _register(cfg: DictConfig, ft, base_deploy: dict, model_dir: Path, run_id: str) -> dict:
    """The fine-tuned model registered as ``register.name`` (alias ``register.alias``), citing this run."""
    base_uri = str(cfg.base_model)
    params = tracking.config_params(cfg)
    deploy = {
        "frame": frame_for(
            ft.model, base_deploy.get("frame") and {"origin": base_deploy["frame"].get("origin")}, params
        ),
        "dt": dt_for(ft.model, params),
        "provenance": {"source": "finetune", "run_id": run_id, "base_model": base_uri},
        "ship": ft.model.ship,
    }
    tags = {"pine.base_model": base_uri, "pine.source_run_id": run_id}
    return register_model(model_dir, str(cfg.register.name), cfg.register.alias, deploy, tags=tags)


def _lines(cfg: DictConfig, base, ship, metrics: dict, reg: dict | None) -> list[str]:
    """The three models' NRMSE, whether fine-tuning beat scratch and what was registered."""
    lines = [
        f"fine-tuned {base.ship.get('name')} -> {ship.name} for {cfg.trainer.epochs} epochs: "
        + " | ".join(
            f"{n}: test NRMSE {metrics.get(f'{n}/test/nrmse_mean', float('nan')):.4f}, val NRMSE vs eq. 1-3 targets "
            f"{metrics.get(f'{n}/val/nrmse_phys_mean', float('nan')):.4f}"
            for n in ("base", "finetune", "scratch")
        )
    ]
    better = metrics.get(
        "compare/test/nrmse_mean",
        metrics.get("compare/val/nrmse_mean", metrics.get("compare/val/nrmse_phys_mean")),
    )
    if better is not None:
        lines.append(
            f"fine-tuning {'beats' if better < 0 else 'does NOT beat'} the equal-budget scratch run (difference {better:+.4g})"
        )
    if reg:
        lines.append(
            f"registered {reg['name']} version {reg['version']}"
            + (f" as {reg['alias_uri']}" if reg.get("alias_uri") else "")
        )
    return lines
