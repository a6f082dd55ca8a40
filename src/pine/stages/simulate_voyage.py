"""``pine simulate-voyage``: the synthetic voyage of the scenario ``cfg.synthetic`` (conf/synthetic/*.yaml) sailed
by ``cfg.ship``: the voyage log and the truth file in the run dir (and ``export_dir``, where
``data=synthetic_voyage`` looks), a track figure and the scenario's figures in ``metrics.json`` and MLflow.

The scenario glue is the library's (:mod:`pine.voyage.scenario`), shared with the voyage data preparation,
which sails ``data.synthetic`` itself when its log is missing.
"""

from __future__ import annotations

import time
from pathlib import Path

from hydra.utils import instantiate
from omegaconf import DictConfig

from pine.paths import resolve_path
from pine.schema import FORCES
from pine.stages.report import StageResult
from pine.voyage.scenario import synthetic_voyage, write_synthetic


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config, writing the log and truth files into ``out``; returns the result."""
    ship = instantiate(cfg.ship)
    syn = cfg.synthetic
    t0 = time.perf_counter()
    log_df, truth, info = synthetic_voyage(ship, syn)
    wall = time.perf_counter() - t0
    out = Path(out)
    paths = [(out / cfg.output.log, out / cfg.output.truth)]
    if cfg.export_dir:
        exp = resolve_path(cfg.export_dir)
        paths.append((exp / Path(cfg.output.log).name, exp / Path(cfg.output.truth).name))
    for lp, tp in paths:
        write_synthetic(log_df, truth, info, lp, tp)
    return StageResult(
        "simulate_voyage",
        _metrics(info, truth, wall),
        run_name=f"{ship.name}-{syn.name}",
        logged_figures={"track.png": _track(log_df, info, syn)} if cfg.figure else {},
        artifacts=[(paths[0][0], "data"), (paths[0][1], "data")],
        notes=[f"wrote {paths[-1][0]} and {paths[-1][1]} ({info['samples']} samples, {wall:.1f} s)"],
        logger="pine.voyage",
    )


def _metrics(info: dict, truth, wall: float) -> dict:
    return {
        "simulate_voyage/samples": float(info["samples"]),
        "simulate_voyage/wall_s": wall,
        "simulate_voyage/rk4_wall_s": info["simulate_wall_s"],
        "simulate_voyage/route_km": info["route_km"],
        "simulate_voyage/mean_speed_kn": info["mean_speed_kn"],
        "simulate_voyage/legs_reached": float(info["legs_reached"]),
        "simulate_voyage/distance_to_last_waypoint_km": info["distance_to_last_waypoint_km"],
        "simulate_voyage/max_drift_deg": info["max_drift_deg"],
        "simulate_voyage/max_rudder_used_deg": info["max_rudder_used_deg"],
        **{f"simulate_voyage/truth_std/{f}": float(truth[f].std()) for f in FORCES},
    }


def _track(log_df, info: dict, syn):
    """The ship's track, lon against lat."""
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 6))
    ax.plot(log_df["lon"], log_df["lat"], lw=0.8)
    ax.set_xlabel("lon [deg]")
    ax.set_ylabel("lat [deg]")
    ax.set_title(f"{info['ship_label']}: synthetic voyage, {syn.duration_h:g} h")
    ax.grid(alpha=0.3)
    return fig
