"""Export a trained PINE model to the MLflow model registry (pyfunc, models from code) and to ONNX.

Where a trained model comes from (``source`` in conf/export.yaml):

- ``path``: a saved model directory (``model.json`` + ``weights.pt``, e.g. ``<run dir>/models/pine_lp_ld``);
- ``run_id``: an MLflow run; the model directory is found among its artifacts (``pine_model/`` of the
  training run, or ``<sub run>/pine_model``), choosing ``model_key`` (``pine_lp_ld``) when a parent run holds
  several through nested runs;
- otherwise the latest FINISHED run tagged ``pine.stage=<stage>`` (``simulation``, ``voyage``, ``finetune``).
"""

from __future__ import annotations

import json
import logging
import shutil
import tempfile
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pine.config import typed
from pine.config.deploy import FrameConfig, ModelSource
from pine.config.voyage import HeadingRate
from pine.deploy.frame import FrameSpec
from pine.deploy.pyfunc import ARTIFACT, load_deployed, signature_and_example
from pine.errors import UserError
from pine.tracking.params import canonical, flatten
from pine.tracking.store import configure

log = logging.getLogger("pine.deploy")

ENTRY = Path(__file__).with_name("pyfunc_entry.py")
MODEL_FILES = ("model.json", "weights.pt")


class ExportError(UserError):
    """The model to export cannot be found or read; the message says where it looked."""


def _client():
    import mlflow

    return mlflow.MlflowClient()


def latest_stage_run(stage: str, experiment: str | None = None):
    """The newest FINISHED top-level-or-nested run tagged ``pine.stage=<stage>`` holding a PINE model."""
    import mlflow

    client = _client()
    names = [experiment] if experiment else None
    exps = [e for e in client.search_experiments() if names is None or e.name in names]
    if not exps:
        raise ExportError(
            f"no MLflow experiment {'named ' + experiment if experiment else ''} in {mlflow.get_tracking_uri()}"
        )
    flt = f"tags.`pine.stage` = '{stage}' and attributes.status = 'FINISHED'"
    runs = client.search_runs(
        [e.experiment_id for e in exps],
        filter_string=flt,
        order_by=["attributes.start_time DESC"],
        max_results=50,
    )
    for run in runs:
        if run.data.tags.get("pine.role") in ("ekf", "sweep", "case"):
            continue
        if run.data.tags.get("mlflow.parentRunId") and run.data.tags.get("pine.role") == "training":
            continue  # prefer the stage's top run; its nested training runs are searched from there
        return run
    raise ExportError(
        f"no FINISHED run with tag pine.stage={stage!r} in {mlflow.get_tracking_uri()} (run `pine {stage}` first, or give source.run_id / source.path)"
    )


def _model_dirs(run_id: str, path: str = "", depth: int = 3) -> list[str]:
    """Artifact paths under ``path`` of ``run_id`` that hold model.json + weights.pt."""
    client = _client()
    items = client.list_artifacts(run_id, path or None)
    names = {Path(i.path).name for i in items if not i.is_dir}
    found = [path] if all(f in names for f in MODEL_FILES) else []
    if depth > 0:
        for i in items:
            if i.is_dir:
                found += _model_dirs(run_id, i.path, depth - 1)
    return found


def locate_model(run, model_key: str = "pine_lp_ld") -> tuple[str, str]:
    """(run_id, artifact path) of the PINE model logged by ``run`` or by its nested run named/tagged ``model_key``."""
    client = _client()
    run_id = run.info.run_id
    here = _model_dirs(run_id)
    if len(here) == 1:
        return run_id, here[0]
    if len(here) > 1:
        pick = [p for p in here if model_key in p]
        if pick:
            return run_id, pick[0]
        raise ExportError(f"run {run_id} holds several models {here}; set source.model_key")
    children = client.search_runs(
        [run.info.experiment_id], filter_string=f"tags.`mlflow.parentRunId` = '{run_id}'", max_results=200
    )
    ranked = sorted(
        children,
        key=lambda c: (
            c.data.tags.get("pine.method") != model_key and c.info.run_name != model_key,
            -c.info.start_time,
        ),
    )
    for child in ranked:
        paths = _model_dirs(child.info.run_id)
        if paths and (
            child.data.tags.get("pine.method") == model_key
            or child.info.run_name == model_key
            or len(ranked) == 1
        ):
            return child.info.run_id, paths[0]
    raise ExportError(
        f"run {run_id} ({run.info.run_name}) and its nested runs hold no PINE model named {model_key!r} "
        f"(artifacts with {MODEL_FILES}); children: {[c.info.run_name for c in children]}"
    )


