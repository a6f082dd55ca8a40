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


def _sweep_parent(experiment_id: str, stage: str) -> str | None:
    """In a Hydra multirun, the id of the sweep's parent run (created by the first job)."""
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode

        hc = HydraConfig.get()
        if hc.mode != RunMode.MULTIRUN:
            return None
        sweep_dir = str(Path(hc.sweep.dir).resolve())
    except Exception:
        return None
    import mlflow

    found = mlflow.search_runs(
        experiment_ids=[experiment_id],
        filter_string=f"tags.`{SWEEP_TAG}` = '{sweep_dir}' and tags.`pine.role` = 'sweep'",
        output_format="list",
        max_results=1,
    )
    if found:
        return found[0].info.run_id
    parent = mlflow.MlflowClient().create_run(
        experiment_id,
        run_name=f"{stage}-sweep",
        tags={SWEEP_TAG: sweep_dir, "pine.role": "sweep", "pine.stage": stage},
    )
    mlflow.MlflowClient().set_terminated(parent.info.run_id, "FINISHED")
    return parent.info.run_id


@contextlib.contextmanager
def stage_run(
    cfg, stage: str, run_name: str | None = None, tags: Mapping[str, str] | None = None
) -> Iterator[Any]:
    """Open the stage's MLflow run (nested under the sweep's parent in a multirun), log the config, and
    always close it: FINISHED on success, FAILED on an exception (which propagates)."""
    import mlflow

    experiment = cfg.tracking.experiment or f"pine-{stage}"
    exp_id = configure(cfg.tracking, experiment)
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
