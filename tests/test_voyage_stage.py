"""pine simulate-voyage and pine voyage end to end on short logs: real MLflow runs, real files, shipped configs."""

from __future__ import annotations

import json
from pathlib import Path

import mlflow
import pandas as pd
import pytest
from omegaconf import OmegaConf

from conftest import group_option
from pine.voyage import VoyageInputError

ROOT = Path(__file__).resolve().parents[1]

SHORT_SYNTHETIC = {
    "synthetic.duration_h": 1.5,
    "synthetic.speed_kn": 12.0,
}
# 4 km legs turning 50 deg each way off Incheon, at 12 and 9.6 kn: 1.5 h of turns and speed changes (the Korea
# route's first leg is 55 km straight, where X, Y, N hardly vary)
TURNING_ROUTE = [
    [37.3, 126.4],
    [37.2661, 126.3845],
    [37.2538, 126.342],
    [37.2199, 126.3265],
    [37.2076, 126.284],
    [37.1738, 126.2685],
    [37.1614, 126.226],
    [37.1276, 126.2106],
    [37.1152, 126.1681],
    [37.0814, 126.1526],
    [37.0691, 126.1102],
]


def _short_synthetic(compose, tracking_overrides, tmp_path):
    from pine.stages.report import reported
    from pine.stages.simulate_voyage import run as simulate

    simulate = reported(simulate)

    cfg = compose(
        "simulate_voyage",
        [
            *tracking_overrides,
            "export_dir=null",
            "figure=false",
            *[f"{k}={v}" for k, v in SHORT_SYNTHETIC.items()],
        ],
    )
    cfg.synthetic.gaps = [{"start": "2025-05-17T12:50:00Z", "hours": 0.1}]
    cfg.synthetic.waypoints, cfg.synthetic.leg_speed_factors = TURNING_ROUTE, [1.0, 0.8]
    out = tmp_path / "sim"
    metrics = simulate(cfg, out)
    assert metrics["simulate_voyage/samples"] == 5401 - 360
    return out / "voyage_log.parquet", out / "voyage_truth.parquet"


@pytest.fixture(scope="module")
def short_log(tmp_path_factory, kass):
    """A 1.5 h synthetic log with a 6 min gap, written by the library (no MLflow)."""
    from pine.voyage.scenario import synthetic_voyage, write_synthetic

    syn = OmegaConf.to_container(group_option("synthetic", "korea"))
    syn.update(duration_h=1.5, speed_kn=12.0, gaps=[{"start": "2025-05-17T12:50:00Z", "hours": 0.1}])
    d = tmp_path_factory.mktemp("short_voyage")
    log_df, truth, info = synthetic_voyage(kass, syn)
    write_synthetic(log_df, truth, info, d / "voyage_log.parquet", d / "voyage_truth.parquet")
    return d / "voyage_log.parquet", d / "voyage_truth.parquet"


def _runs(uri, experiment):
    mlflow.set_tracking_uri(uri)
    exp = mlflow.get_experiment_by_name(experiment)
    return mlflow.search_runs([exp.experiment_id], output_format="list")


