"""MLflow tracking shared by every stage: store location, parent/nested runs, params, metrics.json.

Default store: SQLite inside the project's ``mlruns/`` (``sqlite:///<abs>/mlruns/mlflow.db``) with
artifacts in ``mlruns/artifacts``; current MLflow refuses the plain ``./mlruns`` file store.
``tracking.uri=http://host:5000`` (or any MLflow URI) points at a server instead.

Modules, one job each: :mod:`~pine.tracking.store` (the store and the experiment),
:mod:`~pine.tracking.params` (a config as params), :mod:`~pine.tracking.runs` (a stage's run),
:mod:`~pine.tracking.sweep` (a sweep's parent run and summary) and :mod:`~pine.tracking.results` (metrics and
figures).
"""

from pine.tracking.params import (
    INTERNAL_KEYS,
    UNLOGGED,
    canonical,
    config_hash,
    config_params,
    flatten,
    log_config,
    params_of,
)
from pine.tracking.results import log_figure, log_metrics, shown, write_metrics_json
from pine.tracking.runs import close_runs, run_label, stage_run
from pine.tracking.store import (
    configure,
    default_tracking_uri,
    describe,
    optuna_storage_url,
    pinned_storage_url,
    resolve_tracking,
    retry_locked,
    sqlite_wal,
    ui_command,
)
from pine.tracking.sweep import (
    SWEEP_PARENT_ENV,
    SWEEP_TAG,
    SweepParentCallback,
    find_or_create_sweep_parent,
    finish_job,
)

__all__ = [
    "INTERNAL_KEYS",
    "SWEEP_PARENT_ENV",
    "SWEEP_TAG",
    "UNLOGGED",
    "SweepParentCallback",
    "canonical",
    "close_runs",
    "config_hash",
    "config_params",
    "configure",
    "default_tracking_uri",
    "describe",
    "find_or_create_sweep_parent",
    "finish_job",
    "flatten",
    "log_config",
    "log_figure",
    "log_metrics",
    "params_of",
    "resolve_tracking",
    "optuna_storage_url",
    "pinned_storage_url",
    "retry_locked",
    "run_label",
    "shown",
    "sqlite_wal",
    "stage_run",
    "ui_command",
    "write_metrics_json",
]
