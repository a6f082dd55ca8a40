"""Typed configs: one schema (a dataclass) per config group and per stage, registered with Hydra's ConfigStore.

Each default lives here, once; the YAML files in ``conf/`` hold only what differs from their schema. A group
option begins ``defaults: [schema, _self_]`` (``<kind>_schema`` where the group's options differ in shape: the
maneuver kinds, the data sources), a stage config ``defaults: [<stage>_schema, ...]``. Hydra then checks types
while it composes and refuses keys a schema does not have; :func:`check` also refuses the keys that Hydra's
``+key=value`` adds past a schema, and values left MISSING.

Importing this package registers the schemas (:func:`register`); everything that composes imports it first
(``pipelines``, ``pine.cli``, the tests' compose helper). Library functions that take a config node accept a
plain mapping too and fill it from the same schema with :func:`typed`.
"""

from __future__ import annotations

import dataclasses
import difflib
import re
from pathlib import Path
from typing import Any, TypeVar

from hydra.core.config_store import ConfigStore
from omegaconf import DictConfig, ListConfig, OmegaConf

from pine.config.deploy import FrameConfig, ModelSource
from pine.config.ekf import EKFConfig
from pine.config.identify import IdentifyConfig
from pine.config.model import LossConfig, ModelConfig, PhysicsConfig, TrainerConfig
from pine.config.search import SearchConfig
from pine.config.ship import ShipConfig
from pine.config.simulator import MANEUVER_SCHEMAS, SensorsConfig, SimulatorConfig
from pine.config.stages import STAGE_SCHEMAS, STAGES, Stage, stage_named
from pine.config.tracking import TrackingConfig
from pine.config.voyage import IdentifyData, SimulatedData, SyntheticConfig, VoyageConfig, VoyageLog
from pine.errors import ConfigError
from pine.paths import conf_dir as default_conf_dir

T = TypeVar("T")

# group -> {option name in the ConfigStore: schema}
GROUP_SCHEMAS: dict[str, dict[str, type]] = {
    "ship": {"schema": ShipConfig},
    "simulator": {"schema": SimulatorConfig},
    "maneuver": dict(MANEUVER_SCHEMAS),
    "sensors": {"schema": SensorsConfig},
    "ekf": {"schema": EKFConfig},
    "physics": {"schema": PhysicsConfig},
    "model": {"schema": ModelConfig},
    "loss": {"schema": LossConfig},
    "trainer": {"schema": TrainerConfig},
    "tracking": {"schema": TrackingConfig},
    "search": {"schema": SearchConfig},
    "voyage": {"schema": VoyageConfig},
    "data": {"simulated_schema": SimulatedData, "voyage_log_schema": VoyageLog, "runs_schema": IdentifyData},
    "synthetic": {"schema": SyntheticConfig},
    "identify": {"schema": IdentifyConfig},
}


def register() -> None:
    """Store every schema in Hydra's ConfigStore (idempotent): ``<group>/<name>`` and ``<stage>_schema``."""
    cs = ConfigStore.instance()
    for group, schemas in GROUP_SCHEMAS.items():
        for name, node in schemas.items():
            cs.store(group=group, name=name, node=node)
    for stage, node in STAGE_SCHEMAS.items():
        cs.store(name=f"{stage}_schema", node=node)


def is_schema_option(name: str) -> bool:
    """Whether a group option name is a stored schema rather than a choice (they are hidden from choice lists)."""
    return name == "schema" or name.endswith("_schema")


def typed(schema: type[T], node: Any = None) -> T:
    """``node`` (a mapping, a DictConfig, an instance of ``schema`` or None) as an instance of the dataclass
    ``schema``: every key present, the schema's default where ``node`` lacks it. Unknown keys and values of the
    wrong type raise OmegaConf's errors, which name the key."""
    if isinstance(node, schema):
        return node
    base = OmegaConf.structured(schema)
    if node is not None:
        base = OmegaConf.merge(base, node)
    return OmegaConf.to_object(base)


def plain(node: Any) -> dict:
    """A config node (DictConfig, resolved; or a typed config: a dataclass instance) or any mapping as a plain
    dict; None gives {}."""
    if isinstance(node, DictConfig):
        return OmegaConf.to_container(node, resolve=True)
    if dataclasses.is_dataclass(node) and not isinstance(node, type):
        return OmegaConf.to_container(OmegaConf.structured(node), resolve=True)
    return dict(node or {})


def _fields(node: DictConfig) -> set[str] | None:
    kind = OmegaConf.get_type(node)
    return {f.name for f in dataclasses.fields(kind)} if dataclasses.is_dataclass(kind) else None


def _field_schemas(node: DictConfig) -> dict[str, type]:
    """Fields typed Any whose schema sits in their metadata (``pine.config.voyage.smoothing``)."""
    kind = OmegaConf.get_type(node)
    if not dataclasses.is_dataclass(kind):
        return {}
    return {f.name: f.metadata["schema"] for f in dataclasses.fields(kind) if "schema" in f.metadata}


def _against(schema: type, node: Any, prefix: str) -> list[str]:
    """Problems of an untyped ``node`` checked against ``schema``."""
    try:
        merged = OmegaConf.merge(OmegaConf.structured(schema), node)
    except Exception as exc:  # an unknown key or a wrong type
        key, text = _describe(exc)
        text = text.replace("did you mean ", f"did you mean {prefix}")
        return [f"{prefix}{key}: {text}" if key else f"{prefix[:-1]}: {text}"]
    return problems(merged, prefix)


