"""pine identify from several runs: a maneuver list and the same runs as a path list give the same fit, no
filter state crosses from one run to the next, the validation maneuvers never reach the fit or the choice of
lambda, and the stage writes the leave-out table and the identifiability report."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config import load_option
from pine.config.stages import stage_named
from pine.data import write_dataset
from pine.runtime import run_stage
from pine.simulated import read_or_simulate
from pine.stages.identify import TrainingRun, label_runs

FAST = [
    "simulator.dt=0.5",
    "identify.bootstrap=20",
    "identify.lambdas=[1e-6,1e-3]",
    "figures=false",
    "validation.zigzag_20_20.duration=300",
    "validation.turning_35.duration=300",
    "validation.turning_m35.duration=300",
    "validation.zigzag_m10_m10.duration=300",
]
MANEUVERS = "identify.maneuvers=[zigzag_10_10,zigzag_m10_m10]"


@pytest.fixture(scope="module")
def paths(tmp_path_factory):
    """The two training maneuvers simulated as the stage simulates them, written as contract datasets."""
    from conftest import compose_config

    cfg = compose_config("identify", FAST)
    ship = instantiate(cfg.ship)
    folder = tmp_path_factory.mktemp("runs")
    out = []
    for name in ("zigzag_10_10", "zigzag_m10_m10"):
        table, meta, _ = read_or_simulate(cfg, ship, None, load_option("maneuver", name))
        out.append(write_dataset(table, folder / f"{name}.parquet", meta))
    return out


@pytest.fixture(scope="module")
def by_name(tmp_path_factory):
    """(metrics, run dir) of the stage on the two maneuvers by name (one run shared by the tests below)."""
    out = tmp_path_factory.mktemp("by_name")
    return _stage([MANEUVERS], out / "run", f"sqlite:///{out / 'mlflow.db'}"), out / "run"


def _stage(overrides, out, mlflow_uri):
    from conftest import compose_config

    cfg = compose_config("identify", [*FAST, *overrides, f"tracking.uri={mlflow_uri}"])
    return run_stage(stage_named("identify"), cfg, out)


@pytest.mark.slow
def test_a_maneuver_list_and_the_same_runs_as_paths_give_the_same_fit(paths, by_name, tmp_path, mlflow_uri):
    by_name, names = by_name
    by_path = _stage([f"data.paths=[{paths[0]},{paths[1]}]"], tmp_path / "paths", mlflow_uri)
    a = pd.read_csv(names / "coefficients.csv").set_index("name").identified
    b = pd.read_csv(tmp_path / "paths" / "coefficients.csv").set_index("name").identified
    np.testing.assert_allclose(a.to_numpy(), b.to_numpy(), rtol=1e-9)
    assert by_name["fit/runs"] == by_path["fit/runs"] == 2.0
    assert by_name["fit/lambda"] == by_path["fit/lambda"]
    table = pd.read_csv(names / "predictions.csv").set_index("maneuver")
    assert list(table.index) == [
        "zigzag_20_20",
        "turning_35",
        "turning_m35",
    ]  # zigzag_m10_m10 is a training run
    assert np.isfinite(table.loc["zigzag_20_20", ["overshoot_1_error_deg", "heading_rmse_deg"]]).all()
    assert np.isfinite(table.loc["turning_35", "advance_error_pct"])
    report = pd.read_csv(names / "identifiability.csv")
    assert {"parameter", "vif", "data_share", "moved"} <= set(report.columns) and len(report) > 10


@pytest.mark.slow
def test_the_validation_runs_never_reach_the_fit_or_the_choice_of_lambda(by_name, tmp_path, mlflow_uri):
    """Other validation maneuvers, the same fit; a validation maneuver that is a training run is not predicted
    (zigzag_m10_m10 here: the first run's notes say so)."""
    one, first = by_name
    other = _stage(
        [MANEUVERS, "~validation.turning_35", "~validation.turning_m35", "~validation.zigzag_m10_m10"],
        tmp_path / "b",
        mlflow_uri,
    )
    a = pd.read_csv(first / "coefficients.csv").identified.to_numpy()
    b = pd.read_csv(tmp_path / "b" / "coefficients.csv").identified.to_numpy()
    np.testing.assert_array_equal(a, b)
    assert {k: v for k, v in one.items() if k.startswith("fit/val_error")} == {
        k: v for k, v in other.items() if k.startswith("fit/val_error")
    }
    assert list(pd.read_csv(tmp_path / "b" / "predictions.csv").maneuver) == ["zigzag_20_20"]
    assert not any(k.startswith("predict/zigzag_m10_m10/") for k in one)  # a training run: not predicted


def test_no_filter_state_crosses_from_one_run_to_the_next(paths, tmp_path):
    """The labels of a run are the same whether it is labelled alone or after another run."""
    from conftest import compose_config
    from pine.data import read_dataset
    from pine.stages.report import StageResult

    cfg = compose_config("identify", FAST)
    ship = instantiate(cfg.ship)
    runs = []
    for p in paths:
        table, meta = read_dataset(p)
        runs.append(TrainingRun(p.stem, table, meta, str(p), p.stem))
    icfg = OmegaConf.to_object(cfg.identify)
    both = label_runs(cfg, icfg, ship, runs, ["rts"], {}, tmp_path, StageResult("identify", {}))
    alone = label_runs(cfg, icfg, ship, runs[1:], ["rts"], {}, tmp_path, StageResult("identify", {}))
    for col in ("X_rts", "N_rts", "u_rts", "X_ekf"):
        np.testing.assert_array_equal(both[1].table[col].to_numpy(), alone[0].table[col].to_numpy())
    assert not np.array_equal(
        both[0].table["X_rts"].to_numpy()[:100], both[1].table["X_rts"].to_numpy()[:100]
    )


def test_several_runs_refuse_what_needs_one(paths, tmp_path, capsys):
    from conftest import compose_config

    for extra in (["identify.labels=pine"], ["identify.neural.enabled=true"]):
        cfg = compose_config("identify", [*FAST, f"data.paths=[{paths[0]},{paths[1]}]", *extra])
        with pytest.raises(SystemExit) as stop:
            run_stage(stage_named("identify"), cfg, tmp_path / "run")
        assert stop.value.code == 2
    err = capsys.readouterr().err
    assert "identify.labels=pine trains PINE on one run" in err and "identify.neural.enabled=true" in err
