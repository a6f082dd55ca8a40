"""A synthetic voyage scenario (config group ``synthetic``: conf/synthetic/*.yaml) sailed and written to files.

``synthetic_voyage(ship, scenario)`` turns a scenario mapping (route, duration, speeds, autopilot, current,
sensors, speed log, gaps) into a :func:`pine.voyage.synthetic.simulate_voyage` call; ``write_synthetic`` writes the log,
the truth file and ``<log>_info.json``. Both ``pine simulate-voyage`` (scenario ``cfg.synthetic``) and the
voyage data preparation (``cfg.data.synthetic``, when ``data.generate_if_missing`` finds no log) use them, so
the scenario always comes from the composed config, never from a file path of its own.
"""

from __future__ import annotations

import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from pine.config import typed
from pine.config.voyage import SyntheticConfig
from pine.voyage.synthetic import KOREA_ROUTE, simulate_voyage


def synthetic_voyage(
    ship, scenario: SyntheticConfig | Mapping[str, Any]
) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Sail the synthetic ``scenario`` (the ``synthetic`` node, or a mapping of conf/synthetic/*.yaml: the keys it
    lacks take the schema's defaults, pine.config.voyage.SyntheticConfig) with ``ship``: (log, truth, info)."""
    sc = typed(SyntheticConfig, scenario)
    same = (
        "dt",
        "speed_kn",
        "leg_speed_factors",
        "autopilot",
        "current",
        "sensors",
        "gaps",
        "rps_rate",
        "recorder",
    )
    return simulate_voyage(
        ship,
        waypoints=sc.waypoints or KOREA_ROUTE,  # None: the schema's word for the Korea route
        duration_s=sc.duration_h * 3600.0,
        start_time=sc.start,
        speed_log=sc.log,
        **{k: getattr(sc, k) for k in same},  # the keywords named as the scenario's keys
    )


def write_synthetic(
    log_df: pd.DataFrame, truth: pd.DataFrame, info: dict, log_path: Path, truth_path: Path
) -> None:
    """The log and the truth table (.parquet, or .csv with ISO times) and ``<log stem>_info.json`` beside the log."""
    log_path.parent.mkdir(parents=True, exist_ok=True)
    truth_path.parent.mkdir(parents=True, exist_ok=True)
    for df, path in ((log_df, log_path), (truth, truth_path)):
        if path.suffix.lower() == ".csv":
            df.assign(time=df["time"].dt.strftime("%Y-%m-%dT%H:%M:%S.%fZ")).to_csv(path, index=False)
        else:
            df.to_parquet(path, index=False)
    log_path.with_name(log_path.stem + "_info.json").write_text(json.dumps(info, indent=2, default=str))
