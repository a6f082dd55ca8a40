"""Simulated maneuver -> contract dataset (measured states, rudder, exact forces, metadata)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pandas as pd

from pine.config import typed
from pine.config.simulator import SimulatorConfig
from pine.schema import DEG, KNOT
from pine.ship import Ship
from pine.simulator.maneuvers import TurningCircle, Zigzag
from pine.simulator.sensors import SensorModel
from pine.simulator.simulate import SimulationResult, simulate, turning_metrics, zigzag_metrics


def simulate_dataset(
    ship: Ship, maneuver, sensors: SensorModel, simulator: SimulatorConfig | Mapping[str, Any] | None = None
) -> tuple[pd.DataFrame, dict, dict, SimulationResult]:
    """Run one maneuver and apply the sensor model. ``simulator``: the ``simulator`` node or a mapping (the keys
    it lacks take the schema's defaults, pine.config.simulator.SimulatorConfig).

    Returns (table, metadata, metrics, result): ``table`` follows the dataset contract (measured
    u, v, r, x, y, psi; delta, n; exact X, Y, N; the exact states as ``<col>_true``).
    """
    sc = typed(SimulatorConfig, simulator)
    model = None
    if sc.hydrodynamics is not None:
        from pine.simulator.neural import load_hydrodynamics

        model = load_hydrodynamics(sc.hydrodynamics, ship)
        if sc.n_rps is not None:
            model.check_revolutions(sc.n_rps)
    result = simulate(
        ship,
        maneuver,
        dt=sc.dt,
        rtol=sc.rtol,
        atol=sc.atol,
        U0=None if sc.U0_kn is None else sc.U0_kn * KNOT,
        n=sc.n_rps,
        psi0=sc.psi0_deg * DEG,
        model=model,
    )
    table = sensors.apply(result.table.drop(columns=["du", "dv", "dr"]))
    metrics: dict[str, float] = {"simulate/n_rps": result.n, "simulate/samples": float(len(table))}
    if isinstance(maneuver, Zigzag):
        metrics.update(zigzag_metrics(result, maneuver.psi_deg))
    elif isinstance(maneuver, TurningCircle):
        metrics.update(turning_metrics(result))
    metadata = {
        "kind": "simulation",
        "ship": ship.name,
        "ship_label": ship.label or ship.name,
        "mass_properties": ship.mass_properties(),
        "L": ship.L,
        "d": ship.d,
        "rho": ship.rho,
        "maneuver": maneuver.name,
        "dt": sc.dt,
        "sensors": sensors.name,
        "sensor_sigmas": sensors.sigmas(),
        "seed": sensors.seed,
        "n_rps": result.n,
        "switch_times": result.switch_times,
        "hydrodynamics": "mmg" if sc.hydrodynamics is None else str(sc.hydrodynamics),
    }
    return table, metadata, metrics, result
