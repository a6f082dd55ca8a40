"""pine ekf: EKF (+ RTS smoother) on a dataset -> labelled dataset, metrics.json, Fig. 4-like figure, MLflow."""

from __future__ import annotations

import logging
from pathlib import Path

from omegaconf import DictConfig

from pine import plots, tracking
from pine.data import write_dataset
from pine.ekf import model, run_ekf
from pine.ekf.tune import auto_tune
from pine.metrics import force_metrics
from pine.simulated import data_path, load_dataset, truth_of

log = logging.getLogger("pine")


def run(cfg: DictConfig, out: Path) -> dict:
    """The stage on a composed config, writing into ``out``. Returns the metrics."""
    import mlflow

    out = Path(out)
    table, meta, ship, label = load_dataset(cfg)
    # a ship the noise cannot be scaled to is one line before any run
    ekf = model.resolve(cfg.ekf, ship, meta.get("sensor_sigmas"))
    with tracking.stage_run(cfg, "ekf", run_name=f"{ship.name}-{label}-{cfg.ekf.engine}"):
        ekf_cfg, tune_metrics = auto_tune(table, ekf)  # ekf.tune.mode=auto: on this run
        res = run_ekf(table, ekf_cfg, source=data_path(cfg) or label)
        metrics = {**res.metrics, **tune_metrics}
        truth = truth_of(table)
        estimates = {"EKF": res.forces}
        if res.smoothed_forces is not None:
            estimates["RTS"] = res.smoothed_forces
        if truth is not None:
            metrics.update(force_metrics(truth, res.forces, "ekf"))
            if res.smoothed_forces is not None:
                metrics.update(force_metrics(truth, res.smoothed_forces, "rts"))
        meta = {
            **meta,
            "ekf": {
                "engine": res.info["engine"],
                "order": res.info["order"],
                "smoother": cfg.ekf.smoother,
                "R_source": res.info["R_source"],
                "R_sigma": res.r_sigma.tolist(),
                "Q_density": res.q_density.tolist(),  # SI
                "units": res.info["units"],
                "prime_scale": res.info["prime_scale"],
                "tuned_Q": dict(ekf_cfg["Q"]) if tune_metrics else None,
            },
        }
        mlflow.set_tag("pine.ekf.R_source", res.info["R_source"])
        path = write_dataset(res.label(table), out / cfg.output, meta)
        tracking.write_metrics_json(metrics, out)

        mlflow.log_artifact(str(path), "data")
        if cfg.figure:
            title = f"{meta.get('ship_label', ship.name)} {label}: EKF" + (
                " + RTS" if "RTS" in estimates else ""
            )
            fig = plots.forces_figure(table["t"].to_numpy(), truth, estimates, title)
            fig.savefig(out / "fig4_forces.png", dpi=120)
            tracking.log_figure(fig, "fig4_forces.png")
        log.info(
            "wrote %s; %s",
            path,
            {k: round(v, 4) for k, v in metrics.items() if k.endswith("/r2") or k.endswith("nll")},
        )
    return metrics
