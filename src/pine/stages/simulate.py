"""pine simulate: one MMG maneuver -> contract dataset with exact forces, zigzag figures, Fig. 3."""

from __future__ import annotations

import logging
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig

from pine import plots, tracking
from pine.data import write_dataset
from pine.simulator import simulate_dataset

log = logging.getLogger("pine")


def run(cfg: DictConfig, out: Path) -> dict:
    """The stage on a composed config, writing into ``out``. Returns the metrics."""
    ship, maneuver, sensors = instantiate(cfg.ship), instantiate(cfg.maneuver), instantiate(cfg.sensors)
    with tracking.stage_run(cfg, "simulate", run_name=f"{ship.name}-{maneuver.name}-{sensors.name}"):
        table, meta, metrics, _ = simulate_dataset(ship, maneuver, sensors, cfg.simulator)
        path = write_dataset(table, Path(out) / cfg.output, meta)
        tracking.write_metrics_json(metrics, out)
        import mlflow

        mlflow.log_artifact(str(path), "data")
        if cfg.figure:
            tracking.log_figure(
                plots.states_figure(
                    {maneuver.name: table}, f"{meta['ship_label']} {maneuver.name} ({sensors.name})"
                ),
                "fig3_states.png",
            )
        log.info(
            "wrote %s (%d samples); %s",
            path,
            len(table),
            {k: round(v, 3) for k, v in metrics.items() if "overshoot" in k and "time" not in k},
        )
    return metrics
