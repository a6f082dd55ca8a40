"""The one reporter of the stages (pine.stages.report): a StageResult's files in the run dir, the same in the
stage's MLflow run, its lines printed; untracked, into a run the stage opened, and with a refusal to raise."""

from __future__ import annotations

import json

import matplotlib.pyplot as plt
import pandas as pd
import pytest

from pine import plots, tracking  # noqa: F401  (plots: the Agg backend)
from pine.stages.report import StageResult, report


def _result(tmp_path, **kw) -> StageResult:
    data = tmp_path / "made.csv"
    data.write_text("a\n1\n")
    fig, ax = plt.subplots()
    ax.plot([0, 1], [0, 1])
    return StageResult(
        "simulate",
        {"a/b": 1.5, "n": 3},
        run_name="the-run",
        tags={"pine.ship": "kass"},
        tables={"t.csv": pd.DataFrame({"x": [1, 2]})},
        texts={"notes.txt": "hello\n"},
        figures={"f.png": fig},
        artifacts=[(data, "data")],
        params={"p": 1},
        set_tags={"pine.k": "v"},
        lines=["done"],
        **kw,
    )


def _runs(uri: str):
    import mlflow

    client = mlflow.MlflowClient(tracking_uri=uri)
    return [r for e in client.search_experiments() for r in client.search_runs([e.experiment_id])], client


def test_the_reporter_writes_logs_and_prints(compose, tracking_overrides, mlflow_uri, tmp_path, capsys):
    out = tmp_path / "run"
    metrics = report(_result(tmp_path), compose("simulate", tracking_overrides), out)
    assert metrics == {"a/b": 1.5, "n": 3}
    assert json.loads((out / "metrics.json").read_text()) == metrics
    assert (out / "t.csv").read_text().splitlines() == ["x", "1", "2"]
    assert (out / "notes.txt").read_text() == "hello\n" and (out / "f.png").stat().st_size > 0
    assert capsys.readouterr().out.splitlines() == ["done"]
    runs, client = _runs(mlflow_uri)
    assert len(runs) == 1 and runs[0].info.run_name == "the-run" and runs[0].info.status == "FINISHED"
    run = runs[0]
    assert run.data.metrics == {"a/b": 1.5, "n": 3.0} and run.data.params["p"] == "1"
    assert run.data.tags["pine.stage"] == "simulate" and run.data.tags["pine.ship"] == "kass"
    assert run.data.tags["pine.k"] == "v"
    arts = {a.path for a in client.list_artifacts(run.info.run_id)}
    assert {"metrics.json", "t.csv", "notes.txt", "f.png", "data"} <= arts


def test_into_the_run_the_stage_opened(compose, tracking_overrides, mlflow_uri, tmp_path):
    cfg = compose("simulate", tracking_overrides)
    with tracking.stage_run(cfg, "simulate", run_name="opened") as run:
        pass
    report(_result(tmp_path, run_id=run.info.run_id), cfg, tmp_path / "run")
    runs, client = _runs(mlflow_uri)
    assert [r.info.run_name for r in runs] == ["opened"] and runs[0].info.status == "FINISHED"
    assert "t.csv" in {a.path for a in client.list_artifacts(run.info.run_id)}


def test_untracked_writes_the_files_then_raises_the_refusal(
    compose, tracking_overrides, mlflow_uri, tmp_path
):
    out = tmp_path / "run"
    with pytest.raises(ValueError, match="refused"):
        report(
            _result(tmp_path, tracked=False, error=ValueError("refused")),
            compose("simulate", tracking_overrides),
            out,
        )
    assert (out / "metrics.json").exists() and (out / "t.csv").exists()
    import mlflow

    client = mlflow.MlflowClient(tracking_uri=mlflow_uri)  # the store (a copy of the template) got no run
    experiments = [e.experiment_id for e in client.search_experiments()]
    assert client.search_runs(experiments) == []
