"""pine ekf and pine ekf-tune stages on the real config tree, shrunk (short maneuver, few trials)."""

from __future__ import annotations

import json

import mlflow
import numpy as np
import pytest

from pine.data import read_dataset, write_dataset

SHORT = ["maneuver.duration=200"]


@pytest.mark.slow
def test_pine_ekf_on_simulated_and_on_a_file(compose, tracking_overrides, mlflow_uri, tmp_path):
    from pine.stages import ekf as stage
    from pine.stages.report import reported

    cfg = compose("ekf", [*SHORT, "ekf.smoother=rts", "sensors=realistic", *tracking_overrides])
    out1 = tmp_path / "sim"
    metrics = reported(stage.run)(cfg, out1)
    for key in (
        "ekf/X/r2",
        "ekf/N/nrmse",
        "rts/Y/r2",
        "ekf/innovation/nll",
        "ekf/innovation/nis",
        "ekf/updates",
    ):
        assert key in metrics and np.isfinite(metrics[key]), key
    # headline floors, realistic sensors on 200 s of the 10/10 zigzag: the RTS smoother's forces (measured R^2
    # X/Y/N 0.962/0.998/0.925) and the forward filter's Y (0.970; its X and N need a longer run: 0.03, 0.25)
    assert all(metrics[f"rts/{f}/r2"] > 0.85 for f in "XYN") and metrics["ekf/Y/r2"] > 0.9, metrics
    saved = json.loads((out1 / "metrics.json").read_text())
    assert saved["ekf/X/r2"] == pytest.approx(metrics["ekf/X/r2"])
    table, meta = read_dataset(out1 / "dataset_ekf.parquet")
    assert {"X_ekf", "Y_ekf", "N_ekf", "X_rts", "Y_rts", "N_rts", "X", "u"} <= set(table.columns)
    assert meta["ekf"]["smoother"] == "rts" and meta["sensors"] == "realistic"
    assert (out1 / "fig4_forces.png").stat().st_size > 10_000

    # a file without ground truth (a voyage-like input): innovation statistics only, written as CSV
    src = tmp_path / "states.csv"
    write_dataset(table[["t", "u", "v", "r", "x", "y", "psi"]], src, {"sensor_sigmas": meta["sensor_sigmas"]})
    cfg = compose("ekf", [f"data.path={src}", "output=labelled.csv", "figure=false", *tracking_overrides])
    metrics = reported(stage.run)(cfg, tmp_path / "file")
    assert "ekf/X/r2" not in metrics and "ekf/innovation/nll" in metrics
    labelled, _ = read_dataset(tmp_path / "file" / "labelled.csv")
    assert {"X_ekf", "Y_ekf", "N_ekf"} <= set(labelled.columns) and "X_rts" not in labelled.columns

    mlflow.set_tracking_uri(mlflow_uri)
    runs = mlflow.search_runs(experiment_names=["pine-ekf"], output_format="list")
    assert len(runs) == 2 and all(r.info.status == "FINISHED" for r in runs)
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(runs[-1].info.run_id)}
    assert {"metrics.json", "data"} <= arts and any(
        "fig4_forces.png" in {a.path for a in mlflow.MlflowClient().list_artifacts(r.info.run_id)}
        for r in runs
    )


def test_pine_ekf_bad_dataset_is_a_contract_error(compose, tracking_overrides, tmp_path):
    from pine.data import DatasetError
    from pine.stages import ekf as stage
    from pine.stages.report import reported

    bad = tmp_path / "bad.csv"
    bad.write_text("t,u,v,r,x,y\n0,1,0,0,0,0\n1,1,0,0,1,0\n2,1,0,0,2,0\n")
    cfg = compose("ekf", [f"data.path={bad}", *tracking_overrides])
    with pytest.raises(DatasetError, match="column 'psi'"):
        reported(stage.run)(cfg, tmp_path / "out")


@pytest.mark.slow
def test_pine_ekf_tune_resumes_and_writes_a_usable_config(compose, tracking_overrides, mlflow_uri, tmp_path):
    import optuna

    from pine.stages import ekf as ekf_stage
    from pine.stages import ekf_tune as stage
    from pine.stages.report import reported

    over = [*SHORT, "tune.n_trials=4", "tune.params=[Q.u,Q.X.2,Q.Y.2,Q.N.2]", *tracking_overrides]
    m1 = reported(stage.run)(compose("ekf_tune", over), tmp_path / "t1")
    assert m1["tune/trials"] == 4 and m1["tune/new_trials"] == 4
    m2 = reported(stage.run)(compose("ekf_tune", [*over, "tune.n_trials=7"]), tmp_path / "t2")
    assert m2["tune/trials"] == 7 and m2["tune/new_trials"] == 3  # resumed, not restarted
    storage = f"sqlite:///{tmp_path / 'mlruns' / 'optuna.db'}"  # next to the tracking DB
    study = optuna.load_study(study_name="ekf-tune-kass-zigzag_10_10-ideal", storage=storage)
    assert len(study.trials) == 7
    # the first trial is the hand-set config, so the best cannot be worse than it
    assert study.best_value <= study.trials[0].value
    # headline floors, ideal sensors on 200 s of the 10/10 zigzag: the default EKF and, after 4 trials, a tuned
    # Q with a lower innovation NLL on the whole run than the default (measured -37.79 against -37.37; the
    # earlier SI hand-set default had -28.1) and no worse forces
    for m in (m1, m2):
        assert all(m[f"base/ekf/{f}/r2"] > 0.9 and m[f"tuned/ekf/{f}/r2"] > 0.9 for f in "XYN"), m
        assert m["tuned/ekf/innovation/nll"] < m["base/ekf/innovation/nll"], m
    tuned = tmp_path / "t2" / "ekf" / "tuned.yaml"
    assert tuned.exists()
    cfg = compose(
        "ekf", [*SHORT, f"hydra.searchpath=[file://{tmp_path / 't2'}]", "ekf=tuned", *tracking_overrides]
    )
    assert cfg.ekf.Q.X[2] == pytest.approx(study.best_params["Q.X.2"])
    metrics = reported(ekf_stage.run)(cfg, tmp_path / "e")
    assert np.isfinite(metrics["ekf/innovation/nll"])
