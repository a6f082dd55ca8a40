"""pine identify: the regression recovers the reference with the reference inflow, the empirical prior never
reads the reference coefficients, bad input is one line and exit 2, the stage writes a usable ship config."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pandas as pd
import pytest
from hydra.utils import instantiate

from pine.config import typed
from pine.config.identify import IdentifyConfig
from pine.config.stages import stage_named
from pine.data import write_dataset
from pine.errors import InputError
from pine.identify import identify
from pine.identify.empirical import empirical_coefficients
from pine.runtime import run_stage
from pine.simulated import read_or_simulate

SHORT = ["maneuver.duration=400", "simulator.dt=0.5"]


@pytest.fixture(scope="module")
def short_run():
    """(cfg, ship, table): a 400 s 10/10 zigzag of the KASS-proxy at 2 Hz, ideal sensors, exact forces."""
    from conftest import compose_config

    cfg = compose_config("identify", SHORT)
    ship = instantiate(cfg.ship)
    table, _, _ = read_or_simulate(cfg, ship, None, cfg.maneuver)
    return cfg, ship, table


def _quick(**keys) -> IdentifyConfig:
    return typed(IdentifyConfig, {"labels": "truth", "bootstrap": 20, "lambdas": [1e-6, 1e-3], **keys})


def test_with_the_reference_inflow_the_regression_returns_the_reference(short_run):
    """prior=config holds the inflow at the reference: the exact labels then give the reference back."""
    _, ship, table = short_run
    res = identify(table, ship, _quick(prior="config", inflow=[], free=["hull", "rudder", "propeller"]))
    ident = res.table[res.table.status == "identified"]
    assert {"Y_v", "N_r", "f_alpha", "t_P"} <= set(ident.name)
    assert np.nanmax(np.abs(ident.rel_error_pct.to_numpy())) < 0.5
    assert res.metrics["fit/Y/r2"] > 0.999999


def test_the_empirical_prior_does_not_read_the_reference_coefficients(short_run):
    _, ship, table = short_run
    bare = dataclasses.replace(ship, mmg=None)
    assert empirical_coefficients(bare) == empirical_coefficients(ship)
    cfg = _quick(inflow=["gamma_R_plus", "l_R"])
    with_ref, without = identify(table, ship, cfg), identify(table, bare, cfg)
    assert with_ref.coefficients == without.coefficients
    assert without.table.reference.isna().all() and with_ref.table.reference.notna().all()
    # the prior is not the answer: the empirical values differ from the reference
    prior = with_ref.table.set_index("name")
    assert abs(prior.loc["Y_v", "prior"] - prior.loc["Y_v", "reference"]) > 0.02


def test_the_interval_holds_the_identified_value(short_run):
    _, ship, table = short_run
    res = identify(table, ship, _quick(inflow=["l_R"]))
    ident = res.table[res.table.status == "identified"]
    assert (ident.ci_low <= ident.identified + 1e-12).all() and (
        ident.identified <= ident.ci_high + 1e-12
    ).all()
    assert res.table[res.table.status == "held"].ci_low.isna().all()


def test_prediction_selection_scores_each_strength_by_its_open_loop_heading(short_run):
    """identify.select=prediction: the held-out part predicted open loop; the model pulled toward the empirical
    prior (lam 1) predicts it worse than the fitted one (lam 1e-4), which is chosen."""
    _, ship, table = short_run
    lambdas = [1e-4, 1.0]
    res = identify(table, ship, _quick(select="prediction", bootstrap=0, lambdas=lambdas))
    errs = res.lambda_errors
    assert errs[1.0] > 2 * errs[1e-4] and res.metrics["fit/lambda"] == 1e-4
    assert res.metrics["fit/val_error/0.0001"] == errs[1e-4]
    force = identify(table, ship, _quick(select="force", bootstrap=0, lambdas=lambdas)).lambda_errors
    assert force[1e-4] != pytest.approx(errs[1e-4], rel=1e-3)  # another criterion


@pytest.mark.parametrize("column", ["delta", "n"])
def test_a_run_without_rudder_or_revolutions_names_what_is_missing(short_run, column):
    _, ship, table = short_run
    with pytest.raises(InputError, match=rf"column '{column}'.*nothing is identifiable"):
        identify(table.drop(columns=[column]), ship, _quick())


def test_a_straight_run_names_the_coefficients_it_does_not_excite(short_run):
    _, ship, table = short_run
    straight = table.copy()
    straight["delta"] = 0.0
    for c in ("v", "r", "X", "Y", "N"):
        straight[c] = 0.0
    straight["v_true"] = straight["r_true"] = 0.0
    with pytest.raises(InputError, match=r"does not excite .*Y_v.*N_r.*f_alpha, t_R, x_R") as info:
        identify(straight, ship, _quick(inflow=[]))
    assert "R0" not in str(info.value).split("excite")[1].split("(")[0]  # the resistance is excited


def test_the_stage_bad_input_is_one_line_and_exit_2(short_run, tmp_path, capsys, mlflow_uri):
    from conftest import compose_config

    _, _, table = short_run
    path = write_dataset(table.drop(columns=["delta"]), tmp_path / "no_rudder.parquet")
    cfg = compose_config("identify", [f"data.path={path}", f"tracking.uri={mlflow_uri}"])
    with pytest.raises(SystemExit) as stop:
        run_stage(stage_named("identify"), cfg, tmp_path / "run")
    assert stop.value.code == 2
    err = [line for line in capsys.readouterr().err.strip().splitlines() if "mlflow" not in line]
    assert len(err) == 1 and err[0].startswith(
        f"pine identify: file {path}, column 'delta': the rudder angle"
    )


@pytest.mark.slow
def test_the_stage_writes_coefficients_a_ship_config_and_predictions(tmp_path, mlflow_uri):
    """The whole stage on short runs (EKF + RTS labels): its identified.yaml composes as ship=identified and
    simulates; the predicted 20/20 overshoots are near the truth."""
    from conftest import compose_config

    zz = compose_config("identify", ["maneuver=zigzag_20_20", "maneuver.duration=200", "simulator.dt=0.5"])
    ship = instantiate(zz.ship)
    measured, _, _ = read_or_simulate(zz, ship, None, zz.maneuver)
    trial = write_dataset(
        measured.drop(columns=[c for c in measured if c.endswith("_true")]), tmp_path / "trial.parquet"
    )
    overrides = [
        *SHORT,
        f"validation_data=[{trial}]",
        "validation.zigzag_20_20.duration=300",
        "validation.turning_35.duration=300",
        "identify.bootstrap=30",
        "compare_labels=[pine,truth]",  # PINE trained on the run (a tiny training) beside the RTS labels
        "trainer.epochs=300",
        "identify.neural.enabled=true",  # the neural variant beside the polynomial (a tiny training)
        "identify.neural.epochs=300",
        f"tracking.uri={mlflow_uri}",
    ]
    out = tmp_path / "run"
    metrics = run_stage(stage_named("identify"), compose_config("identify", overrides), out)
    coef = pd.read_csv(out / "coefficients.csv")
    assert list(coef.columns[:8]) == [
        "name", "status", "prior", "identified", "ci_low", "ci_high", "reference", "rel_error_pct"
    ]  # fmt: skip
    assert set(coef[coef.status == "held"].name) >= {"m_x", "m_y", "J_z", "k0"}
    for k in ("overshoot_1_deg", "overshoot_2_deg"):
        assert abs(metrics[f"predict/zigzag_20_20/{k}/error"]) < 3.0, metrics
    assert math.isfinite(metrics["predict/turning_35/advance_m/error_pct"])
    assert metrics["predict/trial/heading_rmse_deg"] < 5.0  # against the measured run (no truth in it)
    assert (out / "predicted_zigzag_20_20.png").exists() and (out / "metrics.json").exists()
    rows = pd.read_csv(out / "estimators.csv").set_index("labels")
    assert list(rows.index) == ["rts", "pine", "truth"]
    assert rows.loc["truth", "os1_error_deg"] == pytest.approx(
        metrics["compare/truth/predict/zigzag_20_20/overshoot_1_deg/error"]
    )
    assert rows.loc["rts", "os1_error_deg"] == metrics["predict/zigzag_20_20/overshoot_1_deg/error"]
    # the PINE row: labels of the PINE trained on the run (saved beside), regressed and predicted like the others
    assert (out / "pine_model" / "model.json").exists() and "time/pine_train_s" in metrics
    assert np.isfinite(rows.loc["pine", ["label_X_r2", "label_N_r2", "os1_error_deg"]].to_numpy(float)).all()
    assert rows.loc["pine", "label_N_r2"] != rows.loc["rts", "label_N_r2"]  # its own estimates, not the RTS
    # the neural variant: its own predictions beside the polynomial's, one row each in models.csv, and its model
    # a simulator model of `pine simulate simulator.hydrodynamics=<dir>`
    models = pd.read_csv(out / "models.csv").set_index("model")
    assert list(models.index) == ["polynomial", "neural"]
    assert models.loc["polynomial", "os1_error_deg"] == metrics["predict/zigzag_20_20/overshoot_1_deg/error"]
    assert "neural/predict/zigzag_20_20/heading_rmse_deg" in metrics  # its prediction ran
    expected = metrics.get("neural/predict/zigzag_20_20/overshoot_1_deg/error", math.nan)  # NaN: not reached
    assert models.loc["neural", "os1_error_deg"] == pytest.approx(expected, nan_ok=True)
    assert (out / "predicted_zigzag_20_20_neural.csv").exists() and "neural/fit/train/Y/r2" in metrics
    neural = compose_config("simulate", [f"simulator.hydrodynamics={out / 'neural_model'}"])
    sim, meta, _ = read_or_simulate(neural, ship, None, {**neural.maneuver, "duration": 30.0})
    assert np.isfinite(sim[["u", "v", "r"]].to_numpy()).all() and meta["hydrodynamics"].endswith(
        "neural_model"
    )
    cfg = compose_config("simulate", ["ship=identified", f"hydra.searchpath=[file://{out}]"])
    ship = instantiate(cfg.ship)
    assert ship.name == "kass-identified" and ship.mmg.Y_v == pytest.approx(
        coef.set_index("name").identified["Y_v"]
    )
    sim, _, _ = read_or_simulate(cfg, ship, None, {**cfg.maneuver, "duration": 60.0})
    assert np.isfinite(sim[["u", "v", "r"]].to_numpy()).all()


def test_validation_data_paths_are_read_from_the_project_root(tmp_path, monkeypatch):
    """A relative validation_data path is relative to the project root, like every data path, whatever the
    working directory."""
    import os

    from conftest import compose_config
    from pine.paths import project_root
    from pine.stages.identify import _validation_runs

    cfg = compose_config("identify", ["maneuver.duration=20", "simulator.dt=0.5"])
    cfg.validation = {}  # the measured run alone
    ship = instantiate(cfg.ship)
    run, _, _ = read_or_simulate(cfg, ship, None, cfg.maneuver)
    path = write_dataset(run, tmp_path / "trial.parquet")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    cfg.validation_data = [os.path.relpath(path, project_root())]
    runs = _validation_runs(cfg, ship, set(), None)
    assert list(runs) == ["trial"] and len(runs["trial"][0]) == len(run)
