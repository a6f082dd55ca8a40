"""``pine export``: a trained PINE model -> MLflow registry (pyfunc + alias) and an ONNX file.

Steps: find the model (conf ``source``: a run dir path, a run id, or the latest run of a stage), write the
ONNX graph and check onnxruntime against torch, log the pyfunc (models from code, state dict + JSON
artifacts, signature accepting both input schemas, input example, explicit pip requirements), register it
under ``name`` and point ``alias`` at the new version, then load it back through
``mlflow.pyfunc.load_model("models:/<name>@<alias>")`` and compare its answer with the model's own.
"""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import numpy as np
import yaml
from omegaconf import DictConfig

from pine import tracking
from pine.deploy import registry
from pine.deploy.onnx_export import OnnxForces, export_onnx
from pine.model import PineModel
from pine.model.window import is_window
from pine.schema import FORCES
from pine.stages.report import StageResult

log = logging.getLogger("pine.export")


def unflatten(params: dict) -> dict:
    """``a.b.c: v`` MLflow params back to a nested mapping (for config.yaml)."""
    out: dict = {}
    for key, value in sorted(params.items()):
        node = out
        parts = key.split(".")
        for p in parts[:-1]:
            nxt = node.setdefault(p, {})
            if not isinstance(nxt, dict):
                nxt = node[p] = {"_value": nxt}
            node = nxt
        node[parts[-1]] = value
    return out


def onnx_check(model, onnx_path: Path, tables) -> dict:
    """onnxruntime vs torch on the given states tables: max error relative to each force's largest magnitude."""
    import torch

    session = OnnxForces(onnx_path)
    feats = np.concatenate([model.features(t) for t in tables])
    feats = feats[np.isfinite(feats).all(axis=1)]  # a window model's last rows wait for their lag
    with torch.no_grad():
        ref = model.export_module()(torch.from_numpy(feats)).double().numpy()
    got = session(feats).astype(np.float64)
    scale = np.maximum(np.abs(ref).max(0), np.finfo(np.float32).tiny)
    rel = np.abs(got - ref).max(0) / scale
    return {
        "onnx/max_rel_err": float(rel.max()),
        **{f"onnx/{f}/max_rel_err": float(rel[i]) for i, f in enumerate(FORCES)},
        "onnx/n_checked": int(len(feats)),
    }


def probe_states(model, n: int = 2000, seed: int = 0):
    """States spread over +-3 training std around the training mean (the ONNX check's input); for a window
    model (real-time PINE) a turning trajectory at its sample time, which its in-model EKF can follow."""
    import pandas as pd

    rng = np.random.default_rng(seed)
    if getattr(model, "lag_s", None) is not None:
        return probe_trajectory(model.spec.dt, n, rng)
    names, mean, std = model.feature_names, np.asarray(model.norm.in_mean), np.asarray(model.norm.in_std)
    cols = {}
    for c in ("u", "v", "r", "x", "y", "psi"):
        if c in names:
            i = names.index(c)
            cols[c] = mean[i] + std[i] * rng.uniform(-3, 3, n)
        else:
            cols[c] = rng.uniform(-1, 1, n) + (6.0 if c == "u" else 0.0)
    cols["psi"] = np.sort(
        cols["psi"]
    )  # an unwrapped heading: no jump > pi between rows (the pyfunc refuses one)
    tab = pd.DataFrame(cols)
    tab["t"] = np.arange(n, dtype=float)
    return tab


def probe_trajectory(dt: float, n: int, rng):
    """A ship turning to and fro at about 7 m/s, sampled every ``dt`` s, with realistic sensor noise."""
    import pandas as pd

    t = np.arange(n) * dt
    period = 120.0
    r = 0.01 * np.sin(2 * np.pi * t / period)
    v = -0.6 * np.sin(2 * np.pi * t / period + 0.3)
    u = 7.0 - 0.5 * (1 - np.cos(4 * np.pi * t / period))
    psi = np.cumsum(r) * dt
    x = np.cumsum(u * np.cos(psi) - v * np.sin(psi)) * dt
    y = np.cumsum(u * np.sin(psi) + v * np.cos(psi)) * dt
    noise = {"u": 0.05, "v": 0.05, "r": 8.7e-4, "x": 1.5, "y": 1.5, "psi": 3.5e-3}
    cols = {"t": t, "u": u, "v": v, "r": r, "x": x, "y": y, "psi": psi}
    for c, s in noise.items():
        cols[c] = cols[c] + s * rng.standard_normal(n)
    return pd.DataFrame(cols)


