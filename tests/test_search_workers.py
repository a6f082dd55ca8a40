"""pine search as separate processes: kill-and-restart resumes; two trials of one cell train once (the two
workers sharing one PostgreSQL study are tests/test_search_postgres.py, a file of their own so that pytest-xdist
runs them beside these)."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import optuna
import pandas as pd
import pytest
from optuna.trial import TrialState

from conftest import CONF_DIR, fresh_mlflow
from test_search import search_overrides

ROOT = Path(__file__).resolve().parents[1]
CELL = ["layers", "neurons", "activation"]


def pine_search(overrides: list[str]) -> list[str]:
    return [sys.executable, "-m", "pine.cli", "search", *overrides]


def env() -> dict:
    return {
        **os.environ,
        "PINE_HOME": str(ROOT),
        "OMP_NUM_THREADS": "1",
        "MLFLOW_DISABLE_TELEMETRY": "true",
        "HYDRA_FULL_ERROR": "1",
    }


def complete_by_cell(study: optuna.Study) -> dict[tuple, list[int]]:
    out: dict[tuple, list[int]] = {}
    for t in study.get_trials(states=(TrialState.COMPLETE,)):
        out.setdefault(tuple(t.params[c] for c in CELL), []).append(t.number)
    return out


def values(csv: Path) -> pd.Series:
    df = pd.read_csv(csv)
    return df.set_index([*CELL, "epochs"])["value"].sort_index()


@pytest.mark.slow
@pytest.mark.parametrize("pack_size", [1, 2])
def test_killed_search_resumes_and_equals_an_uninterrupted_run(compose, tmp_path, mlflow_template, pack_size):
    """Trials alone (pack_size=1) or in packs: SIGKILL mid-training, rerun, the interrupted cell is re-run once
    and the table equals an uninterrupted run's (packs: within float tolerance)."""
    from pine.search import run_search

    space = (
        "[{name:layers,key:model.hidden_layers,grid:[1,2,3]},{name:neurons,key:model.width,grid:[3]},"
        "{name:activation,key:model.activation,grid:[tanh]}]"
    )
    # 1200 epochs reported from 300 on: a trial stays 900 epochs between its first report and its end, long
    # enough for the 0.1 s poll to see it, also on a loaded machine (a 500-epoch window, 1000 epochs reported
    # from 500, was missed once in a CI-like run beside a CPU-bound job)
    common = dict(epochs=1200, val_every=300, report=(300, 1200), space=space)
    uri = fresh_mlflow(mlflow_template, tmp_path)
    ov = [
        *search_overrides(tmp_path / "a", mlflow_uri=uri, **common),
        "search.heartbeat_interval=1",
        "search.grace_period=3",
        f"search.pack_size={pack_size}",
    ]
    (tmp_path / "a").mkdir()
    storage = f"sqlite:///{tmp_path / 'a' / 'optuna.db'}"

    proc = subprocess.Popen(
        pine_search([*ov, f"hydra.run.dir={tmp_path / 'run1'}"]),
        cwd=ROOT,
        env=env(),
        start_new_session=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
    )
    killed_trial = None
    deadline = time.monotonic() + 120
    study = None
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            time.sleep(0.02)
            if study is None:  # opened once: a poll is then one query, so a short trial is not missed
                try:
                    study = optuna.load_study(study_name="tiny", storage=storage)
                except Exception:  # not created yet
                    continue
            trials = study.get_trials(deepcopy=False)
            # a trial part-way through its training (it reported epoch 300 of 1200)
            running = [t for t in trials if t.state == TrialState.RUNNING and t.intermediate_values]
            if sum(t.state == TrialState.COMPLETE for t in trials) >= 1 and running:
                os.killpg(proc.pid, signal.SIGKILL)  # mid-training: no chance to clean up
                killed_trial = running[0].number
                killed_at = max(running[0].intermediate_values)  # its last report before the kill
                break
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
    assert killed_trial is not None, (
        f"never saw a running trial after a complete one: {proc.stderr.read().decode()[-2000:]}"
    )
    study = optuna.load_study(study_name="tiny", storage=storage)
    assert study.trials[killed_trial].state == TrialState.RUNNING  # left behind by the dead worker
    n_complete_before = len(study.get_trials(states=(TrialState.COMPLETE,)))
    assert 1 <= n_complete_before < 3

    # the same command again: waits for the stale heartbeat, re-runs the interrupted cell, finishes the grid
    res = subprocess.run(
        pine_search([*ov, f"hydra.run.dir={tmp_path / 'run2'}"]),
        cwd=ROOT,
        env=env(),
        capture_output=True,
        timeout=180,
    )
    assert res.returncode == 0, res.stderr.decode()[-3000:]
    study = optuna.load_study(study_name="tiny", storage=storage)
    assert study.trials[killed_trial].state == TrialState.FAIL
    retries = [t for t in study.trials if t.system_attrs.get("failed_trial") == killed_trial]
    assert (
        len(retries) == 1
        and retries[0].state == TrialState.COMPLETE
        and retries[0].params == study.trials[killed_trial].params
    )
    by_cell = complete_by_cell(study)
    assert len(by_cell) == 3 and all(len(v) == 1 for v in by_cell.values())  # every cell once, none twice
    import mlflow

    client = mlflow.MlflowClient(
        tracking_uri=uri
    )  # the dead attempt's MLflow run is closed as KILLED, the retry's FINISHED
    status = client.get_run(study.trials[killed_trial].user_attrs["mlflow_run_id"]).info.status
    # killed after its last report (the last epoch), the attempt may have closed its run before Optuna heard of it
    assert status == "KILLED" or (killed_at == common["epochs"] and status == "FINISHED"), (status, killed_at)
    assert client.get_run(retries[0].user_attrs["mlflow_run_id"]).info.status == "FINISHED"
    metrics = json.loads((tmp_path / "run2" / "metrics.json").read_text())
    assert metrics["search/trainings_this_worker"] == 3 - n_complete_before

    # an uninterrupted run of the same search gives the same table
    cfg = compose(
        "search",
        [*search_overrides(tmp_path / "b", mlflow_uri=uri, **common), f"search.pack_size={pack_size}"],
    )
    (tmp_path / "b").mkdir()
    run_search(cfg, tmp_path / "ref", conf_dir=CONF_DIR)
    resumed, reference = (
        values(tmp_path / "run2" / "search_results.csv"),
        values(tmp_path / "ref" / "search_results.csv"),
    )
    assert len(reference) == 6
    pd.testing.assert_index_equal(resumed.index, reference.index)
    np.testing.assert_allclose(
        resumed.to_numpy(), reference.to_numpy(), rtol=1e-9 if pack_size == 1 else 1e-5
    )


