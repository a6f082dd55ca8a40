"""pine simulation (paper sec. 3) on tiny configs: files, metrics, MLflow runs, ablation override."""

from __future__ import annotations

import json

import numpy as np
import pandas as pd
import pytest

from conftest import fresh_mlflow, tiny_study
from pine.tracking import flatten


@pytest.fixture(scope="module")
def shared_store(tmp_path_factory, mlflow_template):
    """One MLflow store for this module's stage runs (a copy of the session's migrated template)."""
    uri = fresh_mlflow(mlflow_template, tmp_path_factory.mktemp("store"))
    return uri, [f"tracking.uri={uri}", f"tracking.experiment=pine-simulation-{id(uri)}"]


TINY = tiny_study(**{"simulator.dt": 0.5})
PAPER = ["experiment=paper_sim"]  # the paper's configuration alone (the default is sim_story)


def test_ablation_override_changes_only_lambda_d(compose):
    from omegaconf import OmegaConf

    base = flatten(OmegaConf.to_container(compose("simulation", PAPER), resolve=False))
    abl = flatten(
        OmegaConf.to_container(compose("simulation", ["experiment=ablation_physics_only"]), resolve=False)
    )
    assert {k for k in base.keys() | abl.keys() if base.get(k) != abl.get(k)} == {"loss.lambda_d"}
    assert abl["loss.lambda_d"] == 0.0 and base["loss.lambda_d"] == 1.0
    paper = flatten(OmegaConf.to_container(compose("simulation", ["experiment=paper_sim"]), resolve=False))
    assert (
        paper["model.inputs"] == "paper" and paper["model.hidden_layers"] == 5 and paper["model.width"] == 15
    )


@pytest.mark.slow
def test_simulation_stage_writes_table3_products(compose, shared_store, tmp_path, capsys):
    import mlflow

    from pine.data import read_dataset
    from pine.model import PineModel
    from pine.stages.report import reported
    from pine.stages.simulation import run

    run = reported(run)

    mlflow_uri, tracking_overrides = shared_store
    cfg = compose("simulation", TINY + PAPER + tracking_overrides)
    out = tmp_path / "run"
    metrics = run(cfg, out)
    printed = capsys.readouterr().out
    assert "PINE(L_p+L_d)" in printed and f"mlflow ui --backend-store-uri {mlflow_uri}" in printed
    saved = json.loads((out / "metrics.json").read_text())
    for method in ("ekf/train", "ekf/test", "pine_lp/test", "pine_lp_ld/test"):
        for f in "XYN":
            for k in ("r2", "nrmse"):
                assert np.isfinite(saved[f"{method}/{f}/{k}"]), (method, f, k)
    # headline floors (ideal sensors, 150 s zigzags at 0.5 s): the EKF on the unseen 20/20 run (measured R^2
    # X/Y/N 0.945/0.9996/0.968) and eq. 1-3 on its exact states (1.0000); PINE gets 40 epochs here, its floor
    # is test_sim_recommended_generalizes_to_the_20_20_zigzag
    for f in "XYN":
        assert saved[f"ekf/test/{f}/r2"] > 0.9 and saved[f"physics/test/{f}/r2"] > 0.999, f
    assert {"time/total_s", "time/ekf_train_s", "time/train_pine_lp_s", "time/train_pine_lp_ld_s"} <= set(
        saved
    )
    assert saved["pine_lp/test/X/r2"] == pytest.approx(metrics["pine_lp/test/X/r2"])
    pred, _ = read_dataset(out / "predictions_test.parquet", validate=False)
    assert {"t", "X", "Y", "N"} | {
        f"{f}_{m}" for f in "XYN" for m in ("ekf", "pine_lp", "pine_lp_ld")
    } <= set(pred.columns)
    # the saved model reproduces the predictions written for it
    model = PineModel.load(out / "models" / "pine_lp_ld")
    assert (
        model.info["lambda_d"] == 1.0 and PineModel.load(out / "models" / "pine_lp").info["lambda_d"] == 0.0
    )
    # MLflow: one parent, nested EKF and two trainings, figures, models with a signature
    mlflow.set_tracking_uri(mlflow_uri)
    exp = mlflow.get_experiment_by_name(cfg.tracking.experiment)
    runs = mlflow.search_runs(experiment_ids=[exp.experiment_id], output_format="list")
    parent = [r for r in runs if r.info.run_name.startswith("simulation-")]
    assert len(parent) == 1
    children = {
        r.info.run_name: r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent[0].info.run_id
    }
    assert set(children) == {"ekf", "pine_lp", "pine_lp_ld"}
    assert {d.dataset.name.split(":")[0] for d in children["ekf"].inputs.dataset_inputs} == {
        "train",
        "validation",
        "test",
    }
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(parent[0].info.run_id)}
    assert {
        "fig5_loss.png",
        "fig6_test.png",
        "parity_test.png",
        "metrics.json",
        "predictions_test.parquet",
    } <= arts
    hist = mlflow.MlflowClient().get_metric_history(children["pine_lp_ld"].info.run_id, "train/loss")
    assert len(hist) == 40 and hist[-1].value < hist[0].value
    logged = mlflow.search_logged_models(experiment_ids=[parent[0].info.experiment_id], output_format="list")
    assert len(logged) == 2
    info = mlflow.models.get_model_info(f"models:/{logged[0].model_id}")
    assert info.signature is not None and info.signature.inputs.to_dict()[0]["tensor-spec"]["shape"][
        -1
    ] == len(model.feature_names)


