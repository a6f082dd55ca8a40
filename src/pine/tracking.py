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

from pine.config import TrackingConfig, typed
from pine.config.stages import stage_named
from pine.paths import project_root

log = logging.getLogger(__name__)

SWEEP_TAG = "pine.sweep_dir"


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


# Hydra's instantiation keys: how an object is built, not what a user compares
INTERNAL_KEYS = frozenset({"_target_", "_convert_", "_partial_", "_recursive_", "_args_"})
# nodes that are not compared as params: where runs are stored, and the compare cases (their own runs)
UNLOGGED = ("tracking", "compare", "hydra")


def canonical(value: Any) -> str:
    """The one string form of a param value, so a search for it finds every run that has it: integral numbers
    without a decimal point (1, 1.0 and 1e0 are all "1"), other floats as Python's shortest repr ("0.1"),
    booleans and None as YAML writes them ("true", "null"), lists as [a, b]."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(canonical(v) for v in value) + "]"
    return str(value)


def params_of(node: Any, prefix: str = "") -> dict[str, str]:
    """A config node (plain mapping) as MLflow params: flattened ``prefix.a.b`` keys, canonical values (cut to
    MLflow's 6000 characters); Hydra's instantiation keys and unset (None) values left out."""
    return {
        k: canonical(v)[:6000]
        for k, v in flatten(node, prefix).items()
        if k.rsplit(".", 1)[-1] not in INTERNAL_KEYS and v is not None
    }


def config_hash(node: Any) -> str:
    """A short stable hash of a config node (the ship's coefficients: runs on the same ship share it)."""
    import hashlib

    return hashlib.sha256(json.dumps(node, sort_keys=True, default=str).encode()).hexdigest()[:12]


def config_params(cfg) -> dict[str, str]:
    """The params a user compares across runs of a stage: the resolved config flattened (:func:`params_of`), the
    ship by ``ship.name`` and ``ship.hash`` (its 40-odd coefficients live in the config artifact), without the
    tracking and compare nodes; ``compare`` as the names of its cases."""
    from omegaconf import OmegaConf

    container = (
        OmegaConf.to_container(cfg, resolve=True)
        if not isinstance(cfg, Mapping) or hasattr(cfg, "_metadata")
        else dict(cfg)
    )
    out = params_of({k: v for k, v in container.items() if k not in UNLOGGED and k != "ship"})
    ship = container.get("ship")
    if isinstance(ship, Mapping):
        out["ship.name"] = canonical(ship.get("name"))
        out["ship.hash"] = config_hash(ship)
    if container.get("compare"):
        out["compare"] = ", ".join(container["compare"])
    return out


def log_config(cfg, limit: bool = True) -> None:
    """The config on the active run: :func:`config_params` as params and the whole resolved config as the
    artifact ``config.yaml`` (the values the params leave out, the ship's coefficients among them)."""
    import mlflow
    from omegaconf import OmegaConf

    mlflow.log_params(config_params(cfg))
    if hasattr(cfg, "_metadata"):
        mlflow.log_text(OmegaConf.to_yaml(cfg, resolve=True), "config.yaml")


def _job_overrides() -> list[str] | None:
    """The overrides of this Hydra job (None outside Hydra)."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return list(HydraConfig.get().overrides.task)
    except Exception:
        return None


# keys that say where a run goes, not what it computes: left out of run names
_PLACE_KEYS = ("tracking.", "hydra.", "figures", "log_models", "workers")


def run_label(default: str) -> str:
    """A run name that says what differs: a sweep job is named by the overrides its sweep varies (those given as
    a list on the command line, e.g. ``loss.lambda_d=0``); a run with overrides by ``default`` and them; else
    ``default``."""
    import sys

    overrides = _job_overrides()
    if not overrides:
        return default
    keys = lambda o: o.split("=", 1)[0].lstrip("+~")  # noqa: E731
    swept = {keys(a) for a in sys.argv[1:] if "=" in a and ("," in a.split("=", 1)[1] or "(" in a)}
    chosen = [o for o in overrides if keys(o) in swept]
    if chosen:
        return " ".join(chosen)
    shown = [o for o in overrides if not keys(o).startswith(_PLACE_KEYS)]
    return " ".join([default, *shown]) if shown else default


def ui_command(cfg: Mapping | None) -> str:
    """The ``mlflow ui`` command line for this store (with its artifact root, which the UI needs to show figures)."""
    uri, artifact_root = resolve_tracking(cfg)
    if not uri.startswith("sqlite:///") and not uri.startswith("file:"):
        return f"open {uri} in a browser"
    extra = f" --default-artifact-root {artifact_root}" if artifact_root else ""
    return f"mlflow ui --backend-store-uri {uri}{extra} --host 127.0.0.1 --port 5000"


def _sweep_overrides() -> dict[str, str]:
    """The overrides a sweep varies, from the command line: {key: "0,1"}."""
    import sys

    return {
        a.split("=", 1)[0].lstrip("+~"): a.split("=", 1)[1]
        for a in sys.argv[1:]
        if "=" in a and ("," in a.split("=", 1)[1] or "(" in a)
    }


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
    swept = _sweep_overrides()
    parent = retry_locked(
        client.create_run,
        experiment_id,
        run_name=f"{stage}-sweep " + " ".join(f"{k}={v}" for k, v in swept.items()),
        tags={
            SWEEP_TAG: sweep_dir,
            "pine.role": "sweep",
            "pine.stage": stage,
            "mlflow.note.content": f"`pine {stage} -m` over "
            + ", ".join(f"{k} in {{{v}}}" for k, v in swept.items()),
        },
    )
    oldest = search(10)[0].info.run_id
    if oldest != parent.info.run_id:  # another creator won the race: keep the oldest
        retry_locked(client.delete_run, parent.info.run_id)
        return oldest
    for key, value in swept.items():
        retry_locked(client.log_param, parent.info.run_id, f"sweep.{key}", value)
    return parent.info.run_id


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

        stage = stage_named(str(config.hydra.job.config_name))
        if (
            stage is None or "tracking" not in config or stage.config == "search"
        ):  # search: one parent per study
            return
        try:
            exp_id = configure(
                config.tracking,
                config.tracking.experiment or f"pine-{stage.tracking_name}",
                stage.tracking_name,
            )
            parent = find_or_create_sweep_parent(
                exp_id, stage.tracking_name, str(Path(config.hydra.sweep.dir).resolve())
            )
        except Exception as exc:  # the jobs find or create it themselves
            log.warning("could not create the MLflow sweep parent before the jobs: %s", exc)
            return
        with open_dict(config):
            config.hydra.job.env_set[SWEEP_PARENT_ENV] = parent


def finish_job(metrics: Mapping[str, Any], headline: tuple[str, ...]) -> None:
    """At the end of a sweep job: its ``headline`` metrics on its own run (already logged with the rest), and the
    sweep parent's summary: ``sweep_summary.csv`` (one row per finished job: its name, its overrides' params,
    the headline metrics), the best job by the first headline metric (tags ``pine.best_job``,
    ``pine.best_run_id``, metrics ``best/<name>``), and the parent's end time = this job's, so its duration is
    the sweep's. Outside a sweep it does nothing."""
    import mlflow

    run = mlflow.active_run()
    if run is None:
        return
    client = mlflow.MlflowClient()
    parent_id = client.get_run(run.info.run_id).data.tags.get("mlflow.parentRunId")
    if not parent_id:
        return
    parent = client.get_run(parent_id)
    if parent.data.tags.get("pine.role") != "sweep":
        return
    import pandas as pd

    jobs = client.search_runs(
        [run.info.experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{parent_id}'", max_results=1000
    )
    swept = [k.removeprefix("sweep.") for k in parent.data.params]
    rows = []
    for job in jobs:
        m = dict(job.data.metrics) if job.info.run_id != run.info.run_id else dict(metrics)
        if job.info.run_id != run.info.run_id and job.info.status != "FINISHED":
            continue
        rows.append(
            {"job": job.info.run_name, "run_id": job.info.run_id}
            | {k: job.data.params.get(k) for k in swept}
            | {k: m.get(k) for k in headline}
        )
    table = pd.DataFrame(rows)
    key = headline[0]
    ranked = table.dropna(subset=[key]).sort_values(key, ascending=False)
    client.log_text(parent_id, table.to_csv(index=False), "sweep_summary.csv")
    if len(ranked):
        best = ranked.iloc[0]
        client.set_tag(parent_id, "pine.best_job", str(best["job"]))
        client.set_tag(parent_id, "pine.best_run_id", str(best["run_id"]))
        log_metrics({f"best/{k}": best[k] for k in headline if pd.notna(best[k])}, run_id=parent_id)
    client.log_metric(parent_id, "sweep/jobs_finished", len(rows))
    client.set_terminated(parent_id, "FINISHED")


@contextlib.contextmanager
def stage_run(
    cfg, stage: str, run_name: str | None = None, tags: Mapping[str, str] | None = None
) -> Iterator[Any]:
    """Open the stage's MLflow run (nested under the sweep's parent in a multirun), log the config, and
    always close it: FINISHED on success, FAILED on an exception (which propagates)."""
    import mlflow

    experiment = cfg.tracking.experiment or f"pine-{stage}"
    exp_id = retry_locked(configure, cfg.tracking, experiment, stage)
    parent = _sweep_parent(exp_id, stage)
    run = mlflow.start_run(
        run_name=run_name or stage, parent_run_id=parent, tags={"pine.stage": stage, **(tags or {})}
    )
    status = "FAILED"
    try:
        log_config(cfg)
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


def shown(value: float) -> float:
    """A metric as the UI should show it: 5 significant digits (metrics.json keeps the full value)."""
    return float(f"{value:.5g}")


def log_metrics(metrics: Mapping[str, float], step: int | None = None, run_id: str | None = None) -> None:
    """Log finite numeric metrics to the active run, or to ``run_id`` (non-finite values are skipped, MLflow
    rejects NaN), rounded to 5 significant digits (:func:`shown`)."""
    import mlflow

    clean = {
        k: shown(float(v))
        for k, v in metrics.items()
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
    }
    if clean:
        mlflow.log_metrics(clean, step=step, run_id=run_id)


def write_metrics_json(
    metrics: Mapping[str, Any], run_dir: str | Path, log_to_mlflow: bool = True, first: tuple[str, ...] = ()
) -> Path:
    """Write ``metrics.json`` (flat dict, slash-separated names) into the run dir and log the same names.

    ``first``: names logged before the others. The store keeps a run's metrics in the order they were first
    logged, and the MLflow UI's Compare > Parallel Coordinates Plot takes its default metric axis from that
    order (the first metric the compared runs share), so a stage's headline metric goes first."""
    path = Path(run_dir) / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}
    path.write_text(json.dumps(clean, indent=2, sort_keys=True, default=float))
    if log_to_mlflow:
        import mlflow

        if mlflow.active_run() is not None:
            ordered = {k: metrics[k] for k in first if k in metrics} | dict(metrics)
            log_metrics(
                {k: v for k, v in ordered.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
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