def test_two_trials_of_one_cell_train_once_whichever_worker_checks_first(tmp_path):
    """The race the two-worker test once lost: worker A has created trial 0 but not yet suggested its values
    (its pack is still opening MLflow runs for earlier trials) when worker B's trial 1, of the same cell, checks.
    B must wait for A's values and give the cell to the lower number; A, checking later, must not count B's
    higher-numbered trial against itself."""
    import threading

    from omegaconf import OmegaConf

    from pine.search.objective import Objective
    from pine.search.space import Param

    params = [
        Param("layers", "model.hidden_layers", choices=(1, 2)),
        Param("act", "model.activation", ("tanh",)),
    ]
    cfg = OmegaConf.create(
        {"search": {"sampler": "grid", "pruner": "none", "objective": "val/loss", "grace_period": 5}}
    )
    objective = Objective(cfg, params, [10], None, None, "parent")
    study = optuna.create_study(  # both asked trials land on the cell (2, tanh)
        storage=f"sqlite:///{tmp_path / 's.db'}",
        study_name="race",
        sampler=optuna.samplers.GridSampler({"layers": [2], "act": ["tanh"]}),
    )

    def suggest(trial):
        return {p.name: p.suggest(trial) for p in params}

    a, b = study.ask(), study.ask()  # both RUNNING; A has no values in the storage yet
    values = suggest(b)
    assert values == {"layers": 2, "act": "tanh"}
    threading.Thread(target=lambda: (time.sleep(0.5), suggest(a))).start()
    t0 = time.monotonic()
    assert objective.duplicate_of(b, values) == a.number  # B waited for A's values
    assert time.monotonic() - t0 >= 0.4
    assert objective.duplicate_of(a, values) is None  # A trains the cell
    study.enqueue_trial({"layers": 1, "act": "tanh"})
    other = study.ask()  # its queued values count before it suggests them
    assert objective.duplicate_of(b, values) == a.number
    assert objective.duplicate_of(other, suggest(other)) is None  # another cell is free
