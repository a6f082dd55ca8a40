"""pine simulate: one MMG maneuver -> contract dataset with exact forces, zigzag figures, Fig. 3."""

from __future__ import annotations

from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig

from pine import plots
from pine.data import write_dataset
from pine.simulator import simulate_dataset
from pine.stages.report import StageResult


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config, writing the dataset into ``out``; returns the result to report."""
    ship, maneuver, sensors = instantiate(cfg.ship), instantiate(cfg.maneuver), instantiate(cfg.sensors)
    table, meta, metrics, _ = simulate_dataset(ship, maneuver, sensors, cfg.simulator)
    Path(out).mkdir(parents=True, exist_ok=True)
    path = write_dataset(table, Path(out) / cfg.output, meta)
    title = f"{meta['ship_label']} {maneuver.name} ({sensors.name})"
    shown = {k: round(v, 3) for k, v in metrics.items() if "overshoot" in k and "time" not in k}
    return StageResult(
        "simulate",
        metrics,
        run_name=f"{ship.name}-{maneuver.name}-{sensors.name}",
        logged_figures={"fig3_states.png": plots.states_figure({maneuver.name: table}, title)}
        if cfg.figure
        else {},
        artifacts=[(path, "data")],
        notes=[f"wrote {path} ({len(table)} samples); {shown}"],
    )
