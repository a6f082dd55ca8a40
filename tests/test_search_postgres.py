"""Two ``pine search`` workers share one PostgreSQL study: every cell trained once, the work shared, both tables
complete and equal.

The test needs a server: ``tests/pg_service.sh start`` starts a throw-away one and ``PINE_TEST_POSTGRES_URL``
(default ``postgresql://postgres@127.0.0.1:55432/optuna``) points the test at it.
"""

from __future__ import annotations

import json
import os
import subprocess
import uuid

import optuna
import pandas as pd
import pytest
from test_search_workers import ROOT, complete_by_cell, env, pine_search, values

from conftest import fresh_mlflow
from test_search import search_overrides

PG_URL = os.environ.get("PINE_TEST_POSTGRES_URL", "postgresql://postgres@127.0.0.1:55432/optuna")


@pytest.fixture(scope="module")
def postgres_url() -> str:
    from pine.search.storage import postgres_reachable

    ok, why = postgres_reachable(PG_URL)
    if not ok:
        pytest.skip(
            f"PostgreSQL not reachable at {PG_URL} ({why}); start one with tests/pg_service.sh start "
            f"and export PINE_TEST_POSTGRES_URL=$(tests/pg_service.sh url)"
        )
    return PG_URL


@pytest.mark.slow
def test_two_workers_share_one_postgres_study(tmp_path, postgres_url, mlflow_template):
    study_name = f"two_workers_{uuid.uuid4().hex[:8]}"
    space = (
        "[{name:layers,key:model.hidden_layers,grid:[1,2]},{name:neurons,key:model.width,grid:[3]},"
        "{name:activation,key:model.activation,grid:[linear,tanh,relu]}]"
    )
    ov = [
        *search_overrides(
            tmp_path,
            epochs=900,  # a pack trains for seconds: longer than the two workers' start-up skew on a busy machine
            val_every=450,
            report=(450, 900),
            space=space,
            study=study_name,
            mlflow_uri=fresh_mlflow(mlflow_template, tmp_path),
        ),
        f"search.storage={postgres_url}",
        "search.heartbeat_interval=1",
        "search.grace_period=5",
        "search.pack_size=2",  # three packs for two workers (auto would put the six cells in one)
    ]
    procs = [
        subprocess.Popen(
            pine_search([*ov, f"hydra.run.dir={tmp_path / f'worker{i}'}"]),
            cwd=ROOT,
            env=env(),
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
        )
        for i in (1, 2)
    ]
    try:
        errs = [p.communicate(timeout=240)[1].decode() for p in procs]
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    assert [p.returncode for p in procs] == [0, 0], "\n".join(e[-2000:] for e in errs)

    from pine.tracking import pinned_storage_url

    study = optuna.load_study(study_name=study_name, storage=pinned_storage_url(postgres_url))
    by_cell = complete_by_cell(study)
    assert len(by_cell) == 6 and all(len(v) == 1 for v in by_cell.values()), by_cell  # no cell trained twice
    done = [json.loads((tmp_path / f"worker{i}" / "metrics.json").read_text()) for i in (1, 2)]
    trained = [m["search/trainings_this_worker"] for m in done]
    assert sum(trained) == 6 and min(trained) >= 1, trained  # the work was shared
    tables = [values(tmp_path / f"worker{i}" / "search_results.csv") for i in (1, 2)]
    assert (
        len(tables[0]) == 12 and not tables[0].index.duplicated().any()
    )  # a worker waits for the others' cells
    pd.testing.assert_series_equal(tables[0], tables[1])
