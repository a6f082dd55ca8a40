"""A stage's MLflow run: named by what differs, opened (nested under a sweep), always closed."""

from __future__ import annotations

import contextlib
from collections.abc import Iterator, Mapping
from typing import Any

from pine.tracking.params import log_config
from pine.tracking.store import configure, retry_locked
from pine.tracking.sweep import _sweep_parent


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