def problems(node: Any, prefix: str = "") -> list[str]:
    """Keys of ``node`` its schema does not have and values left MISSING, as ``'<key>: <why>'`` (recursive)."""
    out: list[str] = []
    if isinstance(node, DictConfig):
        if node._is_none() or node._is_missing():
            return out
        known = _fields(node)
        schemas = _field_schemas(node)
        for key in node.keys():
            full = f"{prefix}{key}"
            if known is not None and key not in known:
                out.append(f"{full}: unknown key" + _suggestion(full, sorted(known)))
            elif OmegaConf.is_missing(node, key):
                out.append(f"{full}: required, but no value is given")
            elif key in schemas and not node._get_node(key)._is_none():
                out += _against(schemas[key], node._get_node(key), f"{full}.")
            else:
                out += problems(node._get_node(key), f"{full}.")
    elif isinstance(node, ListConfig) and not (node._is_none() or node._is_missing()):
        for i in range(len(node)):
            out += problems(node._get_node(i), f"{prefix}{i}.")
    return out


def check(cfg: Any) -> None:
    """Raise ConfigError (one line, naming the key) when ``cfg`` has a key its schema does not know (Hydra's
    ``+key=value`` adds one even to a typed node) or a required value that is still MISSING."""
    found = problems(cfg)
    if found:
        more = f" (and {len(found) - 1} more)" if len(found) > 1 else ""
        raise ConfigError(found[0] + more)


def one_line(exc: BaseException) -> str:
    """A config or input error as one line that names the key (or the option, or the file): for the CLI and
    the stage wrapper."""
    key, text = _describe(exc)
    return f"{key}: {text}" if key else text


def _describe(exc: BaseException) -> tuple[str | None, str]:
    """(the key, override or option the error is about, or None; what is wrong, in one line)."""
    from hydra.errors import ConfigCompositionException, MissingConfigException
    from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException

    if isinstance(exc, MissingConfigException):
        first = _first(str(exc))
        found = re.search(r"Could not find '([^']+)/([^'/]+)'", first)
        options = [o for o in (exc.options or []) if not is_schema_option(o)]
        available = f"; available: {', '.join(options)}" if options else ""
        if found:
            group, option = found.groups()
            return f"{group}={option}", f"no such option in conf/{group}/{available}"
        return None, first + available
    if isinstance(exc, ConfigCompositionException) and exc.__cause__ is not None:
        key, text = _describe(exc.__cause__)
        return _override_of(str(exc)) or key, text
    if isinstance(exc, (ConfigAttributeError, ConfigKeyError)) and getattr(exc, "full_key", None):
        key = str(exc.full_key)
        known = sorted({f.name for f in dataclasses.fields(exc.object_type)}) if _is_dc(exc) else []
        return key, "unknown key" + _suggestion(key, known)
    if isinstance(exc, OmegaConfBaseException) and getattr(exc, "full_key", None):
        return str(exc.full_key), _first(str(exc))
    return None, " ".join(str(exc).split()) or type(exc).__name__


def _suggestion(key: str, known: list[str]) -> str:
    """ "; did you mean a.b?" for the nearest known key, else the known keys (none: nothing)."""
    known = [k for k in known if not k.startswith("_")]  # _target_, _convert_: not for people
    if not known:
        return ""
    parent = key.rsplit(".", 1)[0] + "." if "." in key else ""
    near = difflib.get_close_matches(key.rsplit(".", 1)[-1], known, n=1)
    if near:
        return f"; did you mean {parent}{near[0]}?"
    return f"; {parent[:-1] or 'the config'} has {', '.join(known)}"


def _is_dc(exc) -> bool:
    return dataclasses.is_dataclass(getattr(exc, "object_type", None))


def _first(text: str) -> str:
    return text.strip().splitlines()[0] if text.strip() else ""


def _override_of(message: str) -> str | None:
    """The override a Hydra composition message is about ("Error merging override a.b=c", "Could not override 'a.b'")."""
    first = _first(message)
    for lead in ("Error merging override ", "Could not override ", "Could not append to config. "):
        if first.startswith(lead):
            return first[len(lead) :].strip().strip(".").strip("'") or None
    return None


def compose(
    config_name: str | None, overrides: list[str] | tuple = (), conf_dir: str | Path | None = None
) -> DictConfig:
    """``conf/<config_name>.yaml`` (None: the overrides alone) composed against the schemas with Hydra's compose
    API, as a stage gets it: inside a running Hydra app on its search path, else from ``conf_dir`` (default: the
    project's conf/). For scripts and benchmarks; stages get theirs from ``pipelines``."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    if GlobalHydra.instance().is_initialized():
        return hydra_compose(config_name=config_name, overrides=list(overrides))
    with initialize_config_dir(config_dir=str(conf_dir or default_conf_dir()), version_base="1.3"):
        return hydra_compose(config_name=config_name, overrides=list(overrides))


def load_option(group: str, option: str, conf_dir: str | Path | None = None) -> DictConfig:
    """One option of a config group composed with its schema: what ``<group>=<option>`` gives a stage (for
    scripts and tests that need e.g. a ship without a stage)."""
    return compose(None, [f"+{group}={option}"], conf_dir)[group]


register()

__all__ = [
    "GROUP_SCHEMAS",
    "STAGES",
    "STAGE_SCHEMAS",
    "Stage",
    "ConfigError",
    "EKFConfig",
    "FrameConfig",
    "IdentifyConfig",
    "LossConfig",
    "ModelConfig",
    "ModelSource",
    "PhysicsConfig",
    "SearchConfig",
    "ShipConfig",
    "TrackingConfig",
    "TrainerConfig",
    "VoyageConfig",
    "VoyageLog",
    "check",
    "compose",
    "load_option",
    "one_line",
    "plain",
    "problems",
    "register",
    "stage_named",
    "typed",
]
