"""What a run records: metrics (to MLflow, rounded, and metrics.json) and figures."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any


def shown(value: float) -> float:
    """A metric as the UI should show it: 5 significant digits (metrics.json keeps the full value)."""
    return float(f"{value:.5g}")


def log_metrics(metrics: Mapping[str, float], step: int | None = None, run_id: str | None = None) -> None:
    """Log finite numeric metrics to the active run, or to ``run_id`` (non-finite values are skipped, MLflow
    rejects NaN), rounded to 5 significant digits (:func:`shown`)."""
    import mlflow

    clean = {
        k: shown(float(v))
        for k, v in metrics.items()
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(float(v))
    }
    if clean:
        mlflow.log_metrics(clean, step=step, run_id=run_id)


def write_metrics_json(
    metrics: Mapping[str, Any], run_dir: str | Path, log_to_mlflow: bool = True, first: tuple[str, ...] = ()
) -> Path:
    """Write ``metrics.json`` (flat dict, slash-separated names) into the run dir and log the same names.

    ``first``: names logged before the others. The store keeps a run's metrics in the order they were first
    logged, and the MLflow UI's Compare > Parallel Coordinates Plot takes its default metric axis from that
    order (the first metric the compared runs share), so a stage's headline metric goes first."""
    path = Path(run_dir) / "metrics.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    clean = {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in metrics.items()}
    path.write_text(json.dumps(clean, indent=2, sort_keys=True, default=float))
    if log_to_mlflow:
        import mlflow

        if mlflow.active_run() is not None:
            ordered = {k: metrics[k] for k in first if k in metrics} | dict(metrics)
            log_metrics(
                {k: v for k, v in ordered.items() if isinstance(v, (int, float)) and not isinstance(v, bool)}
            )
            mlflow.log_artifact(str(path))
    return path


def log_figure(fig, name: str) -> None:
    """Log a matplotlib figure as an artifact of the active run and close it."""
    import matplotlib.pyplot as plt
    import mlflow

    if mlflow.active_run() is not None:
        mlflow.log_figure(fig, name)
    plt.close(fig)