def fetch_model(source: Mapping[str, Any] | ModelSource, dest: Path) -> tuple[Path, dict]:
    """Copy the model chosen by ``source`` (path | run_id | stage; pine.config.deploy.ModelSource) into ``dest``.
    Returns (dir, provenance)."""
    import mlflow

    dest = Path(dest)
    source = typed(ModelSource, source)
    if source.path:
        src = Path(str(source.path)).expanduser()
        if not (src / "model.json").exists():
            raise ExportError(f"source.path={src}: not a saved PINE model directory (no model.json)")
        shutil.copytree(src, dest, dirs_exist_ok=True)
        return dest, {"source": "path", "path": str(src.resolve())}
    if source.run_id:
        run = _client().get_run(str(source.run_id))
    else:
        run = latest_stage_run(source.stage, source.experiment)
    run_id, art = locate_model(run, source.model_key)
    local = mlflow.artifacts.download_artifacts(
        run_id=run_id, artifact_path=art or None, dst_path=tempfile.mkdtemp(prefix="pine-export-")
    )
    shutil.copytree(local, dest, dirs_exist_ok=True)
    prov = {
        "source": "mlflow",
        "run_id": run_id,
        "stage_run_id": run.info.run_id,
        "artifact_path": art,
        "stage": run.data.tags.get("pine.stage"),
        "run_dir": run.data.tags.get("pine.run_dir"),
        "model_key": source.model_key,
    }
    return dest, prov


def _hydra_config(model_dir: Path) -> dict:
    """The flattened ``.hydra/config.yaml`` of the run dir above a saved model (``<run>/models/<name>``), or {}."""
    from omegaconf import OmegaConf

    for parent in list(Path(model_dir).resolve().parents)[:3]:
        hydra_cfg = parent / ".hydra" / "config.yaml"
        if hydra_cfg.exists():
            return {
                k: str(v)
                for k, v in flatten(OmegaConf.to_container(OmegaConf.load(hydra_cfg), resolve=False)).items()
            }
    return {}


def _config_artifact(run_id: str) -> dict:
    """The flattened ``config.yaml`` artifact of a stage run (the whole resolved config; the params hold only what
    runs are compared by), or {} for a run logged before it existed."""
    import mlflow
    from omegaconf import OmegaConf

    try:
        text = mlflow.artifacts.load_text(f"runs:/{run_id}/config.yaml")
    except Exception:  # an older run without the artifact: its params are the whole config
        return {}
    return {k: canonical(v) for k, v in flatten(OmegaConf.to_container(OmegaConf.create(text))).items()}


def model_description(name: str, model, prov: Mapping) -> str:
    """The registered model's description: what it estimates, for which ship, from which stage."""
    ship = model.ship.get("label") or model.ship.get("name") or "a ship"
    return (
        f"PINE force estimator for {ship}: surge force X [N], sway force Y [N] and yaw moment N [N m] from the "
        f"ship's states ({', '.join(model.feature_names)}). Trained by `pine {prov.get('stage') or 'simulation'}`; "
        f"exported by `pine export` (pyfunc + ONNX). Use models:/{name}@champion with `pine estimate`."
    )


def source_config(prov: Mapping) -> dict:
    """The flattened config of the run that trained the model: its MLflow params, or for a path the Hydra
    config of the run dir above it."""
    if prov.get("source") == "path":
        return _hydra_config(Path(prov["path"]))
    if prov.get("source") != "mlflow":
        return {}
    client = _client()
    top = client.get_run(prov["stage_run_id"])
    params = dict(top.data.params) | _config_artifact(prov["stage_run_id"])
    params.update(
        {f"tag.{k}": v for k, v in top.data.tags.items() if k.startswith("pine.")}
    )  # pine.crs, pine.r_source of a voyage run
    if prov["run_id"] != prov["stage_run_id"]:
        params.update(client.get_run(prov["run_id"]).data.params)
    return params


