"""MLflow run hygiene: one string per param value, params a user compares, the config as an artifact, run names
and experiment descriptions. Real runs in a real SQLite store (no training: the stage's run is opened and closed)."""

from __future__ import annotations

import re

import pytest

from conftest import fresh_mlflow
from pine import tracking


def test_one_canonical_string_per_value():
    assert tracking.canonical(1) == tracking.canonical(1.0) == tracking.canonical(1e0) == "1"
    assert tracking.canonical(0.1) == "0.1" and tracking.canonical(3e-5) == "3e-05"
    assert tracking.canonical(None) == "null" and tracking.canonical(True) == "true"
    assert tracking.canonical([1.0, 0.5]) == "[1, 0.5]"
    assert tracking.canonical(float("nan")) == "nan"


def test_a_search_for_one_param_value_finds_every_run_that_has_it(compose, mlflow_template, tmp_path):
    """loss.lambda_d is 1.0 in the paper's YAML and 1 on a command line; both runs answer `= '1'`, and the
    params leave out the ship's coefficients and Hydra's keys (they are in config.yaml)."""
    import mlflow

    uri = fresh_mlflow(mlflow_template, tmp_path)
    over = [f"tracking.uri={uri}", "tracking.experiment=pine-simulation-params"]
    configs = {
        "yaml": compose(
            "simulation", ["experiment=paper_sim", *over]
        ),  # lambda_d: 1.0 from conf/loss/pine.yaml
        "cli": compose("simulation", ["experiment=sim_recommended", "loss.lambda_d=1", *over]),
        "other": compose("simulation", ["experiment=sim_recommended", *over]),  # 0.1
    }
    ids = {}
    for name, cfg in configs.items():
        with tracking.stage_run(cfg, "simulation", run_name=name) as run:
            ids[name] = run.info.run_id
    mlflow.set_tracking_uri(uri)
    exp = mlflow.get_experiment_by_name("pine-simulation-params")
    found = mlflow.search_runs([exp.experiment_id], "params.`loss.lambda_d` = '1'", output_format="list")
    assert {r.info.run_id for r in found} == {ids["yaml"], ids["cli"]}
    assert not mlflow.search_runs([exp.experiment_id], "params.`loss.lambda_d` = '1.0'", output_format="list")
    run = mlflow.get_run(ids["yaml"])
    params = run.data.params
    assert not [k for k in params if k.rsplit(".", 1)[-1].startswith("_")], "Hydra keys logged as params"
    assert {k for k in params if k.startswith("ship.")} == {"ship.name", "ship.hash"}
    assert "None" not in params.values() and not [k for k in params if k.startswith("tracking.")]
    assert params["ship.hash"] == mlflow.get_run(ids["cli"]).data.params["ship.hash"]  # same ship, same hash
    text = mlflow.artifacts.load_text(f"runs:/{ids['yaml']}/config.yaml")
    assert "N_vrr" in text and "lambda_d: 1.0" in text  # the whole resolved config, coefficients included
    assert "pine simulation-study" in exp.tags["mlflow.note.content"]  # the experiment has a description


def test_the_headline_metric_is_the_first_a_job_run_holds(compose, mlflow_template, tmp_path):
    """The store keeps a run's metrics in the order first logged; the UI's Compare > Parallel Coordinates Plot
    takes its default metric axis from it (MLflow's ParallelCoordinatesPlotPanel: the first shared metric)."""
    import mlflow

    headline = ("pine_lp_ld/test/X/r2", "pine_lp_ld/test/Y/r2")  # the stage's own: tests/test_ui_browser.py
    uri = fresh_mlflow(mlflow_template, tmp_path)
    cfg = compose("simulation", ["experiment=sim_recommended", f"tracking.uri={uri}"])
    metrics = {"time/load_train_s": 1.5, "ekf/test/X/r2": 0.9} | {k: 0.5 for k in reversed(headline)}
    with tracking.stage_run(cfg, "simulation", run_name="order") as run:
        tracking.write_metrics_json(metrics, tmp_path / "run", first=headline)
    logged = list(mlflow.MlflowClient(uri).get_run(run.info.run_id).data.metrics)
    assert logged[:2] == list(headline) and set(logged) == set(metrics)


@pytest.mark.parametrize(
    ("argv", "task", "name"),
    [
        (
            ["pine", "-m", "loss.lambda_d=0,1", "trainer.epochs=5"],
            ["loss.lambda_d=0", "trainer.epochs=5"],
            "loss.lambda_d=0",
        ),
        (
            ["pine", "trainer.epochs=5", "tracking.uri=x"],
            ["trainer.epochs=5", "tracking.uri=x"],
            "sim trainer.epochs=5",
        ),
        (["pine", "tracking.uri=x"], ["tracking.uri=x"], "sim"),
        (["pine"], [], "sim"),
    ],
)
def test_run_names_say_what_differs(monkeypatch, argv, task, name):
    monkeypatch.setattr("sys.argv", argv)
    monkeypatch.setattr(tracking.runs, "_job_overrides", lambda: task)  # run_label looks it up there
    assert tracking.run_label("sim") == name


def test_one_optuna_store_rule_for_every_stage(tmp_path):
    """pine search and pine ekf-tune put their Optuna study beside the stage's SQLite tracking DB (one rule,
    pine.tracking.optuna_storage_url); an explicit storage wins, a PostgreSQL one pinned to the installed driver."""
    from pine.tracking import optuna_storage_url

    uri = f"sqlite:///{tmp_path / 'runs' / 'mlflow.db'}"
    assert optuna_storage_url({"uri": uri}) == f"sqlite:///{tmp_path / 'runs' / 'optuna.db'}"
    assert (tmp_path / "runs").is_dir()
    # an explicit PostgreSQL URL is pinned to the installed driver for every stage (pine ekf-tune too)
    assert re.fullmatch(
        r"postgresql\+psycopg2?://h/db", optuna_storage_url({"uri": uri}, "postgresql://h/db")
    )
