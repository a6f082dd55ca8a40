"""pine search: the Optuna driver on tiny grids through the real simulation stage (short maneuvers, few epochs)."""

from __future__ import annotations

import json
import math

import optuna
import pandas as pd
import pytest
from omegaconf import OmegaConf

from conftest import CONF_DIR, fresh_mlflow
from pine.search import grid_space, overrides_for, parse_space

# Shrunk simulation stage: 100 s / 60 s zigzags (1000 / 600 samples), a few full-batch epochs.
TINY_BASE = [
    "experiment=paper_sim",
    "train_maneuver.duration=100",
    "test_maneuver.duration=60",
    "figures=false",
    "log_models=false",
]
TINY_SPACE = (
    "[{name:layers,key:model.hidden_layers,grid:[1,2]},{name:neurons,key:model.width,grid:[3]},"
    "{name:activation,key:model.activation,grid:[tanh,relu]}]"
)


def base_overrides(epochs: int, val_every: int) -> str:
    items = [f"trainer.epochs={epochs}", f"trainer.val_every={val_every}", *TINY_BASE]
    return "search.base_overrides=[" + ",".join(f'"{o}"' for o in items) + "]"


def search_overrides(
    tmp,
    epochs=20,
    val_every=10,
    report=(10, 20),
    space=TINY_SPACE,
    study="tiny",
    mlflow_uri=None,
    plots=False,
):
    return [
        base_overrides(epochs, val_every),
        f"search.report_epochs=[{','.join(map(str, report))}]",
        f"search.space={space}",
        f"search.storage=sqlite:///{tmp / 'optuna.db'}",
        f"search.study_name={study}",
        f"search.plots={str(plots).lower()}",
        f"tracking.uri={mlflow_uri or 'sqlite:///' + str(tmp / 'mlruns' / 'mlflow.db')}",
    ]


@pytest.fixture
def shared_mlflow(mlflow_template, tmp_path) -> str:
    return fresh_mlflow(mlflow_template, tmp_path)


def test_space_parsing_and_trial_overrides(compose):
    cfg = compose("search", [])
    params = parse_space(cfg.search.space)
    assert [p.name for p in params] == ["layers", "neurons", "activation"]
    space = grid_space(params)
    assert space == {
        "layers": [1, 2, 3, 4, 5],
        "neurons": [3, 6, 9, 12, 15],
        "activation": ["linear", "tanh", "relu", "sigmoid"],
    }
    assert (
        len(space["layers"])
        * len(space["neurons"])
        * len(space["activation"])
        * len(cfg.search.report_epochs)
        == 600
    )
    assert overrides_for(params, {"layers": 5, "neurons": 15, "activation": "tanh"}) == [
        "model.hidden_layers=5",
        "model.width=15",
        "model.activation=tanh",
    ]
    with pytest.raises(ValueError, match=r"search.space\[0\].*'grid'"):
        parse_space([{"name": "a", "key": "model.width"}])
    tpe = compose("search", ["search=tpe"])
    with pytest.raises(ValueError, match="missing for \\['lr', 'lambda_d', 'lambda_p'\\]"):
        grid_space(parse_space(tpe.search.space))
    voyage = compose("search", ["search=voyage_grid"])
    assert grid_space(parse_space(voyage.search.space))["neurons"] == [16, 32, 64, 128, 256]
    assert voyage.search.objective == "val/loss_d + val/loss_p"


def test_trial_configs_come_from_a_given_config_dir_not_a_computed_one(tmp_path):
    """Outside a running Hydra app the search composes only from the config dir it is given (no conf/ path of
    its own): a copy of conf/ with another default ship is what the trial sees."""
    import shutil

    from pine.search import compose_trial

    with pytest.raises(ValueError, match="conf_dir"):
        compose_trial("simulation", [])
    conf = tmp_path / "conf"
    shutil.copytree(CONF_DIR, conf)
    text = (conf / "simulation.yaml").read_text().replace("  - ship: kass\n", "  - ship: kvlcc2\n", 1)
    (conf / "simulation.yaml").write_text(text)
    assert compose_trial("simulation", [], conf).ship.name == "kvlcc2"
    assert compose_trial("simulation", [], CONF_DIR).ship.name == "kass"


