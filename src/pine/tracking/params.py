"""A config as MLflow params: flattened, canonical values, a hash, and logged on the active run."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from typing import Any


def flatten(node: Any, prefix: str = "") -> dict[str, Any]:
    """Flatten nested dicts/lists (e.g. a resolved Hydra config) to ``a.b.c`` keys."""
    out: dict[str, Any] = {}
    if isinstance(node, Mapping):
        for k, v in node.items():
            out.update(flatten(v, f"{prefix}{k}."))
    elif (
        isinstance(node, (list, tuple)) and node and any(isinstance(v, (Mapping, list, tuple)) for v in node)
    ):
        for i, v in enumerate(node):
            out.update(flatten(v, f"{prefix}{i}."))
    else:
        out[prefix[:-1]] = node
    return out


# Hydra's instantiation keys: how an object is built, not what a user compares
INTERNAL_KEYS = frozenset({"_target_", "_convert_", "_partial_", "_recursive_", "_args_"})
# nodes that are not compared as params: where runs are stored, and the compare cases (their own runs)
UNLOGGED = ("tracking", "compare", "hydra")


def canonical(value: Any) -> str:
    """The one string form of a param value, so a search for it finds every run that has it: integral numbers
    without a decimal point (1, 1.0 and 1e0 are all "1"), other floats as Python's shortest repr ("0.1"),
    booleans and None as YAML writes them ("true", "null"), lists as [a, b]."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if math.isfinite(value) and value == int(value) and abs(value) < 1e15:
            return str(int(value))
        return repr(value)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(canonical(v) for v in value) + "]"
    return str(value)


def params_of(node: Any, prefix: str = "") -> dict[str, str]:
    """A config node (plain mapping) as MLflow params: flattened ``prefix.a.b`` keys, canonical values (cut to
    MLflow's 6000 characters); Hydra's instantiation keys and unset (None) values left out."""
    return {
        k: canonical(v)[:6000]
        for k, v in flatten(node, prefix).items()
        if k.rsplit(".", 1)[-1] not in INTERNAL_KEYS and v is not None
    }


def config_hash(node: Any) -> str:
    """A short stable hash of a config node (the ship's coefficients: runs on the same ship share it)."""
    import hashlib

    return hashlib.sha256(json.dumps(node, sort_keys=True, default=str).encode()).hexdigest()[:12]


def config_params(cfg) -> dict[str, str]:
    """The params a user compares across runs of a stage: the resolved config flattened (:func:`params_of`), the
    ship by ``ship.name`` and ``ship.hash`` (its 40-odd coefficients live in the config artifact), without the
    tracking and compare nodes; ``compare`` as the names of its cases."""
    from omegaconf import OmegaConf

    container = (
        OmegaConf.to_container(cfg, resolve=True)
        if not isinstance(cfg, Mapping) or hasattr(cfg, "_metadata")
        else dict(cfg)
    )
    out = params_of({k: v for k, v in container.items() if k not in UNLOGGED and k != "ship"})
    ship = container.get("ship")
    if isinstance(ship, Mapping):
        out["ship.name"] = canonical(ship.get("name"))
        out["ship.hash"] = config_hash(ship)
    if container.get("compare"):
        out["compare"] = ", ".join(container["compare"])
    return out


def log_config(cfg, limit: bool = True) -> None:
    """The config on the active run: :func:`config_params` as params and the whole resolved config as the
    artifact ``config.yaml`` (the values the params leave out, the ship's coefficients among them)."""
    import mlflow
    from omegaconf import OmegaConf

    mlflow.log_params(config_params(cfg))
    if hasattr(cfg, "_metadata"):
        mlflow.log_text(OmegaConf.to_yaml(cfg, resolve=True), "config.yaml")
