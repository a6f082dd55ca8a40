"""search=voyage_grid trains through the one voyage data preparation and pine voyage's training (paper Table 4 objective)."""

from __future__ import annotations

import json
import math

import pandas as pd
import pytest
from omegaconf import OmegaConf

from conftest import CONF_DIR, group_option


@pytest.mark.slow
def test_tiny_voyage_grid_through_the_voyage_stage(compose, tmp_path, kass, mlflow_uri):
    from pine.model import train_model
    from pine.search import run_search
    from pine.voyage.prepare import prepare_voyage
    from pine.voyage.scenario import synthetic_voyage, write_synthetic

    syn = OmegaConf.to_container(group_option("synthetic", "korea"))
    syn.update(duration_h=1.0, speed_kn=12.0, gaps=[])
    log_df, truth, info = synthetic_voyage(kass, syn)
    log_path, truth_path = tmp_path / "log.parquet", tmp_path / "truth.parquet"
    write_synthetic(log_df, truth, info, log_path, truth_path)
    base = [
        f"data.path={log_path}",
        f"data.truth={truth_path}",
        "data.generate_if_missing=false",
        "figures=false",
        "voyage.train.start=2025-05-17T12:02:00Z",
        "voyage.train.end=2025-05-17T12:40:00Z",
        "voyage.test.start=2025-05-17T12:42:00Z",
        "voyage.test.end=2025-05-17T13:00:00Z",
        "trainer.epochs=200",
        "trainer.val_every=100",
    ]
    space = "[{name:layers,key:model.hidden_layers,grid:[1]},{name:neurons,key:model.width,grid:[16,32]},{name:activation,key:model.activation,grid:[tanh]}]"
    cfg = compose(
        "search",
        [
            "search=voyage_grid",
            "search.base_overrides=[" + ",".join(f'"{o}"' for o in base) + "]",
            f"search.space={space}",
            "search.report_epochs=[100,200]",
            f"search.storage=sqlite:///{tmp_path / 'optuna.db'}",
            "search.study_name=voyage_tiny",
            "search.plots=false",
            f"tracking.uri={mlflow_uri}",
        ],
    )
    out = tmp_path / "run"
    run_search(cfg, out, conf_dir=CONF_DIR)
    df = pd.read_csv(out / "search_results.csv")
    assert len(df) == 4 and df["value"].map(math.isfinite).all()
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["search/trainings"] == 2
    # headline floor: the best cell's val L_d + L_p after 200 epochs (measured 4.32, width 32) is far below an
    # untrained network's (16.5 / 17.7 for width 32 / 16: what a search whose trainings do not learn would find)
    assert saved["search/best_value"] < 8.0 and saved["search/best/epochs"] == 200, saved
    # the objective is L_d + L_p on the validation split, as the voyage stage's own training gives it
    vcfg = compose("voyage", [*base, "model.hidden_layers=1", "model.width=32", "model.activation=tanh"])
    fit = train_model(vcfg, prepare_voyage(vcfg), "check", log_to_mlflow=False)
    cell = df[(df.neurons == 32) & (df.epochs == 200)].iloc[0]
    assert fit.metrics["val/loss_d"] + fit.metrics["val/loss_p"] == pytest.approx(cell["value"], rel=1e-9)