def test_trial_config_is_the_simulation_config_with_the_trial_overrides(compose, tmp_path):
    """Each trial composes conf/simulation.yaml with Hydra's compose API: every searched key lands where
    pine simulation reads it (model.width, trainer.optimizer.lr, loss.lambda_d...)."""
    from pine.search.objective import Objective

    cfg = compose("search", ["search=tpe", *search_overrides(tmp_path)[:1]])
    obj = Objective(
        cfg,
        parse_space(cfg.search.space),
        [10, 20],
        data=None,
        train=None,
        parent_run_id="",
        conf_dir=CONF_DIR,
    )
    values = {
        "layers": 4,
        "neurons": 12,
        "activation": "sigmoid",
        "lr": 0.0031,
        "lambda_d": 0.5,
        "lambda_p": 2.0,
    }
    tc = obj.trial_config(values)
    reference = compose("simulation", ["experiment=paper_sim"])
    assert (tc.model.hidden_layers, tc.model.width, tc.model.activation) == (4, 12, "sigmoid")
    assert (
        tc.trainer.optimizer.lr == pytest.approx(0.0031)
        and tc.loss.lambda_d == 0.5
        and tc.loss.lambda_p == 2.0
    )
    assert tc.trainer.epochs == 20 and tc.train_maneuver.duration == 100
    assert tc.ship == reference.ship and tc.ekf == reference.ekf and tc.model.inputs == reference.model.inputs
    # value overrides update one composition of the base config; equal to a Hydra compose of the trial
    from pine.search.objective import compose_trial
    from pine.search.space import overrides_for

    trial_overrides = overrides_for(obj.params, values)
    composed = compose_trial("simulation", [*cfg.search.base_overrides, *trial_overrides], CONF_DIR)
    assert OmegaConf.to_yaml(obj._override_base(trial_overrides)) == OmegaConf.to_yaml(composed)
    assert obj._override_base(["sensors=ideal"]) is None and obj._override_base(["+model.new=1"]) is None


def test_value_at_epoch_e_of_a_long_run_equals_an_e_epoch_run(compose):
    """The paper grid's epoch axis is read from one training per cell: with the seed, full batch and a
    constant learning rate fixed, epoch 10 of a 20-epoch run is the 10-epoch run."""
    from pine.model import train_model
    from pine.simulated import prepare_simulation

    cfg = compose(
        "simulation", [*TINY_BASE, "model.hidden_layers=2", "model.width=6", "trainer.val_every=10"]
    )
    data = prepare_simulation(cfg)
    seen = {}
    long = train_model(
        OmegaConf.merge(cfg, {"trainer": {"epochs": 20}}),
        data,
        "long",
        callbacks=(lambda e, m: seen.setdefault(e, m),),
        log_to_mlflow=False,
    )
    short = train_model(OmegaConf.merge(cfg, {"trainer": {"epochs": 10}}), data, "short", log_to_mlflow=False)
    assert sorted(seen) == [10, 20]
    for key in ("val/nrmse_mean", "val/loss", "val/X/nrmse", "val/N/nrmse"):
        assert seen[10][key] == pytest.approx(short.metrics[key], rel=1e-6, abs=1e-9), key
    assert seen[20]["val/nrmse_mean"] == pytest.approx(long.metrics["val/nrmse_mean"], rel=1e-12)
    assert seen[20]["val/nrmse_mean"] != pytest.approx(
        seen[10]["val/nrmse_mean"], rel=1e-6
    )  # it did train on


@pytest.mark.slow
def test_tiny_grid_end_to_end(compose, tmp_path, shared_mlflow):
    import mlflow

    from pine.model import train_model
    from pine.search import run_search
    from pine.simulated import prepare_simulation

    ov = search_overrides(tmp_path, mlflow_uri=shared_mlflow, plots=True)
    cfg = compose("search", ov)
    out = tmp_path / "run"
    metrics = run_search(cfg, out, conf_dir=CONF_DIR)

    df = pd.read_csv(out / "search_results.csv")
    assert list(df.columns) == [
        "trial",
        "layers",
        "neurons",
        "activation",
        "epochs",
        "value",
        "wall_time_s",
        "state",
    ]
    assert len(df) == 2 * 1 * 2 * 2 and df.groupby(["layers", "neurons", "activation"]).ngroups == 4
    assert sorted(df["epochs"].unique()) == [10, 20] and df["value"].map(math.isfinite).all()
    assert (df["wall_time_s"] > 0).all()
    best = df.loc[df["value"].idxmin()]
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["search/best_value"] == pytest.approx(best["value"]) and saved["search/trainings"] == 4
    assert (saved["search/best/layers"], saved["search/best/activation"], saved["search/best/epochs"]) == (
        best["layers"],
        best["activation"],
        best["epochs"],
    )
    assert metrics["search/rows"] == 8 and metrics["search/duplicates"] == 0
    assert (out / "optuna_contour.png").stat().st_size > 1000 and (out / "optuna_importance.png").exists()

    # the value in the table is what `pine simulation`'s training (pine.model.train_model) gives for that cell
    cell = df[(df.layers == 2) & (df.activation == "relu") & (df.epochs == 20)].iloc[0]
    sim = compose(
        "simulation",
        [
            *TINY_BASE,
            "trainer.epochs=20",
            "trainer.val_every=10",
            "model.hidden_layers=2",
            "model.width=3",
            "model.activation=relu",
        ],
    )
    fit = train_model(sim, prepare_simulation(sim), "check", log_to_mlflow=False)
    # the search trained this cell in a pack beside others: a tile's products sum in another order (float32), so
    # equal to float tolerance (the packed engine's 1e-5 contract); 1e-9 held on AVX-512, not on AVX2 (3.8e-9)
    assert fit.metrics["val/nrmse_mean"] == pytest.approx(cell["value"], rel=1e-6)

    # the best cell as an experiment file that pine simulation composes
    exp = out / "experiment" / "search_best.yaml"
    assert exp.read_text().startswith("# @package _global_")
    assert f"--config-dir {out.resolve()} experiment=search_best" in exp.read_text()
    best_sim = compose("simulation", [f"hydra.searchpath=[file://{out}]", "experiment=search_best"])
    assert (
        best_sim.model.hidden_layers,
        best_sim.model.width,
        best_sim.model.activation,
        best_sim.trainer.epochs,
    ) == (int(best["layers"]), int(best["neurons"]), best["activation"], int(best["epochs"]))

    # MLflow: one parent run for the study, one nested run per trial, the plots and the table as artifacts
    mlflow.set_tracking_uri(shared_mlflow)
    runs = mlflow.search_runs(experiment_names=["pine-search"], output_format="list")
    parents = [
        r
        for r in runs
        if r.data.tags.get("pine.role") == "search" and r.data.tags.get("optuna.study") == "tiny"
    ]
    assert len(parents) == 1
    children = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    assert len(children) == 4 and all(r.info.status == "FINISHED" for r in children)
    assert all("val/nrmse_mean" in r.data.metrics for r in children)  # train_model logged its history there
    names = {a.path for a in mlflow.MlflowClient().list_artifacts(parents[0].info.run_id)}
    assert {"search_results.csv", "optuna_contour.png", "metrics.json"} <= names

    # the same command again: the study is complete, nothing is trained twice, same results
    again = run_search(compose("search", ov), tmp_path / "run2", conf_dir=CONF_DIR)
    assert again["search/trainings_this_worker"] == 0
    pd.testing.assert_frame_equal(pd.read_csv(tmp_path / "run2" / "search_results.csv"), df)

    # the trials trained in packs (search.pack_size=auto, the default); one by one (pack_size=1, the
    # autograd loop) the table is the same within float tolerance, with the same best cell
    alone_ov = [
        *search_overrides(tmp_path, study="tiny_alone", mlflow_uri=shared_mlflow),
        "search.pack_size=1",
    ]
    alone_ov[0] = alone_ov[0].replace('"figures=false"', '"figures=false","trainer.engine=autograd"')
    run_search(compose("search", alone_ov), tmp_path / "alone", conf_dir=CONF_DIR)
    alone = pd.read_csv(tmp_path / "alone" / "search_results.csv")
    key = ["layers", "neurons", "activation", "epochs"]
    merged = df.merge(alone, on=key, suffixes=("", "_alone"))
    assert len(merged) == len(df) == 8
    assert merged["value"].to_numpy() == pytest.approx(merged["value_alone"].to_numpy(), rel=1e-5)
    assert alone.loc[alone["value"].idxmin(), key].tolist() == best[key].tolist()


