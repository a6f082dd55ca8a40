"""Hydra multirun for ablations: `pine simulation -m loss.lambda_d=0,1 sensors=ideal,realistic` gives four stage
runs nested under one MLflow parent for the sweep (basic sweeper, no Optuna)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from conftest import fresh_mlflow, tiny_study

ROOT = Path(__file__).resolve().parents[1]

TINY = tiny_study(100, 40, epochs=10, val_every=5, figures="false", log_models="false")


@pytest.mark.slow
def test_ablation_multirun_nests_four_runs_under_one_sweep_parent(tmp_path, mlflow_template):
    import mlflow

    mlflow_uri = fresh_mlflow(mlflow_template, tmp_path)
    sweep = tmp_path / "sweep"
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "pine.cli",
            "simulation",
            "-m",
            "loss.lambda_d=0,1",
            "sensors=ideal,realistic",
            "experiment=paper_sim",
            *TINY,
            f"hydra.sweep.dir={sweep}",
            f"tracking.uri={mlflow_uri}",
        ],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=300,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert all((sweep / str(i) / "metrics.json").exists() for i in range(4))

    mlflow.set_tracking_uri(mlflow_uri)
    runs = mlflow.search_runs(experiment_names=["pine-simulation"], output_format="list")
    parents = [r for r in runs if r.data.tags.get("pine.role") == "sweep"]
    assert len(parents) == 1 and parents[0].data.tags.get("pine.sweep_dir") == str(sweep.resolve())
    stage_runs = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    assert len(stage_runs) == 4 and all(r.info.status == "FINISHED" for r in stage_runs)
    combos = {(float(r.data.params["loss.lambda_d"]), r.data.params["sensors.name"]) for r in stage_runs}
    assert combos == {(0.0, "ideal"), (0.0, "realistic"), (1.0, "ideal"), (1.0, "realistic")}
    # each stage run keeps its own nested runs (EKF, trainings) under it, so the sweep is a tree in the UI
    stage_ids = {r.info.run_id for r in stage_runs}
    assert {
        r.data.tags.get("mlflow.parentRunId")
        for r in runs
        if r.data.tags.get("pine.role") in ("ekf", "training")
    } == stage_ids
    assert all("pine_lp/test/X/nrmse" in r.data.metrics for r in stage_runs)
