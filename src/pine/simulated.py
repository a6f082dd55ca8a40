"""The data of a simulation config (``data=simulated``, conf/data/simulated.yaml): maneuver runs simulated with
ship, simulator and sensors, or contract datasets read instead, EKF-labelled and split for training.

``prepare_simulation(cfg)`` is everything before training in ``pine simulation`` (the paper's sec. 3), in
``pine finetune`` with simulated data and in every trial of ``pine search`` on the simulation study:
simulate (or read) the train and test runs, run the EKF on both (:func:`label_with_ekf`), optionally smooth
the PINE inputs (``smooth``) and choose the pseudo-labels (``labels``, :func:`pine.data.labels.with_labels`),
split the train run chronologically. ``load_dataset(cfg)`` is the one run of ``pine ekf`` and ``pine ekf-tune``.
No MLflow calls here.
"""

from __future__ import annotations

import logging
import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig

from pine.config import typed
from pine.config.model import PhysicsConfig
from pine.data.dataset import chronological_split, forces_of, has_forces, read_dataset, sample_interval
from pine.data.labels import with_labels
from pine.ekf import run_ekf
from pine.ekf.model import resolve
from pine.ekf.smoothing import smooth_config, smooth_states, with_rts_states
from pine.ekf.tune import auto_tune
from pine.metrics import force_metrics
from pine.paths import resolve_path
from pine.schema import EKF, FORCES, RTS
from pine.simulator import simulate_dataset
from pine.targets import physics_forces

log = logging.getLogger("pine.simulation")


@dataclass
class SimulationData:
    """Everything the trainings need, computed once per process.

    ship: pine.ship.Ship; train_full: the whole training run with EKF labels; train/val: its chronological
    split; test: the test run with EKF labels; metrics: EKF metrics and wall times; meta: dataset metadata;
    ekf_settings: the settings both runs were filtered with: the ``ekf`` config resolved for the ship and the
    training run's sensors (:func:`pine.ekf.model.resolve`), the ship model's form chosen
    (:func:`pine.ekf.tune.select_ship_model`) and ``ekf.tune`` applied; every later filter (the lag study's, a
    window model's own) starts from them, so it is the filter that made the labels.
    """

    ship: Any
    train_full: pd.DataFrame
    train: pd.DataFrame
    val: pd.DataFrame
    test: pd.DataFrame
    metrics: dict[str, float] = field(default_factory=dict)
    meta: dict[str, dict] = field(default_factory=dict)
    ekf: dict[str, Any] = field(default_factory=dict)
    ekf_settings: Any = None


def truth_of(table: pd.DataFrame) -> dict | None:
    """The true forces {X, Y, N} [N, N m] of a table, or None when it has none (a measured dataset)."""
    return forces_of(table) if has_forces(table) else None


def read_or_simulate(cfg: DictConfig, ship, path, maneuver_cfg) -> tuple[pd.DataFrame, dict, str]:
    """(table, metadata, label): the contract dataset ``path`` (absolute, or relative to the project root as every
    data path: :func:`pine.paths.resolve_path`), or ``maneuver_cfg`` simulated with cfg.sensors and
    cfg.simulator when ``path`` is empty. A dataset made with other mass properties than ``ship``'s is read
    with a warning (the ship config wins)."""
    if path:
        table, meta = read_dataset(resolve_path(path))
        given = meta.get("mass_properties")
        if given and any(
            abs(float(given[k]) - v) > 1e-9 * max(abs(v), 1.0)
            for k, v in ship.mass_properties().items()
            if k in given
        ):
            log.warning(
                "dataset %s was made with mass properties %s, the ship config %r has %s: using the ship config",
                path,
                given,
                ship.name,
                ship.mass_properties(),
            )
        return table, meta, Path(str(path)).stem

    maneuver, sensors = instantiate(maneuver_cfg), instantiate(cfg.sensors)
    table, meta, _, _ = simulate_dataset(ship, maneuver, sensors, cfg.simulator)
    return table, meta, f"{maneuver.name}-{sensors.name}"


def data_path(cfg: DictConfig) -> str | None:
    """``cfg.data.path`` (a contract dataset) as a string, or None when it is empty: simulate instead."""
    return str(cfg.data.path) if cfg.data.path else None


def load_dataset(cfg: DictConfig):
    """(table, metadata, ship, label) of a one-run config (``pine ekf``, ``pine ekf-tune``): ``cfg.data.path``
    read through the contract, or ``cfg.maneuver`` simulated with the configured sensors when it is null."""
    ship = instantiate(cfg.ship)
    table, meta, label = read_or_simulate(cfg, ship, data_path(cfg), cfg.maneuver)
    return table, meta, ship, label


