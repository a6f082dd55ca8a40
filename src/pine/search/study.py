"""The Optuna study of ``pine search``: sampler, pruner, opening or resuming the study in its storage
(:mod:`pine.search.storage`), the fingerprint that keeps two different searches out of one study, and the grid
bookkeeping (which cells still lack a result) that lets several workers share a grid.

Resume and scale-out come from the storage: the same command against the same storage and study name continues a
study (finished trials kept, the interrupted one re-run once its heartbeat is stale), and several processes on one
PostgreSQL study share the cells.
"""

from __future__ import annotations

import contextlib
import hashlib
import itertools
import json
import logging
import time
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState

from pine.errors import ConfigError
from pine.search import results as R
from pine.search.space import Param, grid_space
from pine.search.storage import make_storage
from pine.tracking import pinned_storage_url

log = logging.getLogger("pine")


def fingerprint(scfg: DictConfig) -> str:
    """What makes two processes' studies the same study: base config, fixed overrides, space, epochs, objective."""
    keys = ("base_config", "base_overrides", "space", "report_epochs", "objective", "sampler", "direction")
    blob = json.dumps(
        {
            k: OmegaConf.to_container(scfg[k], resolve=True) if OmegaConf.is_config(scfg[k]) else scfg[k]
            for k in keys
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha1(blob.encode()).hexdigest()[:12]


def safe_url(url: str) -> str:
    """The storage URL without credentials (for tags and logs)."""
    if "@" in url and "://" in url:
        scheme, rest = url.split("://", 1)
        return f"{scheme}://{rest.split('@', 1)[1]}"
    return url


@contextlib.contextmanager
def sqlite_lock(uri: str):
    """An exclusive file lock next to a ``sqlite:///`` database (no-op for other URLs): fresh worker processes on
    one machine otherwise race creating its tables."""
    if not uri.startswith("sqlite:///"):
        yield
        return
    import fcntl

    lock = Path(uri[len("sqlite:///") :]).with_suffix(".init.lock")
    lock.parent.mkdir(parents=True, exist_ok=True)
    with open(lock, "w") as fh:
        fcntl.flock(fh, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh, fcntl.LOCK_UN)


def make_sampler(scfg: DictConfig, params: Sequence[Param]) -> optuna.samplers.BaseSampler:
    kind = str(scfg.sampler)
    seed = scfg.seed
    if kind != "grid" and seed is not None and scfg.seed_per_worker:
        # Workers with one seed would draw the same random start-up trials: salt it with the process id.
        import os

        seed = (int(seed) * 1_000_003 + os.getpid()) % 2**32
    if kind == "grid":
        return optuna.samplers.GridSampler(grid_space(params), seed=seed)
    if kind == "tpe":
        return optuna.samplers.TPESampler(
            seed=seed, n_startup_trials=int(scfg.n_startup_trials), multivariate=True
        )
    if kind == "random":
        return optuna.samplers.RandomSampler(seed=seed)
    raise ConfigError(f"search.sampler must be grid, tpe or random, got {kind!r}")


def make_pruner(scfg: DictConfig, report_epochs: Sequence[int]) -> optuna.pruners.BasePruner:
    kind = str(scfg.pruner)
    if kind == "none":
        return optuna.pruners.NopPruner()
    if kind == "median":
        return optuna.pruners.MedianPruner(
            n_startup_trials=int(scfg.pruner_startup_trials), n_warmup_steps=int(report_epochs[0])
        )
    if kind == "hyperband":
        return optuna.pruners.HyperbandPruner(
            min_resource=int(report_epochs[0]), max_resource=int(report_epochs[-1]), reduction_factor=3
        )
    raise ConfigError(f"search.pruner must be none, median or hyperband, got {kind!r}")


def open_study(scfg: DictConfig, params: Sequence[Param], report_epochs: Sequence[int]) -> optuna.Study:
    """Create or load the study ``scfg.study_name`` in ``scfg.storage``; refuse to mix a different search
    (other space, base config or objective) into an existing study of the same name."""
    name = str(scfg.study_name or scfg.name)
    fp = fingerprint(scfg)
    with sqlite_lock(pinned_storage_url(scfg.storage)):  # table creation races between fresh workers
        for attempt in range(3):
            try:
                storage = make_storage(
                    scfg.storage,
                    int(scfg.heartbeat_interval),
                    int(scfg.grace_period),
                    int(scfg.max_retry),
                )
                study = optuna.create_study(
                    study_name=name,
                    storage=storage,
                    sampler=make_sampler(scfg, params),
                    pruner=make_pruner(scfg, report_epochs),
                    direction=str(scfg.direction),
                    load_if_exists=True,
                )
                break
            except Exception as exc:  # a server DB: another worker creating the tables at the same moment
                if attempt == 2 or isinstance(exc, ValueError):
                    raise
                log.warning(
                    "opening study %r failed (%s: %s); retrying",
                    name,
                    type(exc).__name__,
                    str(exc).splitlines()[0][:200],
                )
                time.sleep(1.0 + attempt)
        old = study.user_attrs.get("fingerprint")
        if old is None:
            study.set_user_attr("fingerprint", fp)
            study.set_user_attr("search", json.dumps(OmegaConf.to_container(scfg, resolve=True), default=str))
    if old is not None and old != fp:
        raise ValueError(
            f"study {name!r} in {safe_url(pinned_storage_url(scfg.storage))} was created by a different search "
            f"(fingerprint {old} != {fp}: space, base config, overrides, epochs or objective differ); "
            f"choose another search.study_name=... or delete the study"
        )
    return study


def cell(values: Mapping[str, Any], params: Sequence[Param]) -> tuple:
    """The grid cell (one value per parameter, in ``params`` order) of a trial's parameter values."""
    return tuple(values.get(p.name) for p in params)


def known_cell(trial: optuna.trial.FrozenTrial, params: Sequence[Param]) -> tuple | None:
    """The cell of ``trial`` as far as the storage knows it now: its suggested values, else the values it was
    queued with (``enqueue_trial``, the heartbeat retry); None while a RUNNING trial has not suggested them yet."""
    names = [p.name for p in params]
    for values in (trial.params, trial.system_attrs.get("fixed_params") or {}):
        if all(n in values for n in names):
            return cell(values, params)
    return None


def grid_todo(study: optuna.Study, params: Sequence[Param], max_retry: int) -> tuple[set, set, int]:
    """(cells without a result, of those the ones RUNNING somewhere, number of WAITING trials). A cell has a
    result when a trial of it is COMPLETE or PRUNED (not as a duplicate), failed with an error, or failed
    ``max_retry + 1`` times (worker deaths)."""
    settled, running, fails = set(), set(), {}
    waiting = 0
    for t in study.get_trials(deepcopy=False):
        c = cell(t.params, params) if t.params else None
        if t.state == TrialState.WAITING:
            waiting += 1
        elif t.state == TrialState.RUNNING and c is not None:
            running.add(c)
        elif (
            t.state in (TrialState.COMPLETE, TrialState.PRUNED) and t.user_attrs.get(R.DUPLICATE_ATTR) is None
        ):
            settled.add(c)
        elif t.state == TrialState.FAIL and c is not None:
            if t.user_attrs.get("error"):
                settled.add(c)
            fails[c] = fails.get(c, 0) + 1
    settled |= {c for c, n in fails.items() if n > max_retry}
    todo = set(itertools.product(*[p.choices for p in params])) - settled
    return todo, todo & running, waiting


def queue_missing_cells(study: optuna.Study, params: Sequence[Param], free: set) -> None:
    """When the GridSampler counts the grid as done (:meth:`optuna.samplers.GridSampler.is_exhausted`) while
    ``free`` cells still lack a result (e.g. a duplicate was pruned while the original died), queue those cells
    explicitly so that the next trials run them."""
    if not study.sampler.is_exhausted(study):
        return
    queued = {known_cell(t, params) for t in study.get_trials(deepcopy=False, states=(TrialState.WAITING,))}
    for c in sorted(free - queued, key=str):
        study.enqueue_trial(dict(zip([p.name for p in params], c)), skip_if_exists=False)
