"""Trials in packs: ``search.pack_size`` trials of a study trained as one computation (:mod:`pine.model.packed`).

A pack is drawn with Optuna's ask-and-tell: ``study.ask()`` K times (the GridSampler hands out K different cells;
TPE draws K trials from its current model; re-queued trials of a dead worker come first), each trial begun as
alone (:meth:`pine.search.objective.Objective.start`: its values, its config, its MLflow run nested under the
study's parent), the K configs trained together (``search.train_pack``, default
:func:`pine.model.fit_pack.train_models`), each member reporting at the grid's epochs and pruned on its own (a
pruned member leaves the pack), then each trial told its outcome and its MLflow run closed with its history.
Every trial beats its own heartbeat while the pack trains, so a killed worker's trials are re-run after a restart
exactly as with ``search.pack_size=1``.
"""

from __future__ import annotations

import contextlib
import logging
import math
import warnings

import optuna
from optuna.trial import TrialState

from pine.config import ConfigError
from pine.model.fit import log_history
from pine.search.objective import Objective, TrialRun
from pine.search.space import Param, n_cells

log = logging.getLogger("pine")

AUTO_GRID = 25  # cells per pack of a grid: a quarter of the paper grid (so four workers can share it)


def pack_size(scfg, params: list[Param]) -> int:
    """``search.pack_size`` as a number: ``auto`` is :data:`AUTO_GRID` cells for the grid (at most the grid) and
    ``search.n_startup_trials`` for TPE / random (the first pack is the random start-up); 1 trains trials alone."""
    value = scfg.pack_size
    if str(value) == "auto":
        if str(scfg.sampler) == "grid":
            return max(1, min(AUTO_GRID, n_cells(params)))
        return max(1, int(scfg.n_startup_trials))
    try:
        size = int(value)
    except (TypeError, ValueError):
        size = 0
    if size < 1:
        raise ConfigError(f"search.pack_size must be a positive integer or auto, got {value!r}")
    return size


@contextlib.contextmanager
def heartbeats(study: optuna.Study, trials: list[optuna.Trial]):
    """Each trial's heartbeat while the pack trains (what ``study.optimize`` does for one trial)."""
    from optuna.storages._heartbeat import get_heartbeat_thread  # what study.optimize uses for one trial

    with contextlib.ExitStack() as stack:
        for trial in trials:
            stack.enter_context(get_heartbeat_thread(trial._trial_id, study._storage))
        yield


@contextlib.contextmanager
def optimize_loop(study: optuna.Study):
    """Mark the study as inside an optimize loop while a pack asks and tells, as ``study.optimize`` does: the
    GridSampler calls ``study.stop()`` when it tells the last cell (only legal inside that loop), and Optuna
    warns about heartbeats outside it. Our loop (``pine.search.driver.optimize``) decides when to stop."""
    local = study._thread_local
    before = local.in_optimize_loop
    local.in_optimize_loop = True
    try:
        yield
    finally:
        local.in_optimize_loop = before
        study._stop_flag = False


def run_pack(study: optuna.Study, objective: Objective, k: int, train_pack) -> None:
    """Ask ``k`` trials, train them as one pack through ``train_pack(cfgs, data, names, callbacks)``, tell each
    its outcome. A trial whose result is an error other than pruning is FAIL with its error recorded; a
    configuration error of the search itself (no value at a report epoch) is raised after every trial is told."""
    from optuna.storages._heartbeat import is_heartbeat_enabled

    if is_heartbeat_enabled(study._storage):  # as study.optimize does before each trial
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
            optuna.storages.fail_stale_trials(study)
    with optimize_loop(study):
        _run_pack(study, objective, k, train_pack)


def _run_pack(study: optuna.Study, objective: Objective, k: int, train_pack) -> None:
    trials = [study.ask() for _ in range(k)]
    raised: BaseException | None = None
    with heartbeats(study, trials):
        runs: list[TrialRun] = []
        for trial in trials:
            try:
                runs.append(objective.start(trial, fluent=False))
            except optuna.TrialPruned as exc:  # a duplicate cell
                study.tell(trial, state=TrialState.PRUNED)
                log.info("trial %d pruned: %s", trial.number, exc)
            except Exception as exc:  # its config does not compose, its run cannot be opened
                trial.set_user_attr("error", f"{type(exc).__name__}: {exc}"[:1000])
                study.tell(trial, state=TrialState.FAIL)
                log.error("trial %d failed to start: %s: %s", trial.number, type(exc).__name__, exc)
        if not runs:
            return
        try:
            results = train_pack(
                [r.cfg for r in runs],
                objective.data,
                [r.name for r in runs],
                [[objective.callback(r)] for r in runs],
            )
        except Exception as exc:  # the pack as a whole could not be trained: every member failed with it
            results = [exc] * len(runs)
        for run, result in zip(runs, results):
            error = result if isinstance(result, BaseException) else None
            if error is None:
                log_history(result, run.run_id)
            try:
                value = objective.finish(run, error)
            except optuna.TrialPruned:
                study.tell(run.trial, state=TrialState.PRUNED)
                continue
            except Exception as exc:
                study.tell(run.trial, state=TrialState.FAIL)
                raised = raised or exc
                continue
            if math.isnan(value):
                study.tell(run.trial, state=TrialState.FAIL)  # the training failed: its error is recorded
            else:
                study.tell(run.trial, value)
    if raised is not None:
        raise raised
