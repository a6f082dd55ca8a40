"""`pine <stage>` end to end: usage, stage names and aliases, config errors as one line and exit 2 before any
work, Hydra flags, run dir, metrics.json, MLflow run, the stage wrapper."""

from __future__ import annotations

import json
import subprocess
import sys

import pytest

from pine.cli import main
from pine.config.stages import STAGES, stage_named
from pine.runtime import run_stage


def _pine(*args, cwd=None):
    return subprocess.run(
        [sys.executable, "-m", "pine.cli", *args], capture_output=True, text=True, cwd=cwd, timeout=300
    )


def test_usage_lists_every_stage_and_the_old_names(capsys):
    assert main(["--help"]) == 0
    out = capsys.readouterr().out
    for stage in STAGES:
        assert stage.name in out
    assert "simulate = simulate-maneuver" in out and "simulation = simulation-study" in out
    assert main(["nope"]) == 2 and "unknown stage 'nope'" in capsys.readouterr().err
    assert main(["simulate_voyage"]) == 2  # a config name is not a stage name


def test_pine_alone_prints_the_usage_and_exits_2():
    res = _pine()
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr.startswith("usage: pine <stage>") and "simulation-study" in res.stderr


@pytest.mark.parametrize(
    ("override", "named"),
    [
        ("+trainer.epoch=5", "trainer.epoch: unknown key; did you mean trainer.epochs?"),
        ("trainer.epoch=5", "trainer.epoch: unknown key; did you mean trainer.epochs?"),
        (
            "trainer.epochs=abc",
            "trainer.epochs=abc: Value 'abc' of type 'str' could not be converted to Integer",
        ),
        (
            "ship=nope",
            "ship=nope: no such option in conf/ship/; available: ane_laesoe, gunnerus, kass, kvlcc2, kvlcc2_l7, nb_palmer",
        ),
    ],
)
def test_config_errors_are_one_line_and_exit_2_before_any_work(tmp_path, override, named):
    """The issue's cases: `pine simulation +trainer.epoch=5` trained 3000 epochs and exited 0 before."""
    run = tmp_path / "run"
    res = _pine("simulation", override, f"hydra.run.dir={run}", f"tracking.uri=sqlite:///{tmp_path}/m.db")
    assert res.returncode == 2
    assert res.stderr.splitlines() == [f"pine simulation: {named}"], res.stderr
    assert not run.exists() and not (tmp_path / "m.db").exists()  # nothing started


def test_every_job_of_a_sweep_is_checked(tmp_path):
    res = _pine("simulation-study", "-m", "trainer.epochs=3,abc", f"hydra.sweep.dir={tmp_path / 's'}")
    assert res.returncode == 2 and res.stderr.splitlines() == [
        "pine simulation-study: trainer.epochs=abc: Value 'abc' of type 'str' could not be converted to Integer"
    ]
    assert not (tmp_path / "s").exists()


def test_simulate_help_and_cfg_job_with_new_and_old_name():
    res = _pine("simulate-maneuver", "--help")
    assert res.returncode == 0 and "== Configuration groups ==" in res.stdout and "name: kass" in res.stdout
    res = _pine("simulate-maneuver", "--cfg", "job", "ship=kvlcc2", "maneuver=zigzag_20_20")
    assert res.returncode == 0, res.stderr
    assert "delta_deg: 20" in res.stdout and "name: kvlcc2" in res.stdout
    old = _pine("simulate", "--cfg", "job", "ship=kvlcc2", "maneuver=zigzag_20_20")
    assert old.returncode == 0 and old.stdout == res.stdout
    assert "'simulate' is now 'pine simulate-maneuver'" in old.stderr


def test_an_input_error_is_one_line_and_exit_2(compose, tmp_path, capsys, mlflow_uri):
    """The wrapper every stage runs in: a bad input file is one line on stderr and SystemExit(2), no traceback."""
    cfg = compose("ekf", [f"data.path={tmp_path / 'missing.parquet'}", f"tracking.uri={mlflow_uri}"])
    with pytest.raises(SystemExit) as stop:
        run_stage(stage_named("ekf"), cfg, tmp_path / "run")
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert err == [f"pine ekf: file {tmp_path / 'missing.parquet'}: no such file"]


