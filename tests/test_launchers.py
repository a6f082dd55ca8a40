"""Multiruns through Hydra's launcher plugins: the same 2-job sweep with hydra/launcher=joblib (2 workers) and
hydra/launcher=ray (a local Ray head on 127.0.0.1 with two CPUs, started by the launching process): two jobs at
once, the smallest sweep that runs jobs in parallel. Each must give exactly one MLflow parent run with both
stage runs nested under it, each with its own EKF and training runs, every run
FINISHED and the SQLite store intact (jobs in parallel processes write it at the same time)."""

from __future__ import annotations

import importlib.util
import sqlite3
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import fresh_mlflow, tiny_study

ROOT = Path(__file__).resolve().parents[1]
# the paper's single study, not the default four-study story: the launchers are under test (a job 12 s, not 40 s)
TINY = [
    "experiment=paper_sim",
    *tiny_study(60, 30, epochs=10, val_every=5, figures="false", log_models="false"),
]
# two jobs on two workers at the same time (both write the one SQLite store)
SWEEP = ["loss.lambda_d=0,1", "sensors=ideal"]
COMBOS = {(0.0, "ideal"), (1.0, "ideal")}


def run_sweep(tmp_path, mlflow_template, launcher: list[str], sweep_args=SWEEP) -> tuple[str, Path, str]:
    uri = fresh_mlflow(mlflow_template, tmp_path)
    sweep = tmp_path / "sweep"
    res = subprocess.run(
        [sys.executable, "-m", "pine.cli", "simulation", "-m", *sweep_args, *TINY, *launcher]
        + [f"hydra.sweep.dir={sweep}", f"tracking.uri={uri}"],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=400,
    )
    assert res.returncode == 0, res.stderr[-4000:]
    return uri, sweep, res.stderr


def check_sweep(uri: str, sweep: Path, stderr: str, combos=COMBOS) -> None:
    import mlflow

    assert "database is locked" not in stderr
    assert all((sweep / str(i) / "metrics.json").exists() for i in range(len(combos)))
    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("pine-simulation")
    runs = client.search_runs([exp.experiment_id], max_results=1000)
    parents = [r for r in runs if r.data.tags.get("pine.role") == "sweep"]
    assert len(parents) == 1 and parents[0].data.tags["pine.sweep_dir"] == str(sweep.resolve())
    jobs = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    assert {(float(r.data.params["loss.lambda_d"]), r.data.params["sensors.name"]) for r in jobs} == combos
    ids = {r.info.run_id for r in jobs}
    nested = [r for r in runs if r.data.tags.get("mlflow.parentRunId") in ids]
    # every job: its EKF run and its trainings (one with lambda_d = 0: PINE(L_p) is then PINE(L_p+L_d))
    assert {r.data.tags["mlflow.parentRunId"] for r in nested if r.data.tags.get("pine.role") == "ekf"} == ids
    assert {
        r.data.tags["mlflow.parentRunId"] for r in nested if r.data.tags.get("pine.role") == "training"
    } == ids
    below, frontier = set(), ids  # every run under the jobs (the compared studies nest a level deeper)
    while frontier:
        frontier = {r.info.run_id for r in runs if r.data.tags.get("mlflow.parentRunId") in frontier}
        below |= frontier
    assert len(runs) == 1 + len(combos) + len(below)  # nothing else, nothing lost
    assert all(r.info.status == "FINISHED" for r in runs)
    assert all("pine_lp/test/X/nrmse" in r.data.metrics for r in jobs)
    db = uri[len("sqlite:///") :]
    with sqlite3.connect(db) as con:
        assert con.execute("PRAGMA integrity_check").fetchone()[0] == "ok"
        assert con.execute("PRAGMA journal_mode").fetchone()[0] == "wal"


@pytest.mark.slow
def test_joblib_launcher_two_workers_nest_under_one_parent(tmp_path, mlflow_template):
    check_sweep(*run_sweep(tmp_path, mlflow_template, ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]))


@pytest.mark.slow
@pytest.mark.skipif(
    importlib.util.find_spec("hydra_plugins.hydra_ray_launcher") is None,
    reason="hydra-ray-launcher not installed (pip install -e '.[ray]'; make test installs it)",
)
def test_ray_launcher_on_a_local_head_nests_under_one_parent(tmp_path, mlflow_template):
    """The launching process starts a local Ray head on 127.0.0.1 (address=local: a new cluster, owned and shut
    down by that process, in its own temp dir, no dashboard) with two CPUs; the two jobs run as Ray tasks."""
    ray_tmp = Path("/tmp") / f"pine-ray-{tmp_path.name[-12:]}"  # Ray needs a short path for its sockets
    launcher = [
        "hydra/launcher=ray",
        "hydra.launcher.ray.init.address=local",
        "+hydra.launcher.ray.init._node_ip_address=127.0.0.1",
        "+hydra.launcher.ray.init.include_dashboard=false",
        "+hydra.launcher.ray.init.num_cpus=2",
        f"+hydra.launcher.ray.init._temp_dir={ray_tmp}",
        "+hydra.launcher.ray.remote.num_cpus=1",
    ]
    try:
        check_sweep(*run_sweep(tmp_path, mlflow_template, launcher))
    finally:
        import shutil

        shutil.rmtree(ray_tmp, ignore_errors=True)