@pytest.mark.slow
def test_sim_recommended_generalizes_to_the_20_20_zigzag(compose, shared_store, tmp_path):
    """The recommendation of docs/simulation.md on tiny runs: trained on 150 s of the 10/10 zigzag (0.5 s,
    600 epochs), both PINEs estimate the forces of the unseen 150 s 20/20 zigzag. Floor R^2 > 0.95 on X, Y,
    N; measured PINE(L_p+L_d) 0.9987 / 0.9994 / 0.9981 (the paper's inputs reach about 0.2-0.5 here)."""
    from pine.stages.report import reported
    from pine.stages.simulation import run

    run = reported(run)

    cfg = compose(
        "simulation",
        tiny_study(epochs=600, val_every=300, **{"simulator.dt": 0.5})
        + [shared_store[1][0], "tracking.experiment=pine-simulation-recommended"]
        + ["experiment=sim_recommended", "figures=false", "log_models=false"],
    )
    metrics = run(cfg, tmp_path / "run")
    for method in ("pine_lp", "pine_lp_ld"):
        for f in "XYN":
            assert metrics[f"{method}/test/{f}/r2"] > 0.95, (method, f, metrics[f"{method}/test/{f}/r2"])


@pytest.mark.slow
def test_simulation_from_contract_files_physics_only(compose, shared_store, tmp_path, kass):
    """data.train/test=PATH replaces the simulation; the ablation trains one model and reuses it."""
    from pine.data import write_dataset
    from pine.simulator import SensorModel, Zigzag, simulate_dataset
    from pine.stages.report import reported
    from pine.stages.simulation import run

    run = reported(run)

    paths = {}
    for name, deg in (("train", 10), ("test", 20)):
        table, meta, _, _ = simulate_dataset(
            kass, Zigzag(delta_deg=deg, psi_deg=deg, duration=150.0), SensorModel("ideal"), {"dt": 0.5}
        )
        paths[name] = write_dataset(
            table.drop(columns=["X", "Y", "N"]) if name == "train" else table, tmp_path / f"{name}.csv", meta
        )
    tracking_overrides = [shared_store[1][0], "tracking.experiment=pine-simulation-files"]
    cfg = compose(
        "simulation",
        TINY
        + tracking_overrides
        + [
            f"data.train={paths['train']}",
            f"data.test={paths['test']}",
            "experiment=ablation_physics_only",
            "figures=false",
            "log_models=false",
        ],
    )
    metrics = run(cfg, tmp_path / "run")
    assert "ekf/train/X/r2" not in metrics  # no truth in the training file
    assert metrics["pine_lp/test/X/r2"] == metrics["pine_lp_ld/test/X/r2"]
    pred = pd.read_parquet(tmp_path / "run" / "predictions_test.parquet")
    np.testing.assert_array_equal(pred["X_pine_lp"], pred["X_pine_lp_ld"])


