"""MLflow tracking shared by every stage: store location, parent/nested runs, params, metrics.json.

Default store: SQLite inside the project's ``mlruns/`` (``sqlite:///<abs>/mlruns/mlflow.db``) with
artifacts in ``mlruns/artifacts``; current MLflow refuses the plain ``./mlruns`` file store.
``tracking.uri=http://host:5000`` (or any MLflow URI) points at a server instead.
"""

from __future__ import annotations

import contextlib
import json
import logging
import math
import os
from collections.abc import Iterator, Mapping
from pathlib import Path
from typing import Any

log = logging.getLogger(__name__)

SWEEP_TAG = "pine.sweep_dir"


def project_root() -> Path:
    """The project checkout (holds ``mlruns/``): $PINE_HOME, else the source tree of this package, else cwd."""
    env = os.environ.get("PINE_HOME")
    if env:
        return Path(env).resolve()
    here = Path(__file__).resolve().parents[2]
    if (here / "pyproject.toml").exists() and (here / "conf").is_dir():
        return here
    return Path.cwd().resolve()


def default_tracking_uri() -> str:
    return f"sqlite:///{project_root() / 'mlruns' / 'mlflow.db'}"


def resolve_tracking(cfg: Mapping | None) -> tuple[str, str]:
    """(tracking_uri, artifact_root) from a ``tracking`` config node or mapping (pine.config.TrackingConfig)."""
    from pine.config import TrackingConfig, typed

    tc = typed(TrackingConfig, cfg)
    uri = tc.uri or default_tracking_uri()
    artifact_root = tc.artifact_root
    if not artifact_root:
        if uri.startswith("sqlite:///"):
            artifact_root = str(Path(uri[len("sqlite:///") :]).parent / "artifacts")
        else:
            artifact_root = None  # a server decides
    return uri, artifact_root