@pytest.mark.slow
def test_tpe_with_pruner_tunes_lr_and_loss_weights(compose, tmp_path, shared_mlflow):
    from pine.search import run_search

    space = (
        "[{name:layers,key:model.hidden_layers,grid:[1,2]},{name:activation,key:model.activation,grid:[tanh,relu]},"
        "{name:lr,key:trainer.optimizer.lr,low:1e-3,high:3e-2,log:true},{name:lambda_d,key:loss.lambda_d,low:0.1,high:10,log:true}]"
    )
    ov = [
        *search_overrides(
            tmp_path,
            epochs=20,
            val_every=5,
            report=(5, 10, 15, 20),
            space=space,
            study="tpe_tiny",
            mlflow_uri=shared_mlflow,
        ),
        "search=tpe",
        "search.n_trials=6",
        "search.n_startup_trials=2",
        "search.pruner_startup_trials=1",
        "search.seed_per_worker=false",
    ]  # one process: a fixed sampler seed makes the trials reproducible
    cfg = compose("search", ov)
    assert cfg.search.sampler == "tpe" and cfg.search.pruner == "median"
    run_search(cfg, tmp_path / "run", conf_dir=CONF_DIR)
    study = optuna.load_study(study_name="tpe_tiny", storage=f"sqlite:///{tmp_path / 'optuna.db'}")
    done = study.get_trials(states=(optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.PRUNED))
    assert len(done) == 6
    assert len({round(t.params["lr"], 12) for t in done}) == 6  # a continuous lr per trial
    df = pd.read_csv(tmp_path / "run" / "search_results.csv")
    assert {"lr", "lambda_d"} <= set(df.columns) and df.groupby("trial").ngroups == 6
    pruned = [t for t in done if t.state == optuna.trial.TrialState.PRUNED]
    assert pruned and all(max(t.intermediate_values) < 20 for t in pruned)  # a pruned trial stops early
    # trained in packs of n_startup_trials (pack_size=auto): each trial its own nested MLflow run
    import mlflow

    mlflow.set_tracking_uri(shared_mlflow)
    runs = mlflow.search_runs(experiment_names=["pine-search"], output_format="list")
    trial_runs = [
        r for r in runs if r.data.tags.get("optuna.study") == "tpe_tiny" and "optuna.trial" in r.data.tags
    ]
    assert sorted(int(r.data.tags["optuna.trial"]) for r in trial_runs) == sorted(t.number for t in done)
    assert {r.info.status for r in trial_runs if r.data.tags.get("optuna.state") == "PRUNED"} <= {"KILLED"}
