"""Where MLflow runs are stored: the store URI, the experiment, SQLite WAL mode, retries on a locked store."""

from __future__ import annotations

import contextlib
import logging
import os
from collections.abc import Mapping
from pathlib import Path

from pine.config import TrackingConfig, typed
from pine.config.stages import stage_named
from pine.paths import project_root

log = logging.getLogger("pine.tracking")


def default_tracking_uri() -> str:
    return f"sqlite:///{project_root() / 'mlruns' / 'mlflow.db'}"


def resolve_tracking(cfg: Mapping | None) -> tuple[str, str]:
    """(tracking_uri, artifact_root) from a ``tracking`` config node or mapping (pine.config.TrackingConfig)."""
    tc = typed(TrackingConfig, cfg)
    uri = tc.uri or default_tracking_uri()
    artifact_root = tc.artifact_root
    if not artifact_root:
        if uri.startswith("sqlite:///"):
            artifact_root = str(Path(uri[len("sqlite:///") :]).parent / "artifacts")
        else:
            artifact_root = None  # a server decides
    return uri, artifact_root


def optuna_storage_url(cfg: Mapping | None, explicit: str | None = None) -> str:
    """The Optuna storage of a stage (``pine search``, ``pine ekf-tune``): ``explicit`` when given; else
    ``optuna.db`` next to the stage's SQLite tracking DB (``tracking.uri``); else ``<project>/mlruns/optuna.db``.
    One rule for every stage, so a study sits beside the runs it made; opened as :func:`pinned_storage_url`."""
    if explicit:
        return pinned_storage_url(str(explicit))
    uri, _ = resolve_tracking(cfg)
    folder = (
        Path(uri[len("sqlite:///") :]).parent if uri.startswith("sqlite:///") else project_root() / "mlruns"
    )
    return pinned_storage_url(f"sqlite:///{folder / 'optuna.db'}")


def pinned_storage_url(url: str) -> str:
    """An Optuna storage URL as it is opened: ``postgresql://`` pinned to the installed driver (SQLAlchemy >= 2.1
    defaults to psycopg 3, the project ships psycopg2-binary); a SQLite file's folder created."""
    if url.startswith(("postgresql://", "postgres://")):
        url = "postgresql+" + _pg_driver() + "://" + url.split("://", 1)[1]
    if url.startswith("sqlite:///"):
        Path(url[len("sqlite:///") :]).parent.mkdir(parents=True, exist_ok=True)
    return url


def _pg_driver() -> str:
    import importlib.util

    return "psycopg" if importlib.util.find_spec("psycopg") is not None else "psycopg2"


def configure(cfg: Mapping | None, experiment: str, stage: str | None = None) -> str:
    """Point MLflow at the store and select (creating if needed) ``experiment``, described after ``stage``
    (default: the experiment's name without ``pine-``) when it has no description yet. Returns its id."""
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    import mlflow

    uri, artifact_root = resolve_tracking(cfg)
    if uri.startswith("sqlite:///"):
        Path(uri[len("sqlite:///") :]).parent.mkdir(parents=True, exist_ok=True)
        sqlite_wal(uri)
    mlflow.set_tracking_uri(uri)
    found = mlflow.get_experiment_by_name(experiment)
    if found is None:
        location = None
        if artifact_root:
            Path(artifact_root).mkdir(parents=True, exist_ok=True)
            location = Path(artifact_root, experiment.replace("/", "_")).resolve().as_uri()
        try:
            exp_id = mlflow.create_experiment(experiment, artifact_location=location)
        except Exception:  # created meanwhile by a concurrent worker
            found = mlflow.get_experiment_by_name(experiment)
            if found is None:
                raise
            exp_id = found.experiment_id
    else:
        exp_id = found.experiment_id
    if found is None or "mlflow.note.content" not in found.tags:
        mlflow.MlflowClient().set_experiment_tag(
            exp_id, "mlflow.note.content", describe(stage or experiment.removeprefix("pine-"))
        )
    mlflow.set_experiment(experiment_id=exp_id)
    return exp_id


_WAL_DONE: set[str] = set()


def sqlite_wal(uri: str) -> None:
    """Put a SQLite store in write-ahead-log mode (a property of the file; once per process and file): readers
    then never block the writer, so parallel jobs of a sweep (joblib, Ray) wait less on each other's writes.
    The store must be on a local disk (WAL needs shared memory); over a network file system use a server."""
    import sqlite3

    if uri in _WAL_DONE:
        return
    path = uri[len("sqlite:///") :]
    try:
        with contextlib.closing(sqlite3.connect(path, timeout=60)) as db:
            db.execute("PRAGMA journal_mode=WAL")
        _WAL_DONE.add(uri)
    except sqlite3.Error as exc:  # a read-only or busy file: keep its mode
        log.warning("could not switch %s to WAL mode: %s", path, exc)


def describe(stage: str) -> str:
    """The description of a stage's experiment: what its runs are, from the stage table."""
    found = stage_named(stage)
    what = f"`pine {found.name}`: {found.help}." if found else f"runs of {stage}."
    return (
        f"{what} Each run holds its config (params; the whole resolved config as config.yaml), metrics.json and "
        "figures; a sweep (`-m`) is one parent run with a job per override set, named by its overrides."
    )


def ui_command(cfg: Mapping | None) -> str:
    """The ``mlflow ui`` command line for this store (with its artifact root, which the UI needs to show figures)."""
    uri, artifact_root = resolve_tracking(cfg)
    if not uri.startswith("sqlite:///") and not uri.startswith("file:"):
        return f"open {uri} in a browser"
    extra = f" --default-artifact-root {artifact_root}" if artifact_root else ""
    return f"mlflow ui --backend-store-uri {uri}{extra} --host 127.0.0.1 --port 5000"


def _locked(exc: BaseException) -> bool:
    return "database is locked" in str(exc) or "database table is locked" in str(exc)


def retry_locked(fn, *args, attempts: int = 8, **kwargs):
    """``fn(*args, **kwargs)``, retried with a growing pause while a SQLite store answers "database is locked"
    (jobs of a parallel sweep write one store); any other error, or the last attempt's, propagates."""
    import random
    import time

    for attempt in range(attempts):
        try:
            return fn(*args, **kwargs)
        except Exception as exc:
            if not _locked(exc) or attempt == attempts - 1:
                raise
            log.warning("MLflow store locked (%s); retry %d", type(exc).__name__, attempt + 1)
            time.sleep(min(5.0, 0.1 * 2**attempt) * (0.5 + random.random()))
