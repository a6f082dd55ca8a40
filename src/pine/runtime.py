"""The one wrapper around a stage's ``run(cfg, out)``: schema check, threads, run dir, and the
refusal of a known input error as one line.

Every stage is a library function ``run(cfg, out)`` (its record: :data:`pine.config.stages.STAGES`) that
computes and returns a :class:`pine.stages.report.StageResult`, which :func:`pine.stages.report.report`
writes, logs and prints (``pine search``, below the stages, returns its metrics itself). It is called through
:func:`run_stage` (from ``pipelines/<config>.py``, which ``pine <stage>`` runs): it checks the composed config against its schema, sets the thread count, calls the stage in its run dir, and turns
a known input error (any :class:`pine.errors.UserError`: a bad file, column or row; a config key or value) into
one line on stderr and exit code 2, with no traceback. The reporter (or a stage whose computing needs it)
opens the MLflow run (:func:`pine.tracking.stage_run`, named after what the stage works on); the wrapper closes
any run left open.
"""

from __future__ import annotations

import sys
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from hydra.errors import HydraException
from omegaconf.errors import OmegaConfBaseException

from pine import config
from pine.config.stages import Stage
from pine.errors import UserError
from pine.machine import setup_threads
from pine.stages.report import StageResult, report
from pine.tracking.runs import close_runs

# "your input or config is wrong" (one line, exit 2) rather than a bug (traceback)
INPUT_ERRORS: tuple[type[BaseException], ...] = (
    UserError,
    FileNotFoundError,
    OmegaConfBaseException,
    HydraException,
)


def run_stage(stage: Stage, cfg, out: Path | None = None) -> dict:
    """The one wrapper of every stage: schema check, threads, ``stage.run(cfg, out)``; a known input error
    becomes one line on stderr and SystemExit(2). ``out`` defaults to the Hydra run dir."""
    status = "FAILED"
    try:
        config.check(cfg)
        setup_threads()
        out = Path(out) if out is not None else run_dir()
        metrics = stage.load()(cfg, out)
        if isinstance(metrics, StageResult):  # computed: now written, logged and printed by the one reporter
            metrics = report(metrics, cfg, out)
        status = "FINISHED"
        return metrics
    except INPUT_ERRORS as exc:
        print(f"pine {stage.name}: {config.one_line(exc)}", file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        close_runs(status)


def run_dir() -> Path:
    """The Hydra run (or multirun job) directory; the cwd outside Hydra."""
    try:
        return Path(HydraConfig.get().runtime.output_dir)
    except ValueError:  # no Hydra app is running
        return Path.cwd()