def configure(cfg: Mapping | None, experiment: str) -> str:
    """Point MLflow at the store and select (creating if needed) ``experiment``. Returns its id."""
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


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested dicts/lists (e.g. a resolved Hydra config) to ``a.b.c`` keys."""
    out: dict[str, Any] = {}
    if isinstance(node, Mapping):
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif (
        isinstance(node, (list, tuple)) and node and any(isinstance(v, (Mapping, list, tuple)) for v in node)
    ):
        for i, v in enumerate(node):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = node
    return out


def config_params(cfg) -> dict[str, str]:
    """The resolved config as MLflow params (values stringified and cut to MLflow's 6000-char limit)."""
    from omegaconf import OmegaConf

    container = (
        OmegaConf.to_container(cfg, resolve=True)
        if not isinstance(cfg, Mapping) or hasattr(cfg, "_metadata")
        else cfg
    )
    return {k: str(v)[:6000] for k, v in flatten(container).items()}


SWEEP_PARENT_ENV = "PINE_MLFLOW_SWEEP_PARENT"  # the parent run id, set for every job by SweepParentCallback


def _sweep_dir() -> str | None:
    """The resolved sweep dir of the Hydra multirun this job belongs to; None outside a multirun."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN:
            return None
        return str(Path(hc.sweep.dir).resolve())
    except Exception:
        return None


def _sweep_parent(experiment_id: str, stage: str) -> str | None:
    """In a Hydra multirun, the id of the sweep's parent run: the one :class:`SweepParentCallback` created before
    the jobs started (its id in every job's environment, whichever launcher runs them), else the one found by
    the sweep dir's tag, else one created here."""
    import mlflow

    sweep_dir = _sweep_dir()
    if sweep_dir is None:
        return None
    client = mlflow.MlflowClient()
    given = os.environ.get(SWEEP_PARENT_ENV)
    if given:
        try:
            run = retry_locked(client.get_run, given)
            if run.info.experiment_id == experiment_id and run.data.tags.get(SWEEP_TAG) == sweep_dir:
                return given
        except Exception as exc:  # another store, or deleted: fall back to the tag
            log.warning("sweep parent %s not usable here (%s); looking it up by the sweep dir", given, exc)
    return find_or_create_sweep_parent(experiment_id, stage, sweep_dir)


def find_or_create_sweep_parent(experiment_id: str, stage: str, sweep_dir: str) -> str:
    """The parent run tagged with ``sweep_dir`` in the experiment, created if missing. Creators that raced keep
    the oldest (start time, then run id) and delete their own."""
    import mlflow

    client = mlflow.MlflowClient()
    query = f"tags.`{SWEEP_TAG}` = '{sweep_dir}' and tags.`pine.role` = 'sweep'"

    def search(n: int):
        return retry_locked(
            client.search_runs,
            [experiment_id],
            filter_string=query,
            max_results=n,
            order_by=["attributes.start_time ASC", "attributes.run_id ASC"],
        )

    found = search(1)
    if found:
        return found[0].info.run_id
    parent = retry_locked(
        client.create_run,
        experiment_id,
        run_name=f"{stage}-sweep",
        tags={SWEEP_TAG: sweep_dir, "pine.role": "sweep", "pine.stage": stage},
    )
    retry_locked(client.set_terminated, parent.info.run_id, "FINISHED")
    oldest = search(10)[0].info.run_id
    if oldest != parent.info.run_id:
        retry_locked(client.delete_run, parent.info.run_id)
    return oldest


try:
    from hydra.experimental.callback import Callback as _HydraCallback
except ImportError:  # pragma: no cover - hydra-core < 1.1
    _HydraCallback = object


class SweepParentCallback(_HydraCallback):
    """Hydra callback (conf/hydra/default.yaml): at the start of a multirun, in the launching process, create
    the MLflow parent run of the sweep and hand its id to every job through ``hydra.job.env_set``, so jobs run
    in parallel by any launcher (joblib, Ray, SLURM) nest under one parent without racing to create it."""

    def on_multirun_start(self, config, **kwargs) -> None:
        from omegaconf import open_dict

        from pine.runtime import stage_named

        stage = stage_named(str(config.hydra.job.config_name))
        if (
            stage is None or "tracking" not in config or stage.config == "search"
        ):  # search: one parent per study
            return
        try:
            exp_id = configure(config.tracking, config.tracking.experiment or f"pine-{stage.tracking_name}")
            parent = find_or_create_sweep_parent(
                exp_id, stage.tracking_name, str(Path(config.hydra.sweep.dir).resolve())
            )
        except Exception as exc:  # the jobs find or create it themselves
            log.warning("could not create the MLflow sweep parent before the jobs: %s", exc)
            return
        with open_dict(config):
            config.hydra.job.env_set[SWEEP_PARENT_ENV] = parent


@contextlib.contextmanager
def stage_run(
    cfg, stage: str, run_name: str | None = None, tags: Mapping[str, str] | None = None
) -> Iterator[Any]:
    """Open the stage's MLflow run (nested under the sweep's parent in a multirun), log the config, and
    always close it: FINISHED on success, FAILED on an exception (which propagates)."""
    import mlflow

    experiment = cfg.tracking.experiment or f"pine-{stage}"
    exp_id = retry_locked(configure, cfg.tracking, experiment)
    parent = _sweep_parent(exp_id, stage)
    run = mlflow.start_run(
        run_name=run_name or stage, parent_run_id=parent, tags={"pine.stage": stage, **(tags or {})}
    )
    status = "FAILED"
    try:
        mlflow.log_params(config_params(cfg))
        yield run
        status = "FINISHED"
    finally:
        while mlflow.active_run() is not None:
            mlflow.end_run(status=status)


def close_runs(status: str = "FINISHED") -> None:
    """End every MLflow run still active in this process (a stage that raised inside a nested run, say)."""
    import sys

    if "mlflow" not in sys.modules:  # nothing was tracked: do not pay for the import
        return
    import mlflow

    while mlflow.active_run() is not None:
        mlflow.end_run(status=status)


def log_metrics(metrics: Mapping[str, float], step: int | None = None) -> None:
    """Log finite numeric metrics to the active run (non-finite values are skipped, MLflow rejects NaN)."""
    import mlflow

    clean = {
        k: float(v) for k, v in metrics.items() if isinstance(v, (int, float)) and math.isfinite(float(v))
    }
    if clean:
        mlflow.log_metrics(clean, step=step)


def write_metrics_json(metrics: Mapping[str, Any], run_dir: str | Path, log_to_mlflow: bool = True) -> Path:
    """Write ``metrics.json`` (flat dict, slash-separated names) into the run dir and log the same names."""
    path = Path(run_dir) / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}
    path.write_text(json.dumps(clean, indent=2, sort_keys=True, default=float))
    if log_to_mlflow:
        import mlflow

        if mlflow.active_run() is not None:
            log_metrics(
                {k: v for k, v in metrics.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
            )
            mlflow.log_artifact(str(path))
    return path


def log_figure(fig, name: str) -> None:
    """Log a matplotlib figure as an artifact of the active run and close it."""
    import matplotlib.pyplot as plt
    import mlflow

    if mlflow.active_run() is not None:
        mlflow.log_figure(fig, name)
    plt.close(fig)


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