@pytest.mark.parametrize(
    "stage, overrides, line",
    [
        (
            "simulate_voyage",
            ["synthetic.duration_h=1", "export_dir=null"],
            "pine simulate-voyage: speed_kn=auto: the synthetic route (964 km) needs 531.3 kn mean in 1 h, far "
            "above the ship's design speed 15.5 kn: give speed_kn or a longer duration_h",
        ),
        (
            "simulate",
            ["simulator.hydrodynamics=/nonexistent/model"],
            "pine simulate-maneuver: /nonexistent/model: not a neural hydrodynamic model (no "
            "neural_hydrodynamics.json and neural_hydrodynamics.pt; `pine identify identify.neural.enabled=true` "
            "writes one into <run dir>/neural_model)",
        ),
        (
            "simulation",
            ["model.activation=softmax", "train_maneuver.duration=20", "test_maneuver.duration=20"],
            "pine simulation-study: model.activation='softmax': choose one of ['linear', 'tanh', 'relu', 'sigmoid']",
        ),
    ],
)
def test_a_config_value_the_stage_cannot_use_is_one_line_and_exit_2(
    compose, tmp_path, capsys, mlflow_uri, stage, overrides, line
):
    """A value that passes the schema but not the stage (a route too long for its duration, an unknown
    activation) is a ConfigError: one line naming the key, exit code 2, no traceback."""
    cfg = compose(stage, [*overrides, f"tracking.uri={mlflow_uri}"])
    with pytest.raises(SystemExit) as stop:
        run_stage(stage_named(stage), cfg, tmp_path / "run")
    assert stop.value.code == 2
    err = capsys.readouterr().err  # MLflow's own store messages may come before the line
    assert "Traceback" not in err and [e for e in err.splitlines() if e.startswith("pine")] == [line]


def test_the_wrapper_refuses_a_key_the_schema_does_not_know(compose, tmp_path, capsys):
    from omegaconf import OmegaConf

    cfg = compose("simulate")
    OmegaConf.update(cfg, "maneuver.psi", 3, force_add=True)
    with pytest.raises(SystemExit):
        run_stage(stage_named("simulate"), cfg, tmp_path)
    assert (
        "pine simulate-maneuver: maneuver.psi: unknown key; did you mean maneuver.psi_deg?"
        in capsys.readouterr().err
    )


@pytest.mark.slow
def test_simulate_writes_dataset_metrics_and_mlflow_run(tmp_path, mlflow_uri):
    out = tmp_path / "run"
    res = _pine(
        "simulate-maneuver",
        "ship=kvlcc2",
        "maneuver=zigzag_10_10",
        "maneuver.duration=300",
        "sensors=realistic",
        f"hydra.run.dir={out}",
        f"tracking.uri={mlflow_uri}",
    )
    assert res.returncode == 0, res.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["zigzag/overshoot_1_deg"] == pytest.approx(5.0, abs=0.5)
    from pine.data import read_dataset

    df, meta = read_dataset(out / "dataset.parquet", require_forces=True)
    assert meta["ship"] == "kvlcc2" and meta["sensors"] == "realistic" and len(df) == 3001
    import mlflow

    mlflow.set_tracking_uri(mlflow_uri)
    runs = mlflow.search_runs(experiment_names=["pine-simulate"], output_format="list")
    assert len(runs) == 1 and runs[0].info.status == "FINISHED"
    # MLflow shows 5 significant digits (pine.tracking.shown); metrics.json keeps them all
    assert runs[0].data.metrics["zigzag/overshoot_1_deg"] == pytest.approx(
        metrics["zigzag/overshoot_1_deg"], rel=1e-4
    )
    assert runs[0].data.params["ship.name"] == "kvlcc2"
    arts = {a.path for a in mlflow.MlflowClient().list_artifacts(runs[0].info.run_id)}
    assert {"fig3_states.png", "metrics.json", "data"} <= arts


def test_simulate_multirun_both_ships(tmp_path, mlflow_uri):
    res = _pine(
        "simulate-maneuver",
        "-m",
        "ship=kass,kvlcc2",
        "maneuver.duration=60",
        "simulator.dt=0.5",
        "figure=false",
        f"hydra.sweep.dir={tmp_path / 'sweep'}",
        f"tracking.uri={mlflow_uri}",
    )
    assert res.returncode == 0, res.stderr[-3000:]
    assert (tmp_path / "sweep" / "0" / "metrics.json").exists() and (
        tmp_path / "sweep" / "1" / "metrics.json"
    ).exists()
    import mlflow

    mlflow.set_tracking_uri(mlflow_uri)
    runs = mlflow.search_runs(experiment_names=["pine-simulate"], output_format="list")
    parents = [r for r in runs if r.data.tags.get("pine.role") == "sweep"]
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId")]
    assert len(parents) == 1 and len(children) == 2
    assert {c.data.tags["mlflow.parentRunId"] for c in children} == {parents[0].info.run_id}


def test_run_dirs_are_named_after_the_stage_config(tmp_path):
    res = _pine("simulation-study", "--cfg", "hydra", "-p", "hydra.job.name")
    assert res.returncode == 0 and res.stdout.strip().endswith("simulation"), res.stdout


def test_ekf_accepts_a_dataset_path_as_data():
    from pine.cli import _expand_path_shorthand

    assert _expand_path_shorthand("ekf", ["data=runs/a.parquet", "ship=kvlcc2"]) == [
        "data.path=runs/a.parquet",
        "ship=kvlcc2",
    ]
    assert _expand_path_shorthand("ekf", ["data=b.csv"]) == ["data.path=b.csv"]
    assert _expand_path_shorthand("voyage", ["data=ferry_ais"]) == ["data=ferry_ais"]
    res = _pine("ekf", "data=/tmp/some/where.parquet", "--cfg", "job")
    assert res.returncode == 0, res.stderr
    assert "path: /tmp/some/where.parquet" in res.stdout
