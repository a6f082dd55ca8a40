"""One voyage data preparation (pine.voyage.prepare): `pine voyage` and `pine finetune data=synthetic_voyage` train
on the same tables; the synthetic scenario comes from the composed config; stages never import each other."""

from __future__ import annotations

import ast
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]


def _short_voyage(tmp_path) -> list[str]:
    """Overrides of data=synthetic_voyage: a 1.5 h scenario sailed into tmp_path (the log is missing), ranges in it."""
    return [
        f"data.path={tmp_path / 'voyage_log.parquet'}",
        f"data.truth={tmp_path / 'voyage_truth.parquet'}",
        "data.synthetic.duration_h=1.5",
        "data.synthetic.speed_kn=12.0",
        "data.synthetic.gaps=[]",
        "voyage.train.start=2025-05-17T12:05:00Z",
        "voyage.train.end=2025-05-17T12:50:00Z",
        "voyage.test.start=2025-05-17T12:56:00Z",
        "voyage.test.end=2025-05-17T13:30:00Z",
    ]


def test_finetune_trains_on_the_tables_of_pine_voyage(compose, tmp_path):
    """The bug this guards: finetune's own copy of the preparation skipped voyage.smooth and voyage.labels=rts,
    and its defaults list let ekf=default override the data config's EKF noise, so its labels differed too."""
    from pine.stages.finetune import target_data
    from pine.voyage.prepare import prepare_voyage

    short = _short_voyage(tmp_path)
    voyage_cfg = compose("voyage", short)
    finetune_cfg = compose("finetune", ["data=synthetic_voyage", "ship=kass", *short])
    assert finetune_cfg.ekf == voyage_cfg.ekf and finetune_cfg.voyage == voyage_cfg.voyage

    voyage = prepare_voyage(voyage_cfg)  # what `pine voyage` trains on (pine.stages.voyage.run_voyage)
    log_df = pd.read_parquet(tmp_path / "voyage_log.parquet")  # sailed from data.synthetic, overrides applied
    assert (log_df["time"].iloc[-1] - log_df["time"].iloc[0]).total_seconds() == 1.5 * 3600
    ship, train, val, test = target_data(finetune_cfg)  # what `pine finetune` trains and evaluates on

    assert ship.name == voyage.ship.name == "kass"
    pd.testing.assert_frame_equal(train, voyage.train, check_exact=True)
    pd.testing.assert_frame_equal(val, voyage.val, check_exact=True)
    assert len(test) == len(voyage.test_pieces)
    for mine, theirs in zip(test, voyage.test_pieces):
        pd.testing.assert_frame_equal(mine, theirs, check_exact=True)
    # the data config's recipe reached the tables: smoothed PINE inputs and RTS-smoothed pseudo-labels
    assert {"u_raw", "v_raw", "r_raw", "X_rts"} <= set(train.columns)
    assert (train["u"] != train["u_raw"]).mean() > 0.99
    assert train["X_ekf"].equals(train["X_rts"]) and val["N_ekf"].equals(val["N_rts"])
    assert not voyage.train_lab["X_ekf"].equals(voyage.train_lab["X_rts"])  # the forward filter stays there
    assert len(train) + len(val) == voyage.metrics["split/train_samples"] == 2701  # 12:05:00 .. 12:50:00


def test_scenario_choice_composes_from_the_synthetic_group(compose):
    cfg = compose("voyage", ["data.synthetic.duration_h=6", "data.synthetic.sensors.seed=3"])
    korea = compose("simulate_voyage").synthetic  # the same group file `pine simulate-voyage` sails
    assert cfg.data.synthetic.name == "korea" and cfg.data.synthetic.duration_h == 6
    assert cfg.data.synthetic.sensors.seed == 3
    assert cfg.data.synthetic.autopilot == korea.autopilot and cfg.data.synthetic.gaps == korea.gaps


def _stage_imports(path: Path) -> list[str]:
    tree = ast.parse(path.read_text())
    found = []
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom) and node.module:
            names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
        elif isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        else:
            continue
        found += [n for n in names if n == "pine.stages" or n.startswith("pine.stages.")]
    # the one reporter (StageResult, report) is not a stage: every stage hands it its result
    return [n for n in found if n != "pine.stages.report" and not n.startswith("pine.stages.report.")]


def test_no_stage_or_search_module_imports_a_stage():
    """Shared steps live in the library: a stage module (or the search) importing pine.stages.* is a second home
    (the stages' one reporter, pine.stages.report, aside)."""
    offenders = {
        str(p.relative_to(ROOT)): _stage_imports(p)
        for folder in ("src/pine/stages", "src/pine/search")
        for p in sorted((ROOT / folder).glob("*.py"))
        if _stage_imports(p)
    }
    assert offenders == {}
    searched = [str(v) for p in (ROOT / "conf" / "search").glob("*.yaml") for v in p.read_text().split()]
    assert not [v for v in searched if v.startswith("pine.stages.")]  # search.prepare / search.train
    from pine.config import SearchConfig  # the search files name only what differs from these defaults

    assert not [v for v in (SearchConfig.prepare, SearchConfig.train) if v.startswith("pine.stages.")]
