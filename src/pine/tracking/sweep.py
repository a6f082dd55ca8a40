"""A Hydra sweep in MLflow: one parent run for the jobs (made before they start) and its summary of them."""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from pine.config.stages import stage_named
from pine.tracking.results import log_metrics
from pine.tracking.store import configure, retry_locked

log = logging.getLogger("pine.tracking")


SWEEP_TAG = "pine.sweep_dir"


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