def frame_for(model, frame_cfg: Mapping | FrameConfig | None, params: Mapping | None = None) -> dict:
    """The FrameSpec dict of a model: origin ``auto`` = ``first`` for models trained in a local frame (x, y near 0,
    as simulations are), ``absolute`` for UTM-trained ones; ``crs`` from the config or the training run; the
    reference heading = the training mean of psi (streams unwrap onto the training branch). ``frame_cfg``: the
    ``frame`` node or a mapping (pine.config.deploy.FrameConfig; None values come from the training run
    ``params``, its flattened MLflow params)."""
    fc = typed(FrameConfig, frame_cfg)
    names = model.feature_names
    mean = np.asarray(model.norm.in_mean, dtype=float)
    origin = fc.origin or "auto"
    if origin == "auto":
        # UTM eastings lie within 166-834 km; a local frame (simulation) has |y| of a few km at most.
        origin = (
            "first"
            if ("y" in names and abs(mean[names.index("y")]) < 1e5) or "y" not in names
            else "absolute"
        )
    params = params or {}
    real = lambda v: v not in (None, "None", "null", "")  # noqa: E731
    crs = fc.crs or next((params[k] for k in ("tag.pine.crs", "voyage.crs") if real(params.get(k))), None)
    psi0 = fc.psi0_deg
    if psi0 is None and "psi" in names:
        psi0 = float(np.degrees(mean[names.index("psi")]))
    heading = fc.heading or (
        params["voyage.heading"] if real(params.get("voyage.heading")) else FrameSpec.heading
    )
    rot = fc.rot or ("heading" if params.get("tag.pine.r_source") == "heading" else FrameSpec.rot)
    window, order, at = (
        FrameSpec.rate_window,
        FrameSpec.rate_order,
        FrameSpec.rate_at,
    )  # a backward difference
    if (
        params.get("voyage.heading_rate.method") == "savgol"
    ):  # the voyage stage's smoothing, centred as in training
        rate = HeadingRate()  # the voyage stage's defaults, for a run that did not record them
        window, order, at = (
            int(float(params.get("voyage.heading_rate.window", rate.window))),
            int(float(params.get("voyage.heading_rate.order", rate.order))),
            "center",
        )
    rate = (int(fc.rate_window or window), int(fc.rate_order or order), fc.rate_at or at)
    return FrameSpec(origin, crs, psi0, heading, rot, *rate).to_dict()  # FrameSpec's field order


def example_states(model, n: int = 5) -> pd.DataFrame:
    """A small states table for the input example: the training means (plus t) - valid input for any model."""
    names = model.feature_names
    mean = np.asarray(model.norm.in_mean, dtype=float)
    row = {c: float(mean[names.index(c)]) if c in names else 0.0 for c in ("u", "v", "r", "x", "y", "psi")}
    if row["u"] == 0.0:
        row["u"] = 5.0
    tab = pd.DataFrame([row] * n)
    tab["t"] = np.arange(n, dtype=float)
    return tab


def pip_requirements() -> list[str]:
    """What the pyfunc imports at load time (given explicitly: MLflow then does not spend seconds inferring)."""
    import importlib.metadata as md

    out = []
    for dist in ("pine", "mlflow", "torch", "numpy", "pandas", "pyproj", "onnxruntime"):
        try:
            out.append(f"{dist}=={md.version(dist).split('+')[0]}")
        except md.PackageNotFoundError:
            out.append(dist)
    return out


