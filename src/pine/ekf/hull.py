"""The ship's manoeuvring model inside the EKF (``ekf.ship_model``): where it comes from, the controls it reads,
and the total forces the filter's residual states add up to.

Model-based filter (issue 21): the forces of eq. 1-3 are the model's f(u, v, r, delta, n) (the MMG equations of
:mod:`pine.simulator.mmg` with the model's coefficients, through eq. 1-3 with the filter's mass properties)
plus the force states e, a Gauss-Markov residual of ``ekf.order``:

    X = f_X(u, v, r, delta, n) + e_X,   likewise Y, N.

The prediction then knows how the forces follow the motion and the rudder, which the model-free filter of
the paper must learn from the measurements one sample later; the residual carries what the model lacks.
The controls are measurements, not states: the step k-1 -> k holds those of sample k-1 and the force at
sample k is f at the filtered u, v, r of k and the controls of k (both known at t_k: causal).

The standard deviation of a total force is sqrt(P_ee + sum_j (df/dx_j)^2 P_jj) over j = u, v, r: the
diagonal of the covariance only (the filter's outputs keep P's diagonal), so the correlation between the
residual and the velocities is left out.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config.ship import ShipConfig
from pine.data import DatasetError, numeric_column
from pine.ekf.kernel import HullKernel, model_steps
from pine.errors import ConfigError
from pine.paths import resolve_path
from pine.physics import forces_from_motion
from pine.schema import FORCES, PROPELLER, RUDDER
from pine.ship import Ship, ShipConfigError
from pine.simulator.mmg import MMGModel, MMGParams, accelerations

SOURCES = ("none", "ship", "file", "train")
CONTROLS = (RUDDER, PROPELLER)  # the columns the model reads: delta [rad], n [rps]


@dataclass(frozen=True, eq=False)
class HullModel:
    """The model of one ship inside the filter: its MMG numbers ``params`` and where they came from."""

    params: MMGParams
    source: str  # e.g. "ship kass", "file /.../ship/identified.yaml"
    forces_used: tuple[str, ...] = FORCES  # the forces the model gives (the others: the model-free chain)

    @property
    def weights(self) -> tuple[float, float, float]:
        """1.0 for each force of X, Y, N the model gives, else 0.0."""
        return tuple(1.0 if f in self.forces_used else 0.0 for f in FORCES)

    @property
    def kernel(self) -> HullKernel:
        """The model as the compiled filter reads it."""
        return HullKernel(self.params, self.weights)

    def with_totals(self, mass, x: np.ndarray, Pd: np.ndarray, controls: np.ndarray):
        """Copies of the states x (T, n) and covariance diagonals Pd (T, n) with the total forces and their
        variance (:meth:`total`) in the force columns, where the kernel keeps the model's residual."""
        forces, std = self.total(mass, x, Pd, controls)
        x, Pd = x.copy(), Pd.copy()
        x[:, 6:9], Pd[:, 6:9] = forces, std**2
        return x, Pd

    def to_dict(self) -> dict:
        """Plain data (a JSON round trip with :meth:`from_dict`): a model file keeps the filter's model whole."""
        return {"params": self.params._asdict(), "source": self.source, "forces_used": list(self.forces_used)}

    @classmethod
    def from_dict(cls, d: Mapping) -> HullModel:
        return cls(MMGParams(**d["params"]), str(d["source"]), tuple(d["forces_used"]))

    def forces(self, mass: tuple[float, float, float], uvr: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """(T, 3) [N, N, N m] the model's X, Y, N of eq. 1-3 at u, v, r ``uvr`` (T, 3) and ``controls`` (T, 2);
        0 for a force the model does not give (:attr:`forces_used`)."""
        u, v, r = (np.asarray(uvr[:, i], dtype=float) for i in range(3))
        du, dv, dr = accelerations(self.params, u, v, r, controls[:, 0], controls[:, 1])
        return np.column_stack(forces_from_motion(*mass, u, v, r, du, dv, dr)) * np.asarray(self.weights)

    def sensitivity(self, mass, uvr: np.ndarray, controls: np.ndarray) -> np.ndarray:
        """(T, 3, 3) d(X, Y, N)/d(u, v, r) by central differences with the kernel's steps
        (:func:`pine.ekf.kernel.model_steps`), the six shifted states in one evaluation of the model."""
        T = len(uvr)
        steps = np.column_stack(np.broadcast_arrays(*model_steps(uvr[:, 0], self.params.L)))
        shifted = np.repeat(uvr[None], 6, axis=0)  # (6, T, 3): +h_j, then -h_j, for j = u, v, r
        for j in range(3):
            shifted[j, :, j] += steps[:, j]
            shifted[3 + j, :, j] -= steps[:, j]
        F = self.forces(mass, shifted.reshape(6 * T, 3), np.tile(controls, (6, 1))).reshape(6, T, 3)
        return np.stack([(F[j] - F[3 + j]) / (2.0 * steps[:, j : j + 1]) for j in range(3)], axis=2)

    def total(
        self, mass, x: np.ndarray, Pd: np.ndarray, controls: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(forces (T, 3), std (T, 3)) of states ``x`` (T, n) with covariance diagonals ``Pd`` (T, n): the
        model's forces at u, v, r plus the residual states (module docstring)."""
        uvr = x[:, :3]
        forces = self.forces(mass, uvr, controls) + x[:, 6:9]
        J = self.sensitivity(mass, uvr, controls)
        var = np.maximum(Pd[:, 6:9], 0.0) + np.einsum("tij,tj->ti", J**2, np.maximum(Pd[:, :3], 0.0))
        return forces, np.sqrt(var)


def check_source(node: Mapping) -> None:
    """``ekf.ship_model`` checked: a known source, a path for ``file``, a positive ``q_scale``."""
    if node["source"] not in SOURCES:
        raise ConfigError(
            f"ekf.ship_model.source must be one of {', '.join(SOURCES)}, got {node['source']!r}"
        )
    if node["source"] == "file" and not node["path"]:
        raise ConfigError("ekf.ship_model.source=file needs ekf.ship_model.path=<ship YAML>")
    if not float(node["q_scale"]) > 0:
        raise ConfigError(f"ekf.ship_model.q_scale must be positive, got {node['q_scale']!r}")
    if node["select"] not in ("nll", "fixed"):
        raise ConfigError(f"ekf.ship_model.select must be 'nll' or 'fixed', got {node['select']!r}")
    unknown = [f for f in node["forces"] if f not in FORCES]
    if unknown or not node["forces"]:
        raise ConfigError(f"ekf.ship_model.forces must name some of X, Y, N, got {list(node['forces'])}")


def load(node: Mapping, ship: Any, stored: Mapping | None = None) -> HullModel | None:
    """The model of ``ekf.ship_model`` (checked) for the stage's ``ship`` (a :class:`pine.ship.Ship`), or None
    for ``source=none``; ``stored``: the model as a model file keeps it (:meth:`HullModel.to_dict`), used
    whatever the source (a served model needs neither the ship config nor the identified file). ``node`` is
    checked already (:func:`check_source`, in :func:`pine.ekf.model.settings`)."""
    if node["source"] == "none":
        return None
    if stored is not None:
        return HullModel.from_dict(stored)
    if node["source"] == "train":
        raise ConfigError(
            "ekf.ship_model.source=train: only pine lag-study identifies the model on its own training run; "
            "elsewhere run pine identify and give ekf.ship_model.source=file ekf.ship_model.path=<run>/ship/identified.yaml"
        )
    if node["source"] == "ship":
        if not isinstance(ship, Ship):
            raise ConfigError(
                "ekf.ship_model.source=ship needs a ship config with MMG coefficients (ship=...)"
            )
        return of_ship(ship, f"ship {ship.name}", node["forces"])
    path = resolve_path(node["path"])
    return of_ship(ship_from_file(path), f"file {path}", node["forces"])


def of_ship(ship: Ship, source: str, forces=FORCES) -> HullModel:
    """The model of a :class:`pine.ship.Ship` with MMG coefficients (a config's, a file's, an identified one)
    giving ``forces``; ``source`` says where it came from. A ship without a usable MMG set is one line."""
    if ship.mmg is None:
        raise ConfigError(f"ekf.ship_model: {source} has no MMG coefficients (an 'mmg' block)")
    try:
        return HullModel(MMGModel(ship).params, source, tuple(forces))
    except ShipConfigError as exc:
        raise ConfigError(f"ekf.ship_model: {source}: {exc}") from None


def ship_from_file(path) -> Ship:
    """A complete ship config YAML (``defaults: [schema, _self_]`` at most, as ``pine identify`` writes it),
    checked against the ship schema -> :class:`pine.ship.Ship`. One line naming the file when it is not one."""
    if not path.is_file():
        raise ConfigError(f"{path}: no such ship file (ekf.ship_model.path)")
    try:
        node = OmegaConf.load(path)
        defaults = [d for d in node.pop("defaults", []) if d not in ("schema", "_self_")]
        if defaults:
            raise ConfigError(
                f"{path}: a ship file for ekf.ship_model.path must be complete; it takes defaults {defaults}"
            )
        merged = OmegaConf.merge(OmegaConf.structured(ShipConfig), node)
    except ConfigError:
        raise
    except Exception as exc:  # OmegaConf's errors name the key and the type
        raise ConfigError(f"{path}: not a ship config: {exc}".splitlines()[0]) from None
    try:  # as every stage makes its ship (pine.voyage.prepare.load_ship): the schema's _target_, Ship
        return instantiate(merged)
    except Exception as exc:  # Hydra wraps the ShipConfigError of pine.ship.Ship: its message, one line
        cause = exc.__cause__ if isinstance(exc.__cause__, ShipConfigError) else exc
        raise ConfigError(f"{path}: {cause}".splitlines()[0]) from None


def controls_of(table: pd.DataFrame, source: str) -> np.ndarray:
    """(T, 2) [delta [rad], n [rps]] of ``table`` for the model-based filter; a missing column, or a value
    that is not a finite number, is a DatasetError naming the column (and the row)."""
    cols = []
    for col in CONTROLS:
        if col not in table.columns:
            raise DatasetError(
                source,
                "the model-based filter (ekf.ship_model) needs the rudder angle and the propeller revolutions",
                column=col,
            )
        cols.append(numeric_column(table, col, source))
    return np.column_stack(cols)
