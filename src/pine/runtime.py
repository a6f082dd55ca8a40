"""What every entry point needs: the stage table, the one wrapper around a stage's ``run(cfg, out) -> metrics``,
its run dir, thread settings.

Every stage is a library function ``run(cfg, out) -> metrics`` and is called through :func:`run_stage` (from
``pipelines/<config>.py``, which ``pine <stage>`` runs): it checks the composed config against its schema, sets
the thread count, calls the stage in its run dir, and turns a known input error (a bad file, column or row; a
config key or value) into one line on stderr and exit code 2, with no traceback. The stage itself opens its
MLflow run (:func:`pine.tracking.stage_run`, named after what it works on); the wrapper closes any run left open.
"""

from __future__ import annotations

import importlib
import logging
import os
import sys
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

log = logging.getLogger("pine")


@dataclass(frozen=True)
class Stage:
    """One stage: its CLI ``name`` (and old ``aliases``), its ``config`` (conf/<config>.yaml, the entry point
    pipelines/<config>.py and the run dir outputs/<config>/), the library's ``run`` as ``module:function``."""

    name: str
    config: str
    run: str
    help: str
    aliases: tuple[str, ...] = ()
    tracking: str | None = None  # the name its MLflow runs carry (pine.tracking.stage_run), if not ``config``

    @property
    def tracking_name(self) -> str:
        """The stage name of its MLflow runs: experiment ``pine-<tracking_name>`` unless tracking.experiment."""
        return self.tracking or self.config

    def load(self) -> Callable:
        module, func = self.run.split(":")
        return getattr(importlib.import_module(module), func)


# `simulate` and `simulation` were easy to mix up: the one-maneuver stage is simulate-maneuver and the paper's
# study simulation-study; the old names stay aliases for one release (pine --help says so).
STAGES: tuple[Stage, ...] = (
    Stage(
        "simulate-maneuver",
        "simulate",
        "pine.stages.simulate:run",
        "one MMG maneuver: dataset with exact forces, zigzag figures, Fig. 3",
        aliases=("simulate",),
    ),
    Stage(
        "ekf",
        "ekf",
        "pine.stages.ekf:run",
        "EKF (+ RTS smoother) force estimates, pseudo-labels X_ekf, Y_ekf, N_ekf",
    ),
    Stage(
        "ekf-tune",
        "ekf_tune",
        "pine.stages.ekf_tune:run",
        "Optuna tuning of the EKF noise (innovation likelihood)",
        tracking="ekf-tune",
    ),
    Stage(
        "simulation-study",
        "simulation",
        "pine.stages.simulation:run",
        "paper sec. 3: simulate, EKF, train PINE(L_p) and PINE(L_p+L_d), Table 3",
        aliases=("simulation",),
    ),
    Stage(
        "search",
        "search",
        "pine.search:run_search",
        "Optuna architecture search (paper grid, voyage grid, TPE)",
    ),
    Stage("voyage", "voyage", "pine.stages.voyage:run_voyage", "paper sec. 4: voyage log in, forces out"),
    Stage(
        "simulate-voyage",
        "simulate_voyage",
        "pine.stages.simulate_voyage:run",
        "synthetic 66 h voyage log with true forces",
    ),
    Stage(
        "export",
        "export",
        "pine.stages.export:run",
        "register a trained model in the MLflow registry, write ONNX",
    ),
    Stage(
        "estimate", "estimate", "pine.stages.estimate:run", "real-time force estimates from an NMEA stream"
    ),
    Stage(
        "finetune",
        "finetune",
        "pine.stages.finetune:run",
        "fine-tune a registered model on another ship's data",
    ),
    Stage(
        "lag-study",
        "lag_study",
        "pine.stages.lag_study:run",
        "real-time PINE vs the fixed-lag smoother at each lag: R^2, NRMSE, 95 % coverage",
    ),
    Stage(
        "identify",
        "identify",
        "pine.stages.identify:run",
        "MMG coefficients from force labels (prior, bootstrap), validation maneuvers predicted",
    ),
)


def stage_named(name: str) -> Stage | None:
    """The stage a CLI name, an alias or a config name refers to."""
    for s in STAGES:
        if name in (s.name, s.config, *s.aliases):
            return s
    return None


def input_errors() -> tuple[type[BaseException], ...]:
    """The errors that mean "your input or config is wrong" (one line, exit 2) rather than a bug (traceback)."""
    from hydra.errors import HydraException
    from omegaconf.errors import OmegaConfBaseException

    from pine.config import ConfigError
    from pine.deploy.registry import ExportError
    from pine.ekf.model import EKFConfigError
    from pine.errors import InputError
    from pine.model.features import FeatureError
    from pine.ship import ShipConfigError

    return (
        InputError,
        ConfigError,
        ShipConfigError,
        EKFConfigError,
        FeatureError,
        ExportError,
        FileNotFoundError,
        OmegaConfBaseException,
        HydraException,
    )


def run_stage(stage: Stage, cfg, out: Path | None = None) -> dict:
    """The one wrapper of every stage: schema check, threads, ``stage.run(cfg, out)``; a known input error
    becomes one line on stderr and SystemExit(2). ``out`` defaults to the Hydra run dir."""
    from pine import config, tracking

    status = "FAILED"
    try:
        config.check(cfg)
        setup_threads()
        metrics = stage.load()(cfg, Path(out) if out is not None else run_dir())
        status = "FINISHED"
        return metrics
    except input_errors() as exc:
        print(f"pine {stage.name}: {config.one_line(exc)}", file=sys.stderr)
        raise SystemExit(2) from None
    finally:
        tracking.close_runs(status)


def run_dir() -> Path:
    """The Hydra run (or multirun job) directory; the cwd outside Hydra."""
    try:
        from hydra.core.hydra_config import HydraConfig

        return Path(HydraConfig.get().runtime.output_dir)
    except Exception:
        return Path.cwd()


def setup_threads(n: int | None = None) -> None:
    """Small networks are fastest on one thread (two threads were 12x slower on a 2-core machine)."""
    import torch

    n = int(os.environ.get("PINE_NUM_THREADS", n or 1))
    if torch.get_num_threads() != n:
        torch.set_num_threads(n)


def plain(node) -> dict:
    """A config node (DictConfig, resolved; or a typed config: a dataclass instance) or any mapping as a plain
    dict; None gives {}."""
    import dataclasses

    from omegaconf import DictConfig, OmegaConf

    if isinstance(node, DictConfig):
        return OmegaConf.to_container(node, resolve=True)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return OmegaConf.to_container(OmegaConf.structured(node), resolve=True)
    return dict(node or {})
