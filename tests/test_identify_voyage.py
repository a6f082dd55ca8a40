"""pine identify from a voyage log with rudder and revolutions (a voyage data recorder): the training range
identifies, the test range is predicted open loop in 5-minute windows (issue 22)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from conftest import group_option

TRAIN = ("2025-05-17T12:02:00Z", "2025-05-17T12:50:00Z")
TEST = ("2025-05-17T12:52:00Z", "2025-05-17T13:25:00Z")


@pytest.fixture(scope="module")
def vdr_log(tmp_path_factory, kass):
    """A 1.5 h synthetic voyage whose log carries the rudder and rpm a voyage data recorder records."""
    from pine.voyage.scenario import synthetic_voyage, write_synthetic

    syn = OmegaConf.to_container(group_option("synthetic", "korea_vdr"))
    syn.pop("defaults", None)
    syn.update(duration_h=1.5, speed_kn=12.0, gaps=[])
    d = tmp_path_factory.mktemp("vdr_voyage")
    log_df, truth, info = synthetic_voyage(kass, syn)
    write_synthetic(log_df, truth, info, d / "voyage_log.parquet", d / "voyage_truth.parquet")
    return d / "voyage_log.parquet", d / "voyage_truth.parquet"


def test_identify_from_a_voyage_predicts_its_test_range(compose, tracking_overrides, vdr_log, tmp_path):
    from pine.stages.identify import _training_runs, run
    from pine.stages.report import reported

    log_path, truth_path = vdr_log
    cfg = compose(
        "identify",
        [
            *tracking_overrides,
            "data=synthetic_vdr",
            f"data.path={log_path}",
            f"data.truth={truth_path}",
            "data.generate_if_missing=false",
            f"voyage.train.start={TRAIN[0]}",
            f"voyage.train.end={TRAIN[1]}",
            f"voyage.test.start={TEST[0]}",
            f"voyage.test.end={TEST[1]}",
            "identify.bootstrap=0",
            "identify.hold=[Y_rrr,N_rrr,C2_plus,gamma_R_plus]",  # what the refusal of a straight route asks
            "validation={}",
            "figures=false",
        ],
    )
    # the training run is the training range only; the held-out pieces are the test range only
    runs, holdout = _training_runs(cfg, None, OmegaConf.to_object(cfg.identify))
    t_train = runs[0].table["t"].to_numpy()
    t_test = np.concatenate([p["t"].to_numpy() for p in holdout])
    assert len(runs) == 1 and t_train.max() < t_test.min()
    assert {"delta", "n"} <= set(runs[0].table.columns)
    out = tmp_path / "identify"
    metrics = reported(run)(cfg, out)
    table = pd.read_csv(out / "holdout.csv")
    assert metrics["holdout/windows"] == len(table) >= 5  # 33 min of test range in 5 min windows
    assert np.isfinite(table["heading_rmse_deg"]).all() and (table["predicted_fraction"] == 1.0).all()
    assert metrics["holdout/heading_rmse_deg/mean"] == pytest.approx(table["heading_rmse_deg"].mean())
    assert (out / "ship" / "identified.yaml").is_file()


def test_a_1hz_nmea_log_with_rsa_gets_the_realtime_recipe_without_naming_inputs(
    compose, tracking_overrides, vdr_log, tmp_path, caplog
):
    """issue 21: `pine voyage experiment=voyage_realtime data.path=LOG` on a 1 Hz NMEA 0183 log whose RSA and
    RPM sentences carry the rudder and revolutions: the window model takes the rudder rate and revolutions as
    inputs by itself, says which it chose, and keeps them in its model file."""
    import logging

    from pine.model import PineModel
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage
    from pine.voyage.nmea.write import log_to_nmea

    log_df = pd.read_parquet(vdr_log[0])
    nmea = tmp_path / "vdr.nmea"
    nmea.write_text("\n".join(log_to_nmea(log_df)) + "\n")
    assert "RSA," in nmea.read_text() and "RPM," in nmea.read_text()
    cfg = compose(
        "voyage",
        [
            *tracking_overrides,
            "data=auto",  # what `pine voyage data.path=LOG` composes (pine.cli names data=auto for a path)
            "ship=kass",
            "experiment=voyage_realtime",
            f"data.path={nmea}",
            f"voyage.train.start={TRAIN[0]}",
            f"voyage.train.end={TRAIN[1]}",
            f"voyage.test.start={TEST[0]}",
            f"voyage.test.end={TEST[1]}",
            "trainer.epochs=20",
            "trainer.val_every=10",
            "model.calibration_folds=0",
            "figures=false",
        ],
    )
    with caplog.at_level(logging.INFO, logger="pine.model"):
        reported(run_voyage)(cfg, tmp_path / "voyage")
    assert "real-time recipe: window inputs ['ekf', 'delta_rate', 'n']" in caplog.text
    model = PineModel.load(tmp_path / "voyage" / "pine_model")
    assert model.spec.inputs == ["ekf", "delta_rate", "n"]


def test_in_a_current_the_model_is_identified_through_the_water(compose, tracking_overrides, kass, tmp_path):
    """A log with STW, rudder and revolutions in a tidal current: the identification regresses the forces on the
    water-relative u, v (the MMG's), the labels staying the over-ground total forces. On the 66 h voyage this
    took the fit from X, Y, N R^2 -63, 0.40, 0.04 (over-ground velocities) to 0.83, 0.92, 0.81 (docs)."""
    from pine.stages.identify import _training_runs, label_runs, run, through_the_water
    from pine.stages.report import StageResult, reported
    from pine.voyage.current import GROUND
    from pine.voyage.scenario import synthetic_voyage, write_synthetic

    syn = OmegaConf.to_container(group_option("synthetic", "korea_current"))
    syn.pop("defaults", None)
    syn.update(duration_h=1.0, speed_kn=12.0, gaps=[], recorder={"enabled": True})
    log_df, truth, info = synthetic_voyage(kass, syn)
    paths = tmp_path / "voyage_log.parquet", tmp_path / "voyage_truth.parquet"
    write_synthetic(log_df, truth, info, *paths)
    cfg = compose(
        "identify",
        [
            *tracking_overrides,
            "data=synthetic_current",
            f"data.path={paths[0]}",
            f"data.truth={paths[1]}",
            "data.generate_if_missing=false",
            "voyage.train.start=2025-05-17T12:02:00Z",
            "voyage.train.end=2025-05-17T12:40:00Z",
            "voyage.test.start=2025-05-17T12:42:00Z",
            "voyage.test.end=2025-05-17T12:58:00Z",
            "identify.bootstrap=0",
            "identify.hold=[Y_rrr,N_rrr,C2_plus,gamma_R_plus,X_vvvv,Y_vvv]",
            "validation={}",
            "figures=false",
        ],
    )
    icfg = OmegaConf.to_object(cfg.identify)
    runs, holdout = _training_runs(cfg, None, icfg)
    labelled = label_runs(cfg, icfg, kass, runs, ["rts"], {}, tmp_path, StageResult("identify", {}))
    water, water_holdout = through_the_water(labelled, holdout)
    before, after = labelled[0].table, water[0].table
    current_u = before["u"] - after["u"]  # the current along the bow, taken out of every u the fit reads
    assert current_u.abs().mean() > 0.05  # m/s: a real current
    np.testing.assert_allclose(before["u_rts"] - after["u_rts"], current_u, atol=1e-12)
    np.testing.assert_allclose(after[GROUND[0]], before["u"], atol=0)
    assert after["X_rts"].equals(before["X_rts"])  # the labels stay the over-ground total forces
    assert GROUND[1] in water_holdout[0]
    metrics = reported(run)(cfg, tmp_path / "identify")
    assert metrics["identify/through_water"] == 1.0
