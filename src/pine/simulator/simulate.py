"""Time-domain simulation of a maneuver with exact rudder switching, and its ground-truth forces."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy.integrate import solve_ivp

from pine.errors import ConfigError
from pine.physics import forces_from_motion
from pine.ship import Ship
from pine.simulator.mmg import MMGModel

_EPS_DELTA = 1e-12


@dataclass
class SimulationResult:
    """Output of :func:`simulate`.

    ``table``: columns t [s], u, v [m/s], r [rad/s], x, y [m], psi [rad], delta [rad], n [rps],
    X, Y [N], N [N m] (eq. 1-3 totals from the exact derivatives) and du, dv [m/s^2], dr [rad/s^2].
    ``switch_times``: instants the rudder command changed [s]; ``extrema``: (t, psi) where r = 0.
    """

    table: pd.DataFrame
    switch_times: list[float]
    extrema: list[tuple[float, float]]
    n: float
    psi0: float
    metadata: dict = field(default_factory=dict)


def simulate(
    ship: Ship,
    maneuver,
    dt: float = 0.1,
    duration: float | None = None,
    rtol: float = 1e-9,
    atol: float = 1e-9,
    U0: float | None = None,
    n: float | None = None,
    psi0: float = 0.0,
    model=None,
) -> SimulationResult:
    """Simulate ``maneuver`` from a straight run at U0 with the propeller at the self-propulsion point.

    The rudder state delta is integrated with the states; it moves at the ship's rudder rate towards the
    command. Integration stops exactly at each switch (maneuver event) and at each instant the rudder
    reaches its command, so the right-hand side is smooth inside every piece. ``model``: the hydrodynamic model
    (default the ship's MMG equations, :class:`MMGModel`; or e.g. a
    :class:`pine.simulator.neural.NeuralHydrodynamics`).
    """
    model = MMGModel(ship) if model is None else model
    U0 = ship.U0 if U0 is None else U0
    n = model.self_propulsion_rps(U0) if n is None else n
    duration = float(getattr(maneuver, "duration", 0.0) if duration is None else duration)
    if duration <= 0 or dt <= 0:
        raise ConfigError(
            f"maneuver.duration and simulator.dt must be positive, got duration={duration}, dt={dt}"
        )
    rate = ship.rudder_rate

    t_grid = np.round(np.arange(0.0, duration + 0.5 * dt, dt), 12)
    t_grid = t_grid[t_grid <= duration + 1e-9]

    y = np.array([U0, 0.0, 0.0, 0.0, 0.0, psi0, 0.0])
    t = 0.0
    command = maneuver.initial_command()
    pieces: list[tuple[float, float, object]] = []
    switch_times: list[float] = []
    extrema: list[tuple[float, float]] = []

    def yaw_extremum(t_, y_):
        return y_[2]

    yaw_extremum.terminal = False

    while t < duration - 1e-12:
        moving = abs(command - y[6]) > _EPS_DELTA
        ddelta = math.copysign(rate, command - y[6]) if moving else 0.0

        def rhs(t_, y_, ddelta=ddelta):
            du, dv, dr, dx, dy, dpsi = model.state_derivative(y_[0], y_[1], y_[2], y_[5], y_[6], n)
            return [du, dv, dr, dx, dy, dpsi, ddelta]

        events = [yaw_extremum]
        switch = maneuver.switch_event(t, psi0, command)
        if switch is not None:
            events.append(switch)
        if moving:
            target = command

            def rudder_reached(t_, y_, target=target):
                return y_[6] - target

            rudder_reached.terminal = True
            rudder_reached.direction = math.copysign(1.0, ddelta)
            events.append(rudder_reached)

        sol = solve_ivp(
            rhs, (t, duration), y, method="DOP853", rtol=rtol, atol=atol, dense_output=True, events=events
        )
        if sol.status < 0:
            raise RuntimeError(
                f"simulation of {getattr(maneuver, 'name', maneuver)} failed at t={sol.t[-1]:.3f} s: {sol.message}"
            )
        t_end = float(sol.t[-1])
        pieces.append((t, t_end, sol.sol))
        for te, ye in zip(sol.t_events[0], sol.y_events[0]):
            if te > t + 1e-9:
                extrema.append((float(te), float(ye[5])))
        y = sol.y[:, -1].copy()
        if sol.status == 1:  # a terminal event
            hit_switch = switch is not None and len(sol.t_events[1]) > 0
            hit_rudder = moving and len(sol.t_events[-1]) > 0
            if hit_rudder:
                y[6] = command  # the rudder holds exactly at its command
            if hit_switch:
                command = maneuver.on_switch(t_end, command)
                switch_times.append(t_end)
        if t_end <= t + 1e-12 and sol.status == 1:
            # an event at the very start of a piece (already handled): avoid a stall
            pass
        t = t_end

    states = _sample(pieces, t_grid)
    u, v, r, x, yy, psi, delta = states
    du, dv, dr = model.accelerations(u, v, r, delta, n)
    X, Y, N = forces_from_motion(ship.m, ship.I_zz, ship.x_G, u, v, r, du, dv, dr)
    table = pd.DataFrame(
        {
            "t": t_grid,
            "u": u,
            "v": v,
            "r": r,
            "x": x,
            "y": yy,
            "psi": psi,
            "delta": delta,
            "n": np.full_like(u, n),
            "X": X,
            "Y": Y,
            "N": N,
            "du": du,
            "dv": dv,
            "dr": dr,
        }
    )
    return SimulationResult(table=table, switch_times=switch_times, extrema=extrema, n=n, psi0=psi0)


def _sample(pieces, t_grid: np.ndarray) -> np.ndarray:
    """Evaluate the piecewise dense solution at the grid times: array (7, len(t_grid))."""
    out = np.empty((7, len(t_grid)))
    starts = np.array([p[0] for p in pieces])
    idx = np.clip(np.searchsorted(starts, t_grid, side="right") - 1, 0, len(pieces) - 1)
    for k in np.unique(idx):
        sel = idx == k
        out[:, sel] = pieces[k][2](t_grid[sel])
    return out


def zigzag_metrics(result: SimulationResult, psi_deg: float) -> dict[str, float]:
    """IMO zigzag figures: overshoot angles [deg] after each reversal and the reversal times [s].

    Overshoot k = |heading change at the first yaw-rate zero after reversal k| - psi check angle.
    """
    out: dict[str, float] = {}
    for k, ts in enumerate(result.switch_times, start=1):
        after = [(te, p) for te, p in result.extrema if te > ts]
        if after:
            te, p = after[0]
            out[f"zigzag/overshoot_{k}_deg"] = abs(math.degrees(p - result.psi0)) - psi_deg
            out[f"zigzag/overshoot_{k}_time_s"] = te
        out[f"zigzag/reversal_{k}_time_s"] = ts
    out["zigzag/reversals"] = float(len(result.switch_times))
    return out


def turning_metrics(result: SimulationResult) -> dict[str, float]:
    """Advance and tactical diameter [m] of a turning circle (heading change 90 and 180 deg)."""
    tab = result.table
    change = np.abs(tab["psi"].to_numpy() - result.psi0)
    out: dict[str, float] = {}
    for name, angle in (("advance_m", math.pi / 2), ("tactical_diameter_m", math.pi)):
        hit = np.flatnonzero(change >= angle)
        if hit.size:
            i = hit[0]
            out[f"turning/{name}"] = float(tab["x"].iloc[i] if name == "advance_m" else abs(tab["y"].iloc[i]))
    return out
