"""One trial of ``pine search``: the trial's config composed from the base stage config plus the trial's
overrides (Hydra compose API), trained through the library's training (``search.train``, default
:func:`pine.model.train_model`) on the data ``search.prepare`` made once, validation values reported with
``trial.report`` at the grid's epochs (so one 3000-epoch training gives the six epoch cells of the paper grid)
and pruned between them, each trial an MLflow run nested under the study's parent run.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState

from pine.errors import ConfigError
from pine.search import results as R
from pine.search.space import Param, overrides_for
from pine.search.study import cell, known_cell, safe_url, sqlite_lock
from pine.tracking.params import config_params
from pine.tracking.store import configure, resolve_tracking, retry_locked

log = logging.getLogger("pine")

STUDY_TAG = "pine.optuna_study"


def compose_trial(
    config_name: str, overrides: Sequence[str], conf_dir: str | Path | None = None
) -> DictConfig:
    """Compose ``config_name`` with ``overrides`` (Hydra compose API): inside a running Hydra app (``pine
    search``) on its own search path (config dir, ``hydra.searchpath``), else on the config dir ``conf_dir``."""
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        return compose(config_name=config_name, overrides=list(overrides))
    if conf_dir is None:
        raise ValueError(
            f"composing {config_name!r} outside a running Hydra app needs the config dir (conf_dir=...); "
            "`pine search` composes on its own search path"
        )
    with initialize_config_dir(config_dir=str(Path(conf_dir).resolve()), version_base="1.3"):
        return compose(config_name=config_name, overrides=list(overrides))


def load_callable(path: str | Callable) -> Callable:
    """``search.prepare`` / ``search.train``: a dotted name (``pine.model.train_model``) or a callable."""
    if callable(path):
        return path
    import importlib

    module, _, name = str(path).rpartition(".")
    try:
        fn = getattr(importlib.import_module(module), name, None)
    except ImportError as exc:
        raise ConfigError(
            f"search.prepare/search.train: cannot import {module!r} for {path!r}: {exc}"
        ) from exc
    if not callable(fn):
        raise ConfigError(
            f"search.prepare/search.train: {module} has no function {name!r}; the search prepares the data with "
            f"prepare(cfg) -> data (pine.simulated.prepare_simulation, pine.voyage.prepare.prepare_voyage) and "
            f"trains with train(cfg, data, name, callbacks, log_to_mlflow) (pine.model.train_model)"
        )
    return fn


@contextlib.contextmanager
def _store_lock(tracking_cfg):
    """Serialise the first opening of a SQLite MLflow store between worker processes on one machine: two
    processes creating a fresh store at once race in MLflow's schema migration (alembic CommandError)."""
    uri, _ = resolve_tracking(tracking_cfg)
    with sqlite_lock(uri):
        yield


def parent_run(cfg: DictConfig, study: optuna.Study, storage_url: str) -> str:
    """Find or create the MLflow parent run of this study (shared by every worker and every restart)."""
    import mlflow

    experiment = cfg.tracking.experiment or "pine-search"
    with _store_lock(cfg.tracking):
        exp_id = configure(cfg.tracking, experiment)
    key = f"{safe_url(storage_url)}#{study.study_name}"
    key_hash = hashlib.sha1(key.encode()).hexdigest()[:16]
    client = mlflow.MlflowClient()
    found = client.search_runs([exp_id], filter_string=f"tags.`{STUDY_TAG}` = '{key_hash}'", max_results=1)
    if found:
        return found[0].info.run_id
    run = client.create_run(
        exp_id,
        run_name=f"search-{study.study_name}",
        tags={
            STUDY_TAG: key_hash,
            "pine.stage": "search",
            "pine.role": "search",
            "optuna.study": study.study_name,
            "optuna.storage": safe_url(storage_url),
        },
    )
    for k, v in config_params(cfg).items():
        client.log_param(run.info.run_id, k, v)
    again = client.search_runs(
        [exp_id],
        filter_string=f"tags.`{STUDY_TAG}` = '{key_hash}'",
        max_results=10,
        order_by=["attributes.start_time ASC"],
    )
    if len(again) > 1 and again[0].info.run_id != run.info.run_id:
        # Two workers created it at once: keep the oldest, drop ours.
        client.delete_run(run.info.run_id)
        return again[0].info.run_id
    return run.info.run_id


