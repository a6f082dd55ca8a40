"""``pine finetune``: start from a registered PINE model, train on another ship's data, compare with scratch.

Data: the target ship's runs as in ``pine simulation`` (``data.train``/``data.test`` contract datasets, or
simulated ``train_maneuver``/``test_maneuver`` of ``ship``), EKF-labelled by the same code
(:func:`pine.stages.simulation.prepare_data`), split 75/25 chronologically.

Three models are evaluated on the target ship's validation split and test run: the base model as it is
(zero-shot), the fine-tuned model (``trainer.epochs`` epochs from the base weights) and a scratch model of
the same architecture trained with the same budget (epochs, optimizer, data, seed). ``metrics.json`` holds
all three and ``compare/*`` (fine-tuned minus scratch). The MLflow run carries the base model URI as the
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

log = logging.getLogger("pine.finetune")

FORCES = ("X", "Y", "N")


def _eval(model, table, prefix: str) -> dict:
    from pine.metrics import force_metrics

    if not all(f in table.columns for f in FORCES):
        return {}
    m = force_metrics({f: table[f].to_numpy(float) for f in FORCES}, model.predict(table, prefix), prefix)
    m[f"{prefix}/nrmse_mean"] = float(np.mean([m[f"{prefix}/{f}/nrmse"] for f in FORCES]))
    return m


def run(cfg: DictConfig, out: Path) -> dict:
    import mlflow

    from pine.deploy.finetune import finetune_pine, scratch_config
    from pine.model import fit_pine
    from pine.stages.estimate import load_model
    from pine.stages.simulation import prepare_data

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    base, base_deploy, _ = load_model(cfg.base_model, cfg.get("tracking"))
    data = prepare_data(cfg)
    seed = int(cfg.get("seed", 0))
    base_uri = str(cfg.base_model)
    run_name = f"finetune-{base.ship.get('name')}-to-{data.ship.name}"
    metrics: dict = {"time/prepare_s": time.perf_counter() - t0}
    with tracking.stage_run(cfg, "finetune", run_name=run_name, tags={"pine.base_model": base_uri, "pine.base_ship": base.ship.get("name", ""),
                                                                     "pine.ship": data.ship.name}) as parent:
        metrics.update(_eval(base, data.val, "base/val"))
        metrics.update(_eval(base, data.test, "base/test"))
        with mlflow.start_run(run_name="finetune", nested=True, tags={"pine.stage": "finetune", "pine.role": "training", "pine.method": "finetune",
                                                                      "pine.base_model": base_uri}):
            ft = finetune_pine(base, data.train, data.val, data.ship, cfg.loss, cfg.trainer, cfg.get("physics"), seed=seed)
        with mlflow.start_run(run_name="scratch", nested=True, tags={"pine.stage": "finetune", "pine.role": "training", "pine.method": "scratch"}):
            sc = fit_pine(data.train, data.val, data.ship, scratch_config(base, cfg.get("model")), cfg.loss, cfg.trainer, cfg.get("physics"), seed=seed)
        for name, fit in (("finetune", ft), ("scratch", sc)):
            metrics.update({f"{name}/{k}": v for k, v in fit.metrics.items()})
            metrics.update(_eval(fit.model, data.test, f"{name}/test"))
        for key in ("val/loss", "val/nrmse_mean", "test/nrmse_mean"):
            if f"finetune/{key}" in metrics and f"scratch/{key}" in metrics:
                metrics[f"compare/{key}"] = metrics[f"finetune/{key}"] - metrics[f"scratch/{key}"]  # < 0: fine-tuning is better
        metrics["compare/epochs"] = int(cfg.trainer.epochs)
        model_dir = ft.model.save(out / "models" / "finetuned")
        sc.model.save(out / "models" / "scratch")
        mlflow.log_artifacts(str(model_dir), "pine_model")
        reg = None
        rc = cfg.get("register") or {}
        if rc.get("name"):
            from pine.deploy.registry import dt_for, frame_for, register_model

            params = tracking.config_params(cfg)
            deploy = {"frame": frame_for(ft.model, base_deploy.get("frame") and {"origin": base_deploy["frame"].get("origin")}, params),
                      "dt": dt_for(ft.model, params), "provenance": {"source": "finetune", "run_id": parent.info.run_id, "base_model": base_uri},
                      "ship": ft.model.ship}
            reg = register_model(model_dir, str(rc.name), rc.get("alias"), deploy, tags={"pine.base_model": base_uri, "pine.source_run_id": parent.info.run_id})
            metrics["registry/version"] = int(reg["version"])
        metrics["time/total_s"] = time.perf_counter() - t0
        mlflow.set_tag("pine.run_dir", str(out.resolve()))
        tracking.write_metrics_json(metrics, out)
    better = metrics.get("compare/test/nrmse_mean", metrics.get("compare/val/loss"))
    print(f"fine-tuned {base.ship.get('name')} -> {data.ship.name} for {cfg.trainer.epochs} epochs: "
          + " | ".join(f"{n}: test NRMSE {metrics.get(f'{n}/test/nrmse_mean', float('nan')):.4f}, val loss {metrics.get(f'{n}/val/loss', float('nan')):.4g}"
                       for n in ("base", "finetune", "scratch") if f"{n}/test/nrmse_mean" in metrics or f"{n}/val/loss" in metrics))
    if better is not None:
        print(f"fine-tuning {'beats' if better < 0 else 'does NOT beat'} the equal-budget scratch run (difference {better:+.4g})")
    if reg:
        print(f"registered {reg['name']} version {reg['version']}" + (f" as {reg['alias_uri']}" if reg.get("alias_uri") else ""))
    return metrics
