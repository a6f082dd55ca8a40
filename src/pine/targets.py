"""The targets of eq. 1-3 from a table: the forces its own states imply (the physics loss's targets, the
reference forces of a run), computed with :func:`pine.physics.physics_targets` at the run's sample interval.

Torch-free, so that the EKF stages and the data preparations need no network library."""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
import pandas as pd

from pine import physics
from pine.config import typed
from pine.config.model import PhysicsConfig
from pine.data.dataset import sample_interval


def physics_forces(table: pd.DataFrame, ship, physics_cfg: Mapping | None = None) -> np.ndarray:
    """X_k, Y_k, N_k of eq. 1-3 (pine.physics.physics_targets) from the table's u, v, r; array (n, 3) SI.
    ``physics_cfg``: the ``physics`` node or a mapping (missing keys: pine.config.model.PhysicsConfig)."""
    pc = typed(PhysicsConfig, physics_cfg)
    mp = ship.mass_properties()
    X, Y, N = physics.physics_targets(
        mp["m"],
        mp["I_zz"],
        mp["x_G"],
        table["u"].to_numpy(float),
        table["v"].to_numpy(float),
        table["r"].to_numpy(float),
        sample_interval(table),
        method=pc.derivative,
        window=pc.window,
        order=pc.order,
    )
    return np.column_stack([X, Y, N])
