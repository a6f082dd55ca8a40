"""Shared fixtures: tests compose the real Hydra config and shrink it; MLflow goes to tmp_path."""

from __future__ import annotations

import os
import shutil
from pathlib import Path

import pytest

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
os.environ.setdefault("OMP_NUM_THREADS", "1")

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"
SHARED_VOYAGE = ROOT.parent / "shared" / "data" / "voyage"


def _one_thread():
    try:
        import torch

        torch.set_num_threads(1)
    except ImportError:  # pragma: no cover
        pass


_one_thread()


def compose_config(config_name: str, overrides: list[str] | None = None):
    """The real conf/ tree composed with ``overrides`` against its schemas and checked as the stage wrapper
    checks it (usable from module-scoped fixtures too)."""
    from hydra.core.global_hydra import GlobalHydra

    import pine.config

    GlobalHydra.instance().clear()
    try:
        cfg = pine.config.compose(config_name, list(overrides or []), CONF_DIR)
    finally:
        GlobalHydra.instance().clear()
    pine.config.check(cfg)
    return cfg


def tiny_study(train_s=150, test_s=150, epochs=40, val_every=20, **keys) -> list[str]:
    """Overrides that shrink ``pine simulation-study`` to seconds: short training and test zigzags, a few
    full-batch epochs, plus ``keys`` (e.g. ``figures="false"``, ``**{"simulator.dt": 0.5}``)."""
    return [
        f"train_maneuver.duration={train_s}",
        f"test_maneuver.duration={test_s}",
        f"trainer.epochs={epochs}",
        f"trainer.val_every={val_every}",
    ] + [f"{k}={v}" for k, v in keys.items()]


def group_option(group: str, option: str):
    """One option of a config group composed with its schema (``pine.config.load_option``)."""
    from hydra.core.global_hydra import GlobalHydra

    from pine.config import load_option

    GlobalHydra.instance().clear()
    return load_option(group, option, CONF_DIR)


@pytest.fixture
def compose():
    """compose(config_name, overrides) -> DictConfig of the real conf/ tree."""
    return compose_config


@pytest.fixture
def mlflow_uri(mlflow_template, tmp_path) -> str:
    """A fresh SQLite MLflow store in tmp_path/mlruns (a copy of the session's migrated template, not a new
    migration); pass as the override tracking.uri=<this>."""
    return fresh_mlflow(mlflow_template, tmp_path)


@pytest.fixture
def tracking_overrides(mlflow_uri) -> list[str]:
    return [f"tracking.uri={mlflow_uri}"]


@pytest.fixture(scope="session")
def shared_voyage() -> Path:
    """The real voyage logs in ../shared/data/voyage (read-only); skip with a reason when absent."""
    if not SHARED_VOYAGE.is_dir():
        pytest.skip(f"real voyage logs not found at {SHARED_VOYAGE} (the ../shared folder is absent)")
    return SHARED_VOYAGE


@pytest.fixture(scope="session")
def kass():
    from hydra.utils import instantiate

    return instantiate(group_option("ship", "kass"))


@pytest.fixture(scope="session")
def kvlcc2():
    from hydra.utils import instantiate

    return instantiate(group_option("ship", "kvlcc2"))


def shared_tmp(tmp_path_factory) -> Path:
    """A folder every pytest-xdist worker of this session sees (the workers' common base temp; the base temp
    itself without xdist)."""
    base = tmp_path_factory.getbasetemp()
    return base.parent if os.environ.get("PYTEST_XDIST_WORKER") else base


def build_once(tmp_path_factory, name: str, build) -> Path:
    """``build(folder)`` run once per session for all xdist workers (a file lock; the first worker builds, the
    others wait and reuse it): the folder. A build that raised is retried by the next caller."""
    from filelock import FileLock

    root = shared_tmp(tmp_path_factory) / name
    with FileLock(f"{root}.lock"):
        if not (root / ".built").exists():
            shutil.rmtree(root, ignore_errors=True)
            root.mkdir(parents=True)
            build(root)
            (root / ".built").touch()
    return root


def _migrated_store(folder: Path) -> None:
    import mlflow

    mlflow.MlflowClient(tracking_uri=f"sqlite:///{folder / 'mlflow.db'}").search_experiments()


@pytest.fixture(scope="session")
def mlflow_template(tmp_path_factory) -> Path:
    """An empty MLflow SQLite store with its tables, migrated once per session for every test and every xdist
    worker (MLflow's migrations take ~5 s per new file): copy it with ``fresh_mlflow``."""
    return build_once(tmp_path_factory, "mlflow_template", _migrated_store) / "mlflow.db"


def fresh_mlflow(template: Path, directory: Path) -> str:
    """A new MLflow store in ``directory``/mlruns (a copy of the template); its ``tracking.uri``."""
    dest = directory / "mlruns" / "mlflow.db"
    dest.parent.mkdir(parents=True, exist_ok=True)
    shutil.copyfile(template, dest)
    return f"sqlite:///{dest}"


def fit_small_pine(overrides: list[str], epochs: int, val_every: int):
    """A real PINE(L_p) of ``pine simulation-study``'s config with ``overrides``, fitted for ``epochs`` on the
    training maneuver (75/25 chronological split), no MLflow: (model, table, composed config)."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.data import chronological_split
    from pine.model import fit_pine
    from pine.simulator import simulate_dataset

    cfg = compose_config("simulation", overrides)
    ship = instantiate(cfg.ship)
    table, _, _, _ = simulate_dataset(
        ship, instantiate(cfg.train_maneuver), instantiate(cfg.sensors), OmegaConf.to_container(cfg.simulator)
    )
    train, val = chronological_split(table, 0.75)
    fit = fit_pine(
        train,
        val,
        ship,
        cfg.model,
        {"lambda_d": 0.0, "lambda_p": 1.0},
        {"epochs": epochs, "val_every": val_every},
        cfg.physics,
        log_to_mlflow=False,
    )
    return fit.model, table, cfg


@pytest.fixture(scope="session")
def stream_model(tmp_path_factory):
    """A real 1 Hz PINE with a one-sample history window (``experiment=sim_recommended``: nondim inputs,
    body-frame accelerations, linear), fitted briefly on a KASS-proxy 10/10 zigzag sampled at 1 s, saved with
    the deploy.json an export writes (frame origin first, dt 1 s): the model of the stream, fuzz and soak tests.
    Its history window makes the warm-up and time rules matter."""
    import json

    from pine.deploy.frame import FrameSpec

    model, table, _ = fit_small_pine(
        ["experiment=sim_recommended", "train_maneuver.duration=600", "simulator.dt=1.0"], 200, 100
    )
    d = tmp_path_factory.mktemp("stream_model") / "pine_model"
    model.save(d)
    deploy = {"frame": FrameSpec(origin="first").to_dict(), "dt": 1.0, "ship": model.ship}
    (d / "deploy.json").write_text(json.dumps(deploy))
    return {"model": model, "dir": d, "deploy": deploy, "table": table}