@pytest.mark.slow
def test_synthetic_voyage_end_to_end(compose, tracking_overrides, mlflow_uri, tmp_path):
    """pine simulate-voyage, then pine voyage with the shipped 1 Hz recipe (300 epochs) on 45 min of turns.
    Floors on the test stretch against the truth: PINE R^2 X > 0.8, Y > 0.9, N > 0.75 (measured 0.934 / 0.987 /
    0.911), above the forward EKF on Y and N (measured 0.77, -0.31)."""
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage as run

    run = reported(run)

    log_path, truth_path = _short_synthetic(compose, tracking_overrides, tmp_path)
    cfg = compose(
        "voyage",
        [
            *tracking_overrides,
            f"data.path={log_path}",
            f"data.truth={truth_path}",
            "data.generate_if_missing=false",
            "voyage.train.start=2025-05-17T12:05:00Z",
            "voyage.train.end=2025-05-17T12:50:00Z",
            "voyage.test.start=2025-05-17T12:56:00Z",
            "voyage.test.end=2025-05-17T13:30:00Z",
            "trainer.epochs=300",
            "trainer.val_every=100",
        ],
    )
    out = tmp_path / "voyage"
    metrics = run(cfg, out)
    r2 = {
        k: round(v, 3) for k, v in metrics.items() if k.startswith(("test/pine/", "test/ekf/")) and "r2" in k
    }
    assert metrics["test/pine/X/r2"] > 0.8 and metrics["test/pine/Y/r2"] > 0.9, r2
    assert metrics["test/pine/N/r2"] > 0.75, r2
    assert all(metrics[f"test/pine/{f}/r2"] > metrics[f"test/ekf/{f}/r2"] for f in "YN"), r2
    assert metrics["ingest/read"] == 5041 and metrics["transform/segments"] == 2
    assert metrics["transform/r_from_field"] == 1.0  # the synthetic ROT sensor is informative
    assert metrics["split/train_samples"] == 2700  # 12:05:00 .. 12:49:59 (the gap starts at 12:50)
    for key in (
        "val/loss",
        "val/loss_d",
        "val/loss_p",
        "test/pine/X/r2",
        "test/ekf/N/nrmse",
        "test/pine_vs_ekf/Y/r2",
        "test/pine_vs_physics/N/r2",
    ):
        assert key in metrics
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["ingest/kept"] == 5041
    pred = pd.read_parquet(out / "predictions_test.parquet")
    assert {"time", "u", "X_pine", "Y_ekf", "N_phys", "X"} <= set(pred.columns) and len(pred) == metrics[
        "split/test_samples"
    ]
    assert pred["time"].min() >= pd.Timestamp("2025-05-17T12:56:00Z")
    run_ = _runs(mlflow_uri, "pine-voyage")[0]
    assert run_.info.status == "FINISHED"
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(run_.info.run_id)}
    assert {
        "fig7_states.png",
        "fig8_loss.png",
        "fig9_forces_test.png",
        "metrics.json",
        "predictions_test.parquet",
        "pine_model",
    } <= arts


@pytest.mark.slow
@pytest.mark.parametrize("data,reader_kept", [("ferry_ais", 735), ("nbp1406_nmea", 625)])
def test_real_logs_run_with_shipped_configs(
    compose, tracking_overrides, tmp_path, shared_voyage, data, reader_kept
):
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage as run

    run = reported(run)

    cfg = compose(
        "voyage",
        [*tracking_overrides, f"data={data}", "trainer.epochs=30", "trainer.val_every=10", "figures=false"],
    )
    metrics = run(cfg, tmp_path / data)
    assert metrics["ingest/kept"] == reader_kept
    assert (
        metrics["transform/r_from_field"] == 0.0
    )  # ROT field empty/constant (ferry) or absent (NMEA): from the heading
    assert "test/pine_vs_ekf/X/r2" in metrics and "test/pine/X/r2" not in metrics  # no truth for real logs
    if data == "ferry_ais":
        assert metrics["transform/duplicate_time"] == 5 and metrics["transform/low_speed_samples"] > 0


def test_train_range_too_short_for_the_model(compose, tracking_overrides, tmp_path, mlflow_uri, short_log):
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage as run

    run = reported(run)

    log_path, truth_path = short_log
    cfg = compose(
        "voyage",
        [
            *tracking_overrides,
            f"data.path={log_path}",
            "data.truth=null",
            "data.generate_if_missing=false",
            "voyage.train.start=2025-05-17T12:05:00Z",
            "voyage.train.end=2025-05-17T12:08:00Z",
            "voyage.test.start=2025-05-17T12:56:00Z",
            "voyage.test.end=2025-05-17T13:30:00Z",
        ],
    )
    with pytest.raises(
        VoyageInputError,
        match=r"voyage_log\.parquet.*train range.*min_train_samples=600.*the model needs more",
    ):
        run(cfg, tmp_path / "voyage")
    assert _runs(mlflow_uri, "pine-voyage")[0].info.status == "FAILED"


def test_missing_synthetic_file_says_how_to_make_it(compose, tracking_overrides, tmp_path):
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage as run

    run = reported(run)

    cfg = compose(
        "voyage",
        [*tracking_overrides, f"data.path={tmp_path / 'none.parquet'}", "data.generate_if_missing=false"],
    )
    with pytest.raises(VoyageInputError, match=r"none\.parquet.*no such file.*pine simulate-voyage"):
        run(cfg, tmp_path / "voyage")