def load_run(cfg: DictConfig, ship, which: str) -> tuple[pd.DataFrame, dict, float]:
    """The ``train`` or ``test`` run: a contract dataset from ``data.<which>`` or ``<which>_maneuver`` simulated.
    (table, meta with its ``source``, wall_s)."""
    t0 = time.perf_counter()
    path = cfg.data[which]
    table, meta, _ = read_or_simulate(cfg, ship, path, cfg[f"{which}_maneuver"])
    source = str(path) if path else f"simulated {meta['maneuver']}"  # the simulator's metadata names it
    return table, {**meta, "source": source}, time.perf_counter() - t0


def label_with_ekf(ekf, table: pd.DataFrame, meta: dict):
    """Run the EKF (pine.ekf.run_ekf) with the settings ``ekf`` (:class:`pine.ekf.model.EKFSettings`) for the
    sensors of ``meta`` and return (labelled table with X_ekf, Y_ekf, N_ekf, EKF result)."""

    res = run_ekf(table, ekf.for_sensors(meta.get("sensor_sigmas")))
    return res.label(table), res


def prepare_simulation(cfg: DictConfig) -> SimulationData:
    """Ship, the two runs with EKF labels, the chronological split and the EKF metrics (no MLflow calls).

    ``smooth`` (not null): after the EKF (which always sees the measured states) u, v, r of both runs are
    replaced by pine.ekf.smoothing.smooth_states (measured values kept in u_raw, v_raw, r_raw), so PINE trains
    and predicts on smoothed states and ``physics/*`` is eq. 1-3 on them; ``labels=rts``: train/val
    pseudo-labels X_ekf... are the RTS-smoothed forces (``ekf/*`` metrics stay the forward filter).
    ``ekf.tune.mode=auto``: the noise is tuned on the training run's innovations (no truth) and both runs are
    filtered with the result (``ekf/tune/*`` metrics)."""

    ship = instantiate(cfg.ship)
    metrics: dict[str, float] = {}
    tables, metas, ekf_res = {}, {}, {}
    physics_cfg = typed(PhysicsConfig, cfg.physics)  # both read once, for both runs
    smooth = smooth_config(cfg.smooth) if cfg.smooth else None
    for which in ("train", "test"):
        table, meta, wall = load_run(cfg, ship, which)
        metrics[f"time/load_{which}_s"] = wall
        t0 = time.perf_counter()
        if which == "train":  # the config read once, for the ship and the training run's sensors
            # the ship model's form chosen on the training run (ekf.ship_model.select), then ekf.tune
            ekf, tune_metrics = auto_tune(table, resolve(cfg.ekf, ship, meta.get("sensor_sigmas")))
            metrics.update(tune_metrics)
        labelled, res = label_with_ekf(ekf, table, meta)
        metrics[f"time/ekf_{which}_s"] = time.perf_counter() - t0
        truth = truth_of(labelled)
        metrics[f"ekf/{which}/warmup_s"] = res.warmup_s
        if truth is not None:  # the forward filter past its warm-up (ekf/<which>/<f>/r2_all: every row)
            metrics.update(force_metrics(truth, forces_of(labelled, EKF), f"ekf/{which}", res.valid))
            if has_forces(labelled, RTS):
                metrics.update(force_metrics(truth, forces_of(labelled, RTS), f"rts/{which}"))
        if smooth:  # the EKF saw the measured states; PINE's inputs and L_p targets are smoothed
            dt = sample_interval(labelled)
            labelled = smooth_states(with_rts_states(labelled, res), smooth, dt, key="smooth")
        if (
            truth is not None
        ):  # reference: eq. 1-3 by finite differences of this run's own states (what L_p fits)
            F = physics_forces(labelled, ship, physics_cfg)
            metrics.update(
                force_metrics(truth, {f: F[:, i] for i, f in enumerate(FORCES)}, f"physics/{which}")
            )
        tables[which], metas[which], ekf_res[which] = labelled, meta, res
    # only the pseudo-labels PINE fits change with labels=rts; ekf/* metrics and Fig. 4 stay the forward filter
    fit_table = with_labels(tables["train"], cfg.labels)
    train, val = chronological_split(fit_table, cfg.data.train_fraction)
    return SimulationData(ship, tables["train"], train, val, tables["test"], metrics, metas, ekf_res, ekf)
