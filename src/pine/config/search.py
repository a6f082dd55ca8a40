"""Schema of the ``search`` group (``conf/search/``, :mod:`pine.search`): one schema for every sampler (the grid
and TPE options share every key but the TPE's start-up counts), so each refuses unknown keys alike."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING


@dataclass
class SearchParam:
    """One entry of ``search.space`` (pine.search.space.parse_space): a categorical ``grid`` (or ``choices``)
    for every sampler, or a range ``low``..``high`` for TPE / random."""

    name: str = MISSING  # the Optuna parameter and results column
    key: str = MISSING  # the dotted config key a trial overrides
    grid: list[Any] | None = None
    choices: list[Any] | None = None  # the same as grid
    low: float | None = None
    high: float | None = None
    log: bool = False  # ranges: sample log-uniformly
    type: str = "float"  # ranges: float | int


@dataclass
class SearchConfig:
    name: str = MISSING
    title: str | None = None
    base_config: str = "simulation"  # the stage config every trial composes (conf/<base_config>.yaml)
    stage_name: str | None = (
        "simulation-study"  # the stage that trains (for the printed `pine <stage>` usage)
    )
    # fixed for every trial: the paper's configuration, not the default story; train/* curves every 10 epochs
    # (every epoch: 9,000 MLflow points per trial, ~1 s of inserts each, a third of the packed grid's time)
    base_overrides: list[str] = field(
        default_factory=lambda: [
            "experiment=paper_sim",
            "trainer.epochs=3000",
            "trainer.val_every=500",
            "trainer.history_every=10",
        ]
    )
    # cfg -> data, once per process (pine.voyage.prepare.prepare_voyage for a voyage base config)
    prepare: str = "pine.simulated.prepare_simulation"
    # (cfg, data, name, callbacks, log_to_mlflow) -> FitResult
    train: str = "pine.model.train_model"
    # trials trained together as one computation (pine.model.packed): a number, or auto (grid: 25 cells;
    # TPE / random: n_startup_trials); 1 trains each trial alone through `train`
    pack_size: Any = "auto"
    # Python threads a pack trains on (every trial's trainer.pack_threads): auto = the cores of this process shared
    # among $PINE_WORKERS workers (pine.machine.pack_threads) | a number; not part of the study's identity
    pack_threads: Any = "auto"
    # (cfgs, data, names, callbacks) -> [FitResult or exception]; packs are used only with the default `train`
    train_pack: str | None = "pine.model.fit_pack.train_models"
    sampler: str = "grid"  # grid | tpe | random
    pruner: str = "none"  # none | median | hyperband
    pruner_startup_trials: int = 5  # median pruner: trials before pruning
    n_startup_trials: int = 10  # TPE: random trials before the model
    direction: str = "minimize"
    objective: str = "val/nrmse_mean"  # a validation metric, or a sum of them (val/loss_d + val/loss_p)
    value_label: str = "Val. loss (mean NRMSE)"
    report_epochs: list[int] = field(default_factory=lambda: [500, 1000, 1500, 2000, 2500, 3000])
    epochs_key: str | None = "trainer.epochs"  # written into the best config with the best epoch
    n_trials: int | None = None  # None: the grid decides
    # [{name, key, grid: [...]} | {name, key, low, high, log, type}]: each entry a SearchParam, checked by
    # pine.search.space.parse_space (typed Any here, so the study fingerprint keeps the entries as written)
    space: list[Any] = MISSING
    table_rows: list[Any] = field(
        default_factory=list
    )  # the paper's table rows {<params>, epochs, paper}; []: top cells
    # None = sqlite optuna.db next to the MLflow SQLite DB (mlruns/optuna.db by default: pine.tracking.optuna_storage_url);
    # or postgresql://user:pw@host:5432/db
    storage: str | None = None
    study_name: str | None = None  # None = name; same name + storage = same study (resume / share)
    seed: int | None = 0  # sampler seed (every trial trains with the base config's own seed)
    # TPE/random: salt the seed with the process id, so workers draw different trials
    seed_per_worker: bool = True
    # [s]; a worker that stops beating for grace_period s is dead: its trial is re-run
    heartbeat_interval: int = 10
    grace_period: int = 30  # [s]
    max_retry: int = 3  # re-runs of a cell whose worker died
    # stop this process after N trials (None = until the study is done)
    max_trials_per_worker: int | None = None
    plots: bool = True  # Optuna contour / importance / history figures (PNG in the run dir + MLflow)
