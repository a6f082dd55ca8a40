"""Optuna storage: SQLite in the project's ``mlruns/`` by default, PostgreSQL (or any SQLAlchemy URL) to share a
study between worker processes on one or many machines.

Every storage is an ``RDBStorage`` with a heartbeat: a worker that dies (killed, preempted) leaves its trial
RUNNING with a heartbeat that stops; after ``grace_period`` seconds any worker marks it FAIL and
``RetryHeartbeatStaleTrialCallback`` queues the same parameters (same ``grid_id``) again, so a restarted search
re-runs exactly the interrupted cell.
"""

from __future__ import annotations

import optuna

from pine.tracking import pinned_storage_url


def make_storage(
    url: str, heartbeat_interval: int = 10, grace_period: int = 30, max_retry: int = 3
) -> optuna.storages.RDBStorage:
    """An RDBStorage with heartbeat-based recovery of trials whose worker died."""
    import warnings

    url = pinned_storage_url(str(url))
    engine_kwargs = {}
    if url.startswith("sqlite"):
        # Several worker processes may write the same SQLite file: wait for the lock instead of failing.
        engine_kwargs = {"connect_args": {"timeout": 60}}
    else:
        engine_kwargs = {"pool_pre_ping": True}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", optuna.exceptions.ExperimentalWarning)
        return optuna.storages.RDBStorage(
            url,
            engine_kwargs=engine_kwargs,
            heartbeat_interval=int(heartbeat_interval),
            grace_period=int(grace_period),
            heartbeat_stale_trial_callback=optuna.storages.RetryHeartbeatStaleTrialCallback(
                max_retry=max_retry
            ),
        )


def postgres_reachable(url: str, timeout: float = 3.0) -> tuple[bool, str]:
    """(True, "") when a PostgreSQL URL accepts a connection, else (False, reason)."""
    try:
        import sqlalchemy

        engine = sqlalchemy.create_engine(
            pinned_storage_url(url), connect_args={"connect_timeout": int(max(1, timeout))}
        )
        with engine.connect() as conn:
            conn.execute(sqlalchemy.text("select 1"))
        engine.dispose()
        return True, ""
    except Exception as exc:  # any driver/network error means: not reachable
        return False, f"{type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else ''}"
