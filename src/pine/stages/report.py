"""What a stage hands back (:class:`StageResult`) and the one reporter that writes it (:func:`report`).

A stage computes, then reports: its ``run(cfg, out)`` returns a :class:`StageResult` (the metrics, the tables,
texts and figures it made, the files it wrote, the params and tags, the lines to print, the MLflow run name)
and :func:`report` (called by :func:`pine.runtime.run_stage`) writes ``metrics.json`` and the tables, texts and
figures into the run dir, logs all of it to the stage's MLflow run and prints the summary. A stage whose
computing needs its MLflow run open (nested training runs, a registered model that cites the run) opens it
around the computing (:func:`pine.tracking.stage_run`) and hands back its ``run_id``; the reporter writes into
that run. Otherwise the reporter opens the run, named ``run_name``, with ``tags``.
"""

from __future__ import annotations

import logging
import sys
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from pine import tracking


@dataclass
class StageResult:
    """A stage's products, handed to :func:`report`. Names of tables, texts and figures are file names in the
    run dir (and artifact names at the run's root)."""

    stage: str  # the stage's MLflow name (pine.stage tag, experiment pine-<stage>)
    metrics: dict[str, Any]
    run_name: str | None = None
    tags: Mapping[str, str] = field(default_factory=dict)  # tags the run opens with
    run_id: str | None = None  # the run the stage opened around its computing: the reporter writes into it
    tables: dict[str, Any] = field(
        default_factory=dict
    )  # name -> DataFrame, written as CSV (no index), logged
    local_tables: dict[str, Any] = field(default_factory=dict)  # name -> DataFrame, written as CSV only
    texts: dict[str, str] = field(default_factory=dict)  # name -> text, written as is, logged
    figures: dict[str, Any] = field(default_factory=dict)  # name -> Figure, saved as PNG and logged
    logged_figures: dict[str, Any] = field(default_factory=dict)  # name -> Figure, logged only
    dpi: int = 110
    artifacts: list[tuple[Path, str | None]] = field(default_factory=list)  # (file or dir, artifact dir)
    params: Mapping[str, Any] = field(default_factory=dict)
    set_tags: Mapping[str, str] = field(default_factory=dict)  # tags set once the products are logged
    first: tuple[str, ...] = ()  # headline metrics, logged first (see tracking.write_metrics_json)
    metrics_json: bool = True  # write metrics.json
    tracked: bool = True  # open (or write into) an MLflow run at all
    finish: tuple[str, ...] | None = None  # headline of a sweep job's summary (tracking.finish_job)
    lines: list[str] = field(default_factory=list)  # printed to stdout once the run is closed
    err_lines: list[str] = field(default_factory=list)  # printed to stderr before the run is opened
    notes: list[str] = field(default_factory=list)  # logged at INFO on ``logger`` inside the run
    logger: str = "pine"
    returned: Mapping[str, Any] = field(default_factory=dict)  # what run_stage returns beside the metrics
    error: BaseException | None = None  # raised once the result is reported (a refused stream, say)


def report(result: StageResult, cfg, out: str | Path) -> dict:
    """Write ``result`` into the run dir ``out`` and its MLflow run, print its lines; returns its metrics."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    for line in result.err_lines:
        print(line, file=sys.stderr)
    if not result.tracked:
        write(result, out, tracked=False)
    elif result.run_id is not None:
        import mlflow

        with mlflow.start_run(run_id=result.run_id):
            write(result, out)
    else:
        with tracking.stage_run(cfg, result.stage, run_name=result.run_name, tags=result.tags):
            write(result, out)
    for line in result.lines:
        print(line)
    if result.error is not None:
        raise result.error
    return {**result.metrics, **result.returned}


def write(result: StageResult, out: Path, tracked: bool = True) -> None:
    """The files into ``out``, then the same into the active MLflow run (when ``tracked``): what
    :func:`report` does inside the stage's run, and what a stage's nested run (a compare case) is given.
    Without ``metrics_json`` the metrics are logged on the run only."""
    logged: list[tuple[Path, str | None]] = []
    for name, table in result.local_tables.items():
        table.to_csv(out / name, index=False)
    for name, table in result.tables.items():
        table.to_csv(out / name, index=False)
        logged.append((out / name, None))
    for name, text in result.texts.items():
        (out / name).write_text(text)
        logged.append((out / name, None))
    if result.metrics_json:
        tracking.write_metrics_json(result.metrics, out, log_to_mlflow=tracked, first=result.first)
    elif tracked:
        tracking.log_metrics(result.metrics)
    for name, fig in result.figures.items():
        _save(fig, out / name, result.dpi)
        logged.append((out / name, None))
    for note in result.notes:
        logging.getLogger(result.logger).info("%s", note)
    if not tracked:
        _close(*result.logged_figures.values())
        return
    import mlflow

    for name, fig in result.logged_figures.items():
        tracking.log_figure(fig, name)
    for path, where in [*logged, *result.artifacts]:
        (mlflow.log_artifacts if Path(path).is_dir() else mlflow.log_artifact)(str(path), where)
    if result.params:
        mlflow.log_params(dict(result.params))
    if result.set_tags:
        mlflow.set_tags(dict(result.set_tags))
    if result.finish is not None:
        tracking.finish_job(result.metrics, result.finish)


def _save(fig, path: Path, dpi: int) -> None:
    import matplotlib.pyplot as plt

    fig.savefig(path, dpi=dpi)
    plt.close(fig)


def _close(*figs) -> None:
    import matplotlib.pyplot as plt

    for fig in figs:
        plt.close(fig)


def reported(run: Callable[[Any, Path], StageResult]) -> Callable[[Any, Path], dict]:
    """``run`` that also reports its result: ``reported(stage.run)(cfg, out)`` -> the metrics, as
    :func:`pine.runtime.run_stage` does it without the schema check and the one-line refusal."""

    def run_and_report(cfg, out) -> dict:
        result = run(cfg, out)
        return report(result, cfg, out) if isinstance(result, StageResult) else result

    return run_and_report