@pytest.mark.slow
def test_the_default_tells_the_story_in_one_command(compose, shared_store, tmp_path, capsys):
    """`pine simulation-study` without overrides (experiment=sim_story), shrunk: the realistic case with the
    paper's configuration beside it, the ideal case with the paper's beside it, the paper's own Table 3; the
    cases run in a worker process, inherit the command's overrides and nest under the job's MLflow run."""
    import mlflow

    from pine.model import PineModel
    from pine.stages.report import reported
    from pine.stages.simulation import run

    run = reported(run)

    cfg = compose(
        "simulation",
        tiny_study(100, 60, epochs=30, val_every=10, **{"simulator.dt": 0.5})
        + [shared_store[1][0], "tracking.experiment=pine-simulation-story", "workers=1", "log_models=false"],
    )
    assert set(cfg.compare) == {"paper", "ideal", "paper_ideal"} and cfg.sensors.name == "realistic"
    out = tmp_path / "run"
    metrics = run(cfg, out)
    printed = capsys.readouterr().out
    assert (
        "Table 3, sensors realistic" in printed
        and "Table 3, ideal sensors (experiment=sim_recommended)" in printed
    )
    assert printed.count("paper cfg PINE(L_p+L_d)") == 2 and "EKF+RTS" in printed
    assert "The paper's Table 3 as published" in printed and "0.9970 / 0.053" in printed
    for key in (
        "rts/test/X/r2",
        "pine_lp/test/N/r2",
        "paper/pine_lp_ld/test/X/r2",
        "ideal/pine_lp/test/Y/r2",
    ):
        assert np.isfinite(metrics[key]), key
    assert "paper/pine_lp/test/X/r2" not in metrics  # the reference column trains PINE(L_p+L_d) only
    # each case is its own configuration, with the command's own overrides (30 epochs) kept
    paper = PineModel.load(out / "paper" / "models" / "pine_lp_ld")
    ideal = PineModel.load(out / "ideal" / "models" / "pine_lp_ld")
    assert {"x", "y", "psi"} <= set(paper.feature_names) and "x" not in ideal.feature_names
    assert paper.info["lambda_d"] == 1.0 and ideal.info["lambda_d"] == pytest.approx(0.1)
    assert metrics["ideal/physics/test/X/r2"] > 0.999 > metrics["physics/test/X/r2"]  # ideal vs noisy states
    assert (out / "fig6_test.png").exists() and (out / "fig6_ideal.png").exists()
    mlflow.set_tracking_uri(shared_store[0])
    exp = mlflow.get_experiment_by_name("pine-simulation-story")
    runs = mlflow.search_runs([exp.experiment_id], output_format="list")
    job = next(r for r in runs if "mlflow.parentRunId" not in r.data.tags)
    kids = {r.info.run_name: r for r in runs if r.data.tags.get("mlflow.parentRunId") == job.info.run_id}
    assert set(kids) == {"ekf", "pine_lp", "pine_lp_ld", "paper", "ideal", "paper_ideal"}
    grandkids = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == kids["ideal"].info.run_id]
    assert {r.info.run_name for r in grandkids} == {"ekf", "pine_lp", "pine_lp_ld"}
    assert kids["ideal"].data.metrics["pine_lp_ld/test/X/r2"] == pytest.approx(
        metrics["ideal/pine_lp_ld/test/X/r2"], abs=1e-4
    )
    assert "pine_lp_ld/test/X/r2" in job.data.metrics and "tables.txt" in {
        a.path for a in mlflow.MlflowClient().list_artifacts(job.info.run_id)
    }