def register_model(
    model_dir: Path,
    name: str,
    alias: str | None = "champion",
    deploy: Mapping | None = None,
    config_text: str | None = None,
    onnx_path: Path | None = None,
    tags: Mapping[str, str] | None = None,
    example: pd.DataFrame | None = None,
    training_run_id: str | None = None,
    description: str | None = None,
    model_name: str = "model",
) -> dict:
    """Log ``model_dir`` as a pyfunc in the active MLflow run, register it as ``name`` and set ``alias``.

    ``model_name`` names the logged model (the method, e.g. pine_lp_ld). The version's source run is ``training_run_id`` (the run that trained the model: the UI links the two both
    ways) when given, else the active run; ``description`` goes on the registered model when it has none.

    Returns {"model_uri", "registered_uri", "name", "version", "alias", "alias_uri"}.
    """
    import mlflow

    work = Path(tempfile.mkdtemp(prefix="pine-pyfunc-")) / ARTIFACT
    shutil.copytree(model_dir, work)
    (work / "deploy.json").write_text(json.dumps(dict(deploy or {}), indent=2, default=str))
    if config_text:
        (work / "config.yaml").write_text(config_text)
    model, _ = load_deployed(work)
    signature, input_example = signature_and_example(
        model, example if example is not None else example_states(model)
    )
    artifacts = {ARTIFACT: str(work)}
    if onnx_path is not None:
        artifacts["onnx"] = str(onnx_path)
    info = mlflow.pyfunc.log_model(
        name=model_name,
        python_model=str(ENTRY),
        artifacts=artifacts,
        signature=signature,
        input_example=input_example,
        pip_requirements=pip_requirements(),
        metadata={
            "pine": {
                "ship": model.ship,
                "feature_columns": model.feature_columns,
                "frame": (deploy or {}).get("frame"),
                "dt": (deploy or {}).get("dt"),
            }
        },
        tags=dict(tags or {}),
    )
    client = _client()
    try:
        registered = client.get_registered_model(name)
    except mlflow.exceptions.MlflowException:
        registered = client.create_registered_model(name)
    if description and not registered.description:
        client.update_registered_model(name, description=description)
    run_id = training_run_id or mlflow.active_run().info.run_id
    mv = client.create_model_version(
        name,
        info.model_uri,
        run_id=run_id,
        tags={k: str(v) for k, v in (tags or {}).items()},
        model_id=info.model_id,
        description=f"trained by run {run_id}; exported by run {mlflow.active_run().info.run_id}",
    )
    version = str(mv.version)
    if alias:
        client.set_registered_model_alias(name, alias, version)
    return {
        "model_uri": info.model_uri,
        "registered_uri": f"models:/{name}/{version}",
        "name": name,
        "version": version,
        "alias": alias,
        "alias_uri": f"models:/{name}@{alias}" if alias else None,
    }


def load_registered(uri: str, dst: str | Path | None = None) -> tuple[Any, dict, Path]:
    """(PineModel, deploy dict, local dir) of a registered pyfunc (``models:/<name>@<alias>`` or any model URI),
    read from its artifacts (state dict + JSON; no pickle, no model code executed)."""
    import mlflow

    local = Path(
        mlflow.artifacts.download_artifacts(
            artifact_uri=uri.rstrip("/"), dst_path=str(dst) if dst else tempfile.mkdtemp(prefix="pine-reg-")
        )
    )
    hits = list(local.rglob("model.json"))
    if not hits:
        raise ExportError(
            f"{uri}: no PINE model (artifacts/{ARTIFACT}/model.json) inside; is it a model registered by `pine export`?"
        )
    model, deploy = load_deployed(hits[0].parent)
    return model, deploy, hits[0].parent


def dt_for(model, params: Mapping | None, dt_cfg: float | None = None) -> float | None:
    """The model's sample time [s]: the config, else the training run's (voyage.dt, simulator.dt, data dt); a
    window model's is the one its window and lag are counted in."""
    if getattr(model, "lag_s", None) is not None:
        return float(model.spec.dt)
    if dt_cfg:
        return float(dt_cfg)
    for key in ("voyage.dt", "simulator.dt", "data.dt", "dt"):
        value = (params or {}).get(key)
        try:
            if value not in (None, "None", "null") and float(value) > 0:
                return float(value)
        except (TypeError, ValueError):
            continue
    return model.info.get("dt")


def load_model(spec: str, cfg_tracking=None):
    """(PineModel, deploy dict, onnx path or None) from a models:/ URI, runs:/ URI or a model directory (a plain
    saved model gets the export's frame and dt from its run dir config): the model of ``pine estimate`` and the
    base model of ``pine finetune``."""
    path = Path(str(spec)).expanduser()
    if path.is_dir():
        hits = [path / "model.json"] if (path / "model.json").exists() else sorted(path.rglob("model.json"))
        if not hits:
            raise FileNotFoundError(
                f"model_uri={path}: no model.json inside (a saved PINE model or a `pine export` run dir)"
            )
        model, deploy = load_deployed(hits[0].parent)
        if (
            "frame" not in deploy
        ):  # a plain saved model (not exported): the export's defaults, from its run dir config
            params = _hydra_config(hits[0].parent)
            deploy = {
                **deploy,
                "frame": frame_for(model, {}, params),
                "dt": dt_for(model, params),
            }
        onnx = sorted(path.rglob("model.onnx")) or sorted(hits[0].parent.parent.glob("model.onnx"))
        return model, deploy, onnx[0] if onnx else None
    configure(cfg_tracking, "pine-estimate")
    model, deploy, local = load_registered(str(spec))
    onnx = list(local.parents[1].rglob("model.onnx")) if len(local.parents) > 1 else []
    return model, deploy, onnx[0] if onnx else None