def _is_retry(trial: optuna.Trial) -> bool:
    """Whether ``trial`` re-runs a trial whose worker died (queued by the storage's heartbeat callback)."""
    frozen = next(t for t in trial.study.get_trials(deepcopy=False) if t.number == trial.number)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.storages.RetryHeartbeatStaleTrialCallback.retried_trial_number(frozen) is not None


def _terminate_stale_run(trial: optuna.Trial) -> None:
    """A retried trial: mark the MLflow run of the dead attempt KILLED (it stayed RUNNING)."""
    old = trial.user_attrs.get("mlflow_run_id")
    if old and _is_retry(trial):
        import mlflow

        try:
            client = mlflow.MlflowClient()
            if client.get_run(old).info.status == "RUNNING":
                client.set_terminated(old, "KILLED")
        except Exception as exc:  # the old run may be in another store
            log.warning("could not close the MLflow run %s of the interrupted attempt: %s", old, exc)


class Objective:
    """Optuna objective: compose the trial config, train through ``train`` on the prepared ``data``, report."""

    def __init__(
        self,
        cfg: DictConfig,
        params: Sequence[Param],
        report_epochs: Sequence[int],
        data: Any,
        train: Callable,
        parent_run_id: str,
        conf_dir: str | Path | None = None,
    ):
        self.cfg, self.scfg, self.params = cfg, cfg.search, list(params)
        self._base_cfg = None  # the composed base config of :meth:`_override_base`
        self.report_epochs = [int(e) for e in report_epochs]
        self.data, self.train, self.parent, self.conf_dir = data, train, parent_run_id, conf_dir
        self.objective_key = str(self.scfg.objective)
        # "val/loss_d + val/loss_p": the objective may be a sum of validation metrics (paper sec. 4: L_d + L_p).
        self.objective_terms = [k.strip() for k in self.objective_key.split("+")]
        self.prune = str(self.scfg.pruner) != "none"
        self.dedupe = str(self.scfg.sampler) == "grid"
        self.trainings = 0

    def duplicate_of(self, trial: optuna.Trial, values: Mapping) -> int | None:
        """The number of another trial that takes the same cell first: a COMPLETE one, or a live (WAITING or
        RUNNING) one with a lower number; None when ``trial`` is the one to train its cell.

        Race-free between workers: trial numbers follow creation, and every worker suggests a trial's values right
        after creating it. A lower-numbered RUNNING trial whose values are not yet in the storage is waited for
        until it has them or its heartbeat goes stale (its worker died: the trial is then FAIL and re-queued), so of
        two trials of one cell exactly the lower-numbered one trains, whichever worker checks first."""
        from optuna.storages._heartbeat import is_heartbeat_enabled

        mine = cell(values, self.params)
        live = (TrialState.WAITING, TrialState.RUNNING, TrialState.COMPLETE)
        heartbeat = is_heartbeat_enabled(trial.study._storage)
        start = time.monotonic()
        deadline = start + 2.0 * max(1.0, float(self.scfg.grace_period))  # a storage without heartbeats
        checked = start
        while True:
            pending = False
            for t in trial.study.get_trials(deepcopy=False, states=live):
                if t.number == trial.number or t.user_attrs.get(R.DUPLICATE_ATTR) is not None:
                    continue
                theirs = known_cell(t, self.params)
                if theirs is None:
                    pending = pending or (t.state == TrialState.RUNNING and t.number < trial.number)
                elif theirs == mine and (t.state == TrialState.COMPLETE or t.number < trial.number):
                    return t.number
            now = time.monotonic()
            if not pending or now > deadline:
                return None
            if heartbeat and now - checked > 1.0:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
                    optuna.storages.fail_stale_trials(trial.study)
                checked = now
            time.sleep(0.05)

    def trial_config(self, values: Mapping) -> DictConfig:
        """The base config with the base overrides and the trial's overrides, as Hydra composes it."""
        trial_overrides = overrides_for(self.params, values)
        trial_cfg = self._override_base(trial_overrides)
        if trial_cfg is None:
            overrides = [*self.scfg.base_overrides, *trial_overrides]
            trial_cfg = compose_trial(str(self.scfg.base_config), overrides, self.conf_dir)
        OmegaConf.set_struct(trial_cfg, False)
        trial_cfg.tracking = OmegaConf.to_container(self.cfg.tracking, resolve=True)
        if (
            "trainer" in trial_cfg
        ):  # the machine's share of a pack: the search's one knob, not part of the study
            trial_cfg.trainer.pack_threads = self.scfg.pack_threads
        return trial_cfg

    def _override_base(self, overrides: Sequence[str]) -> DictConfig | None:
        """The trial config without a new composition, when every trial override only sets an existing value
        (``a.b=v``: dotted, so never a config group; no ``+``/``~`` prefix): a copy of the base composition (made
        once) updated as Hydra applies value overrides (its parser's value, ``OmegaConf.update(merge=True)``).
        A Hydra compose costs ~0.1-0.3 s, a tenth of a packed grid. None: compose the trial instead."""
        import copy
        import re

        from hydra.core.override_parser.overrides_parser import OverridesParser

        if not all(re.fullmatch(r"[A-Za-z_]\w*(\.\w+)+=.*", o, re.S) for o in overrides):
            return None
        if self._base_cfg is None:
            base = compose_trial(str(self.scfg.base_config), list(self.scfg.base_overrides), self.conf_dir)
            self._base_cfg, self._parser = base, OverridesParser.create()
        parsed = self._parser.parse_overrides(list(overrides))
        missing = object()
        if any(OmegaConf.select(self._base_cfg, o.key_or_group, default=missing) is missing for o in parsed):
            return None  # Hydra's own error (a key that is not in the config)
        cfg = copy.deepcopy(self._base_cfg)
        for o in parsed:
            OmegaConf.update(cfg, o.key_or_group, o.value(), merge=True)
        return cfg

    def start(self, trial: optuna.Trial, fluent: bool = True) -> TrialRun:
        """Begin ``trial``: suggest its values, skip a duplicate cell (raises TrialPruned), close the MLflow run of
        an interrupted attempt, compose its config and open its MLflow run nested under the study's parent (the
        active run with ``fluent``, where ``search.train`` logs; else a run addressed by id, for packs)."""
        import mlflow
        from mlflow.entities import Param as RunParam

        values = {p.name: p.suggest(trial) for p in self.params}
        if self.dedupe:
            dup = self.duplicate_of(trial, values)
            if dup is not None:
                trial.set_user_attr(R.DUPLICATE_ATTR, dup)
                log.info("trial %d: cell %s already taken by trial %d, skipped", trial.number, values, dup)
                raise optuna.TrialPruned(f"duplicate of trial {dup}")
        _terminate_stale_run(trial)
        trial_cfg = self.trial_config(values)
        tags = {
            "pine.stage": "search",
            "optuna.trial": str(trial.number),
            "optuna.study": trial.study.study_name,
        }
        name = f"trial-{trial.number}"
        if fluent:
            run_id = mlflow.start_run(run_name=name, parent_run_id=self.parent, tags=tags).info.run_id
        else:
            client = mlflow.MlflowClient()
            experiment_id = client.get_run(self.parent).info.experiment_id
            run_id = retry_locked(
                client.create_run,
                experiment_id,
                run_name=name,
                tags={**tags, "mlflow.parentRunId": self.parent},
            ).info.run_id
        trial.set_user_attr("mlflow_run_id", run_id)
        run = TrialRun(trial, values, trial_cfg, run_id, fluent)
        retry_locked(
            mlflow.MlflowClient().log_batch,
            run_id,
            params=[RunParam(f"trial.{k}", str(v)) for k, v in values.items()],
        )
        self.trainings += 1
        return run

    def callback(self, run: TrialRun) -> Callable[[int, Mapping[str, float]], None]:
        """The validation callback of ``run``'s training: trial.report at the report epochs, prune between them."""

        def callback(epoch: int, metrics: Mapping[str, float]) -> None:
            epoch = int(epoch)
            if epoch not in self.report_epochs or any(k not in metrics for k in self.objective_terms):
                return
            value = float(sum(float(metrics[k]) for k in self.objective_terms))
            run.reported[epoch] = value
            run.wall[str(epoch)] = time.perf_counter() - run.t0
            run.trial.report(value if math.isfinite(value) else math.inf, epoch)
            # at the last report nothing is left to save: the trial completes with its full value
            if self.prune and epoch < max(self.report_epochs) and run.trial.should_prune():
                raise optuna.TrialPruned(f"pruned at epoch {epoch} ({self.objective_key}={value:.4g})")

        return callback

    def finish(self, run: TrialRun, error: BaseException | None) -> float:
        """End ``run`` after its training stopped with ``error`` (None: it finished): record its wall times and
        best value, close its MLflow run, and return the trial's value (its best reported value); re-raises a
        TrialPruned; a training that failed is a result (math.nan: FAIL, the error in the trial's user attrs)."""
        import mlflow

        trial = run.trial
        status = (
            "FINISHED" if error is None else "KILLED" if isinstance(error, optuna.TrialPruned) else "FAILED"
        )
        client = mlflow.MlflowClient()
        trial.set_user_attr(R.WALL_ATTR, run.wall)
        if run.reported:
            retry_locked(client.log_metric, run.run_id, "search/value", min(run.reported.values()))
        if isinstance(error, optuna.TrialPruned):
            retry_locked(client.set_tag, run.run_id, "optuna.state", "PRUNED")
        if run.fluent:
            while mlflow.active_run() is not None:
                mlflow.end_run(status=status)
        else:
            retry_locked(client.set_terminated, run.run_id, status)
        if isinstance(error, optuna.TrialPruned):
            raise error
        if error is not None:
            # A cell that cannot be trained (diverged, bad config) is a result, not a reason to stop the search.
            trial.set_user_attr("error", f"{type(error).__name__}: {error}"[:1000])
            log.error("trial %d (%s) failed: %s: %s", trial.number, run.label, type(error).__name__, error)
            return math.nan  # -> FAIL with the error recorded
        missing = [e for e in self.report_epochs if e not in run.reported]
        if missing:
            raise ValueError(
                f"trial {trial.number}: no {self.objective_key!r} at epochs {missing}; the validation schedule "
                f"(trainer.val_every, trainer.max_epochs of the trial config) must include search.report_epochs={self.report_epochs}"
            )
        best_epoch = min(run.reported, key=lambda e: (run.reported[e], e))
        trial.set_user_attr("best_epoch", best_epoch)
        log.info(
            "trial %d (%s): %s = %.4g at epoch %d (%.1f s)",
            trial.number,
            run.label,
            self.objective_key,
            run.reported[best_epoch],
            best_epoch,
            run.wall[str(max(run.reported))],
        )
        return run.reported[best_epoch]

    def __call__(self, trial: optuna.Trial) -> float:
        """One trial, trained alone through ``search.train`` (``search.pack_size=1``)."""
        run = self.start(trial)
        error = None
        try:
            self.train(run.cfg, self.data, run.name, callbacks=(self.callback(run),), log_to_mlflow=True)
        except Exception as exc:
            error = exc
        return self.finish(run, error)


@dataclass
class TrialRun:
    """A trial being trained: its values, composed config, MLflow run, the values it reported at the report
    epochs and the wall time [s] since it started at each."""

    trial: optuna.Trial
    values: dict[str, Any]
    cfg: DictConfig
    run_id: str
    fluent: bool
    reported: dict[int, float] = field(default_factory=dict)
    wall: dict[str, float] = field(default_factory=dict)
    t0: float = field(default_factory=time.perf_counter)

    @property
    def name(self) -> str:
        return f"trial-{self.trial.number}"

    @property
    def label(self) -> str:
        return ", ".join(f"{k}={v}" for k, v in self.values.items())