def history_window(spec) -> int:
    """Past samples an estimate reads: a pointwise model's history window, a window model's window and lag."""
    return spec.history_samples - 1 if is_window(spec) else spec.history * spec.history_stride


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: the model found, checked as ONNX, registered and loaded back; returns
    the result to report."""
    import mlflow

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    model_dir, prov, params, model, name = _source(cfg, out)
    deploy = _deploy_record(cfg, model, prov, params, prov.get("stage"))
    config_text = yaml.safe_dump(unflatten(params), sort_keys=True) if params else None
    tags = {
        "pine.source": prov.get("source", ""),
        "pine.source_run_id": prov.get("run_id", ""),
        "pine.source_stage": prov.get("stage") or "",
        "pine.ship": model.ship.get("name", ""),
    }
    tags = {k: v for k, v in tags.items() if v}
    with tracking.stage_run(cfg, "export", run_name=f"export-{name}", tags=tags) as run:
        onnx_path, metrics = _onnx(cfg, model, out)
        reg = registry.register_model(
            model_dir,
            name,
            cfg.alias,
            deploy,
            config_text,
            onnx_path,
            tags=tags,
            training_run_id=prov.get("run_id") if prov.get("source") == "mlflow" else None,
            description=registry.model_description(name, model, prov),
            model_name=str(prov.get("model_key") or "model"),
        )
        metrics["registry/version"] = int(reg["version"])
        if cfg.verify:
            metrics.update(_verify(model, reg["alias_uri"] or reg["registered_uri"]))
        metrics["time/total_s"] = time.perf_counter() - t0
    uri = mlflow.get_tracking_uri()
    exported = {
        **reg,
        "onnx": str(onnx_path) if onnx_path else None,
        "frame": deploy["frame"],
        "dt": deploy["dt"],
        "provenance": prov,
        "export_run_id": run.info.run_id,
        "tracking_uri": uri,
    }
    return StageResult(
        "export",
        metrics,
        run_id=run.info.run_id,
        texts={"export.json": json.dumps(exported, indent=2, default=str)},
        artifacts=[(onnx_path, "onnx")] if onnx_path else [],
        set_tags={"pine.run_dir": str(out.resolve()), "pine.registered_model": f"{name}/{reg['version']}"},
        lines=_lines(name, reg, prov, onnx_path, metrics, uri),
        returned={"model_uri": reg["alias_uri"] or reg["registered_uri"]},
    )


def _source(cfg: DictConfig, out: Path):
    """(model dir, provenance, its training config's params, the model, the registered name): the model found
    in the tracking store (or a run dir) before the export run opens."""
    tracking.configure(cfg.tracking, cfg.tracking.experiment or "pine-export")
    model_dir, prov = registry.fetch_model(cfg.source, out / "pine_model")
    params = registry.source_config(prov)
    model = PineModel.load(model_dir)
    stage = prov.get("stage")
    # pine-<ship> for paper sec. 3 models; pine-<ship>-<stage> otherwise, so a voyage model never takes a simulation model's alias
    name = cfg.name or f"pine-{model.ship.get('name') or 'model'}" + (
        f"-{stage}" if stage and stage != "simulation" else ""
    )
    return model_dir, prov, params, model, name


def _deploy_record(cfg: DictConfig, model, prov: dict, params: dict, stage: str | None) -> dict:
    """What the registered model carries for its deployment: frame, step, provenance, ship, training data."""
    return {
        "frame": registry.frame_for(model, cfg.frame, params),
        "dt": registry.dt_for(model, params, cfg.dt),
        "provenance": prov,
        "ship": model.ship,
        # what the model was trained on, for the stream's check (pine estimate compares ship, dt and frame)
        "trained_on": {
            "stage": stage or params.get("tag.pine.stage"),
            "data": params.get("data.name")
            or params.get("data.path")
            or ("simulated" if "simulator.dt" in params else None),
            "history_window": history_window(model.spec),
        },
        "exported_at": time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()),
    }


def _onnx(cfg: DictConfig, model, out: Path) -> tuple[Path | None, dict]:
    """(the ONNX file or None, its check's metrics): onnxruntime against torch, refused past ``onnx.rtol``."""
    if not cfg.onnx.enabled:
        return None, {}
    onnx_path = export_onnx(model, out / "model.onnx", opset=int(cfg.onnx.opset))
    metrics = onnx_check(model, onnx_path, [probe_states(model)])
    if metrics["onnx/max_rel_err"] > float(cfg.onnx.rtol):
        raise RuntimeError(
            f"ONNX check failed: onnxruntime differs from torch by {metrics['onnx/max_rel_err']:.3g} (relative) > onnx.rtol={cfg.onnx.rtol}"
        )
    return onnx_path, metrics


def _verify(model, uri: str) -> dict:
    """The registered pyfunc loaded back and asked what the model itself answers."""
    import mlflow

    t1 = time.perf_counter()
    loaded = mlflow.pyfunc.load_model(uri)
    metrics = {"time/pyfunc_load_s": time.perf_counter() - t1}
    probe = probe_states(model, 200, seed=1)
    got = loaded.predict(probe)  # rows after the history window's warmup, each with its input row
    want = model.predict(probe)
    rows = got["row"].to_numpy()
    metrics["pyfunc/max_abs_diff"] = float(
        max(np.max(np.abs(got[f].to_numpy() - want[f][rows])) for f in FORCES)
    )
    metrics["pyfunc/rows"] = len(rows)
    return metrics


def _lines(name: str, reg: dict, prov: dict, onnx_path, metrics: dict, uri: str) -> list[str]:
    """What was registered, the ONNX check and how to serve it."""
    import sys

    lines = [
        f"registered {name} version {reg['version']}"
        + (f" as {reg['alias_uri']}" if reg["alias_uri"] else "")
        + f" (from {prov.get('run_id') or prov.get('path')})"
    ]
    if onnx_path:
        lines.append(
            f"ONNX: {onnx_path}  (onnxruntime vs torch: max relative error {metrics['onnx/max_rel_err']:.2e})"
        )
    lines.append(
        f"serve it:  PATH={Path(sys.executable).parent}:$PATH MLFLOW_TRACKING_URI={uri} mlflow models serve -m {reg['alias_uri'] or reg['registered_uri']} --env-manager local -h 127.0.0.1 -p 5001"
    )
    return lines
