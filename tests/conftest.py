"""Shared fixtures: tests compose the real Hydra config and shrink it; MLflow goes to tmp_path."""

from __future__ import annotations

import contextlib
import os
import shutil
from functools import partial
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


EXPORTED_SWEEP = "loss.lambda_d=0,1"
EXPORTED_JOBS = {"loss.lambda_d=0", "loss.lambda_d=1"}


def _build_exported_run(template: Path, root: Path) -> None:
    """``pine simulation-study -m loss.lambda_d=0,1`` (the paper's configuration, tiny, ideal sensors, 0.5 s,
    figures on) as a subprocess into a copy of the template store, then ``pine export`` of its newest
    PINE(L_p+L_d) as pine-kass@champion (ONNX and the pyfunc check on)."""
    import sqlite3
    import subprocess
    import sys

    from pine.stages import export
    from pine.stages.report import reported

    uri = fresh_mlflow(template, root)
    common = [f"tracking.uri={uri}", f"tracking.artifact_root={root / 'mlruns' / 'artifacts'}"]
    res = subprocess.run(
        [sys.executable, "-m", "pine.cli", "simulation-study", "-m", EXPORTED_SWEEP, "experiment=paper_sim"]
        + tiny_study(train_s=100, test_s=60, epochs=30, val_every=10, **{"simulator.dt": 0.5})
        + [f"hydra.sweep.dir={root / 'sweep'}", *common],
        capture_output=True,
        text=True,
        cwd=ROOT,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr[-3000:]
    reported(export.run)(compose_config("export", ["source.stage=simulation", *common]), root / "export")
    with contextlib.closing(sqlite3.connect(uri[len("sqlite:///") :])) as db:  # everything in the main file
        db.execute("PRAGMA wal_checkpoint(TRUNCATE)")


@pytest.fixture(scope="session")
def exported_run(tmp_path_factory, mlflow_template) -> dict:
    """One small trained and exported run for the deploy, serve and browser tests, built once per session for
    every xdist worker: a 2-job sweep of the simulation study (paper_sim, 100 s / 60 s zigzags at 0.5 s, 30
    epochs, figures) and ``pine export`` of its newest PINE(L_p+L_d) as models:/pine-kass@champion. Keys: ``db``
    (the store, read-only: tests write to a copy, ``copy_store``), ``artifacts``, ``sweep``, ``export`` (the
    export's run dir), ``info`` (its export.json), ``job`` (the run dir of the exported model), ``model_dir``."""
    import json

    root = build_once(tmp_path_factory, "exported_run", partial(_build_exported_run, mlflow_template))
    info = json.loads((root / "export" / "export.json").read_text())
    job = Path(info["provenance"]["run_dir"])
    return {
        "db": root / "mlruns" / "mlflow.db",
        "artifacts": root / "mlruns" / "artifacts",
        "sweep": root / "sweep",
        "export": root / "export",
        "info": info,
        "job": job,
        "model_dir": job / "models" / "pine_lp_ld",
    }


def copy_store(run: dict, directory: Path) -> str:
    """A writable copy of ``exported_run``'s store at ``directory``/mlruns/mlflow.db (its artifacts stay where
    they are, read through their absolute locations): its ``tracking.uri``."""
    return fresh_mlflow(run["db"], directory)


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
