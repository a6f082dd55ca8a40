"""Where things are: the project root (which holds ``mlruns/``), the config directory, data paths.

It imports nothing of pine, so that every layer may ask it. The one home of each answer:
:func:`project_root` for stores, :func:`conf_dir` for the Hydra configs (``pine`` and ``pipelines/`` compose
from it) and :func:`resolve_path` for a user's data path.
"""

from __future__ import annotations

import os
from pathlib import Path

# the source checkout of this package: src/pine/paths.py -> the folder that holds pyproject.toml and conf/
_SOURCE_TREE = Path(__file__).resolve().parents[2]


def _is_checkout(path: Path) -> bool:
    return (path / "pyproject.toml").exists() and (path / "conf").is_dir()


def project_root() -> Path:
    """The project checkout that holds ``mlruns/``: $PINE_HOME, else the source tree of this package, else cwd."""
    env = os.environ.get("PINE_HOME")
    if env:
        return Path(env).resolve()
    if _is_checkout(_SOURCE_TREE):
        return _SOURCE_TREE
    return Path.cwd().resolve()


def conf_dir() -> Path:
    """The Hydra config directory every stage composes from: the ``conf/`` of the code that runs (the source
    tree), so that a ``PINE_HOME`` elsewhere moves the stores but never swaps the configs; a project root with
    its own ``conf/`` when the package runs from outside a checkout."""
    if _is_checkout(_SOURCE_TREE):
        return _SOURCE_TREE / "conf"
    return project_root() / "conf"


def resolve_path(path: str | Path) -> Path:
    """A data path: absolute, or relative to the project root (``../shared/...`` reaches the shared folder)."""
    p = Path(str(path)).expanduser()
    return p if p.is_absolute() else (project_root() / p).resolve()
