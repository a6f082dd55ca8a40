"""Optuna architecture search (paper Tables 2 and 4, and TPE beyond them): ``pine search``.

:mod:`~pine.search.study` (sampler, pruner, open/resume, fingerprint, grid bookkeeping), :mod:`~pine.search.storage`
(SQLite / PostgreSQL with heartbeats), :mod:`~pine.search.objective` (one trial: config, training, reports,
pruning, nested MLflow run), :mod:`~pine.search.report` (table, figures, best-config experiment file),
:mod:`~pine.search.driver` (the loop: ``run_search``).
"""

from pine.search.driver import optimize, run_search
from pine.search.objective import Objective, compose_trial
from pine.search.report import summarize
from pine.search.results import best_config_yaml, results_frame, unique_trials
from pine.search.space import Param, grid_space, overrides_for, parse_space
from pine.search.storage import make_storage, postgres_reachable
from pine.search.study import open_study

__all__ = [
    "Objective",
    "Param",
    "best_config_yaml",
    "compose_trial",
    "grid_space",
    "make_storage",
    "open_study",
    "optimize",
    "overrides_for",
    "parse_space",
    "postgres_reachable",
    "results_frame",
    "run_search",
    "summarize",
    "unique_trials",
]
