"""The driver of ``pine search``: open the study (:mod:`pine.search.study`), prepare the base stage's data once
(``search.prepare``), run trials (:mod:`pine.search.objective`) until the study is done, report
(:mod:`pine.search.report`).

Each trial composes the base stage config (``pine simulation`` by default) with the trial's overrides and trains
through the library's training (no second training loop). The same command against the same storage and study
name resumes a study; several processes on one PostgreSQL study share the cells.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Sequence
from pathlib import Path

import optuna
from omegaconf import DictConfig, open_dict
from optuna.trial import TrialState

from pine.config.search import SearchConfig
from pine.machine import setup_threads
from pine.progress import Progress
from pine.search.objective import Objective, compose_trial, load_callable, parent_run
from pine.search.packs import pack_size, run_pack
from pine.search.report import summarize
from pine.search.space import Param, n_cells, parse_space
from pine.search.study import grid_todo, open_study, queue_missing_cells, safe_url
from pine.tracking import optuna_storage_url, pinned_storage_url

log = logging.getLogger("pine")


def optimize(
    study: optuna.Study,
    objective: Objective,
    scfg: DictConfig,
    params: Sequence[Param],
    train_pack: Callable | None = None,
) -> None:
    """Run trials until the study is done: for the grid every cell has a result (waiting for cells that other,
    possibly dead, workers hold until they finish or their heartbeat goes stale); otherwise ``n_trials``. With
    ``train_pack`` and ``search.pack_size`` > 1, trials train in packs (:mod:`pine.search.packs`)."""
    size = pack_size(scfg, params) if train_pack is not None else 1
    hb = max(1, int(scfg.heartbeat_interval))
    max_retry = int(scfg.max_retry)
    max_trials = scfg.max_trials_per_worker  # a budget for this process (used by the resume test)
    done_here = 0

    def budget() -> int | None:
        return None if max_trials is None else int(max_trials) - done_here

    ended = (TrialState.COMPLETE, TrialState.PRUNED)
    progress = Progress(
        f"search {study.study_name}", n_cells(params) if str(scfg.sampler) == "grid" else int(scfg.n_trials)
    )

    def report(study: optuna.Study, _trial) -> None:
        done = study.get_trials(deepcopy=False, states=ended)
        values = [t.value for t in done if t.value is not None]
        best = (min if str(scfg.direction) == "minimize" else max)(values) if values else None
        progress.update(len(done), "" if best is None else f"best {best:.4g}")

    while budget() is None or budget() > 0:
        n_before = len(study.get_trials(deepcopy=False))
        if str(scfg.sampler) == "grid":
            todo, running, waiting = grid_todo(study, params, max_retry)
            if not todo and not waiting:
                break
            free = todo - running
            if not free and not waiting:
                time.sleep(
                    hb
                )  # every open cell is RUNNING elsewhere: wait for it, or for its heartbeat to go stale
                optuna.storages.fail_stale_trials(study)
                continue
            queue_missing_cells(study, params, free)
            n = len(free) + waiting
        else:
            finished = len(study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)))
            failed = [
                t
                for t in study.get_trials(deepcopy=False, states=(TrialState.FAIL,))
                if t.user_attrs.get("error")
            ]
            n = int(scfg.n_trials) - finished
            if n <= 0 or len(failed) > int(scfg.n_trials):
                break
        if budget() is not None:
            n = min(n, budget())
        # n_trials counts for the whole study: stop when all workers together have finished that many.
        stop = (
            []
            if str(scfg.sampler) == "grid"
            else [
                optuna.study.MaxTrialsCallback(
                    int(scfg.n_trials), states=(TrialState.COMPLETE, TrialState.PRUNED)
                )
            ]
        )
        if size > 1:
            run_pack(study, objective, min(size, n), train_pack)
            report(study, None)
        else:
            study.optimize(
                objective,
                n_trials=n,
                gc_after_trial=False,
                show_progress_bar=False,
                callbacks=[*stop, report],
            )
        done_here += len(study.get_trials(deepcopy=False)) - n_before
    progress.close()


def run_search(
    cfg: DictConfig,
    out: str | Path,
    conf_dir: str | Path | None = None,
    prepare: Callable | None = None,
    train: Callable | None = None,
) -> dict:
    """The ``pine search`` stage on a composed config, writing into ``out``. Returns the metrics. ``conf_dir``:
    the config dir trial configs are composed from outside a running Hydra app (``pine search`` uses its own
    search path); ``prepare``/``train`` replace ``search.prepare``/``search.train``."""
    import logging

    setup_threads()
    for name in ("lightning.pytorch.utilities.rank_zero", "lightning.pytorch.accelerators.cuda"):
        logging.getLogger(name).setLevel(logging.WARNING)  # one "GPU available: False" per trial is noise
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    with open_dict(cfg):  # the store's default resolved once: beside the tracking DB (pine.tracking)
        cfg.search.storage = optuna_storage_url(cfg.tracking, cfg.search.storage)
    scfg = cfg.search
    params = parse_space(scfg.space)
    report_epochs = sorted(int(e) for e in scfg.report_epochs)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    storage_url = pinned_storage_url(scfg.storage)
    study = open_study(scfg, params, report_epochs)
    log.info(
        "study %r in %s (%s sampler, %s)",
        study.study_name,
        safe_url(storage_url),
        scfg.sampler,
        f"{n_cells(params)} cells x {len(report_epochs)} epochs"
        if scfg.sampler == "grid"
        else f"{scfg.n_trials} trials",
    )
    prepare = load_callable(prepare or scfg.prepare)
    # packs train through search.train_pack: only when the trials would otherwise train through the library's
    # own train_model (a replaced search.train trains trials alone)
    packable = train is None and scfg.train == SearchConfig.train and scfg.train_pack
    train_pack = load_callable(scfg.train_pack) if packable else None
    train = load_callable(train or scfg.train)
    base_cfg = compose_trial(str(scfg.base_config), list(scfg.base_overrides), conf_dir)
    t0 = time.perf_counter()
    data = prepare(base_cfg)
    t_data = time.perf_counter() - t0
    parent = parent_run(cfg, study, storage_url)
    objective = Objective(cfg, params, report_epochs, data, train, parent, conf_dir)
    t1 = time.perf_counter()
    optimize(study, objective, scfg, params, train_pack)
    t_search = time.perf_counter() - t1
    return summarize(
        cfg,
        study,
        params,
        out,
        parent,
        extra={
            "search/wall_time_s": t_search,
            "search/data_time_s": t_data,
            "search/trainings_this_worker": objective.trainings,
        },
        conf_dir=conf_dir,
    )
