"""Prediction as validation: a maneuver simulated with a model from the measured initial state and the measured
rudder and propeller history, and the figures that compare it with the truth (or the measurement).

:func:`predict_history` integrates the MMG equations of a coefficient set (``pine.simulator.mmg``, compiled
with numba) with RK4 on the data's own time grid, sub-stepped to at most ``max_step`` seconds, the rudder angle
and revolutions linear between samples: open loop, so the rudder does what it did in the data. A prediction
that leaves the physical range (speed below 5 % or above 300 % of the initial one, or non-finite) stops there
and is flagged ``diverged``. :func:`predict_with` does the same in Python for any model with the simulator's
``state_derivative`` (the neural hydrodynamic model of :mod:`pine.simulator.neural`); ``_rk4`` is its compiled
form for the MMG parameters (a test holds the two equal).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np
import pandas as pd

from pine.metrics import rmse
from pine.schema import PROPELLER, RUDDER, STATE_COLUMNS, TIME
from pine.simulator.mmg import state_derivative


@dataclass
class Prediction:
    """A predicted run: ``table`` (t, u, v, r, x, y, psi, delta, n on the data grid; NaN after a divergence),
    ``diverged_at`` [s] or None."""

    table: pd.DataFrame
    diverged_at: float | None = None


def initial_state(table: pd.DataFrame, window_s: float) -> np.ndarray:
    """[u, v, r, x, y, psi] at the first sample: the measured values, or with ``window_s`` > 0 a quadratic
    least-squares fit over the first ``window_s`` seconds evaluated there (noisy sensors)."""
    t = table[TIME].to_numpy(float)
    sel = t <= t[0] + window_s
    if window_s <= 0 or sel.sum() < 4:
        return np.array([float(table[c].iloc[0]) for c in STATE_COLUMNS])
    tt = t[sel] - t[0]
    return np.array([np.polyfit(tt, table[c].to_numpy(float)[sel], 2)[-1] for c in STATE_COLUMNS])


@numba.njit(cache=True)
def _rk4(p, t, delta, n, s0, max_step, out):
    """RK4 over the grid ``t`` (T,); rows of ``out`` (T, 6) are the states; returns the first row not reached."""
    T = t.shape[0]
    s = s0.copy()
    out[0, :] = s
    U0 = math.sqrt(s0[0] ** 2 + s0[1] ** 2)
    k = np.empty((4, 6))
    tmp = np.empty(6)
    for i in range(T - 1):
        span = t[i + 1] - t[i]
        m = max(1, int(math.ceil(span / max_step - 1e-9)))
        h = span / m
        for j in range(m):
            for stage in range(4):
                frac = (j + (0.0, 0.5, 0.5, 1.0)[stage]) / m
                d = delta[i] + frac * (delta[i + 1] - delta[i])
                nn = n[i] + frac * (n[i + 1] - n[i])
                c = (0.0, 0.5, 0.5, 1.0)[stage]
                for q in range(6):
                    tmp[q] = s[q] + (c * h * k[stage - 1, q] if stage > 0 else 0.0)
                du, dv, dr, dx, dy, dpsi = state_derivative(p, tmp[0], tmp[1], tmp[2], tmp[5], d, nn)
                k[stage, 0], k[stage, 1], k[stage, 2] = du, dv, dr
                k[stage, 3], k[stage, 4], k[stage, 5] = dx, dy, dpsi
            for q in range(6):
                s[q] += h / 6.0 * (k[0, q] + 2.0 * k[1, q] + 2.0 * k[2, q] + k[3, q])
        U = math.sqrt(s[0] ** 2 + s[1] ** 2)
        if not (np.isfinite(s).all() and 0.05 * U0 < U < 3.0 * U0):
            return i + 1
        out[i + 1, :] = s
    return T


def _rk4_python(derivative, t, delta, n, s0, max_step, out):
    """:func:`_rk4` for a Python ``derivative(u, v, r, psi, delta, n)`` (the same steps and divergence rule)."""
    s = np.array(s0, dtype=float)
    out[0, :] = s
    U0 = math.hypot(s0[0], s0[1])
    for i in range(len(t) - 1):
        span = t[i + 1] - t[i]
        m = max(1, int(math.ceil(span / max_step - 1e-9)))
        h = span / m
        for j in range(m):
            k = []
            for c in (0.0, 0.5, 0.5, 1.0):
                frac = (j + c) / m
                tmp = s + c * h * k[-1] if k else s
                d = delta[i] + frac * (delta[i + 1] - delta[i])
                nn = n[i] + frac * (n[i + 1] - n[i])
                k.append(np.array(derivative(tmp[0], tmp[1], tmp[2], tmp[5], d, nn), dtype=float))
            s = s + h / 6.0 * (k[0] + 2.0 * k[1] + 2.0 * k[2] + k[3])
        U = math.hypot(s[0], s[1])
        if not (np.isfinite(s).all() and 0.05 * U0 < U < 3.0 * U0):
            return i + 1
        out[i + 1, :] = s
    return len(t)


def _as_prediction(table: pd.DataFrame, states: np.ndarray, reached: int) -> Prediction:
    t = table[TIME].to_numpy(float)
    states[reached:] = np.nan
    out = pd.DataFrame(states, columns=list(STATE_COLUMNS))
    out.insert(0, TIME, t)
    out[RUDDER] = table[RUDDER].to_numpy(float)
    out[PROPELLER] = table[PROPELLER].to_numpy(float)
    return Prediction(out, None if reached >= len(t) else float(t[reached]))


def predict_history(params, table: pd.DataFrame, s0: np.ndarray, max_step: float = 0.2) -> Prediction:
    """The MMG model ``params`` (an MMGParams) driven by the table's delta [rad] and n [rps] from state ``s0``."""
    t = table[TIME].to_numpy(float)
    states = np.full((len(t), 6), np.nan)
    reached = _rk4(
        params,
        t,
        table[RUDDER].to_numpy(float),
        table[PROPELLER].to_numpy(float),
        np.asarray(s0, dtype=float),
        float(max_step),
        states,
    )
    return _as_prediction(table, states, reached)


def predict_with(model, table: pd.DataFrame, s0: np.ndarray, max_step: float = 0.2) -> Prediction:
    """Any hydrodynamic model with ``state_derivative(u, v, r, psi, delta, n)`` driven by the table's delta
    [rad] and n [rps] from state ``s0``, as :func:`predict_history` drives the MMG equations."""
    t = table[TIME].to_numpy(float)
    states = np.full((len(t), 6), np.nan)
    reached = _rk4_python(
        model.state_derivative,
        t,
        table[RUDDER].to_numpy(float),
        table[PROPELLER].to_numpy(float),
        np.asarray(s0, dtype=float),
        float(max_step),
        states,
    )
    return _as_prediction(table, states, reached)


def maneuver_figures(table: pd.DataFrame, psi_check_deg: float | None = None) -> dict[str, float]:
    """IMO figures of a run (t, x, y, psi, delta): for each rudder reversal (a zero crossing of delta) the first
    heading extremum after it, as ``overshoot_k_deg`` (|psi - psi0| - the check angle, which is the heading
    change at the reversal when not given) and ``overshoot_k_time_s``; advance and tactical diameter [m]
    (heading change 90 and 180 deg, in the initial heading's frame), each when the run reaches it; for a run
    that turns a full circle, the steady turning rate [deg/s] (mean |r| after 360 deg of heading change) and the
    drift angle at its end [deg] (a model that spins up ends near 90)."""
    t = table[TIME].to_numpy(float)
    psi = table["psi"].to_numpy(float)
    delta = table[RUDDER].to_numpy(float)
    ok = np.isfinite(psi)
    t, psi, delta = t[ok], psi[ok], delta[ok]
    x, y = table["x"].to_numpy(float)[ok], table["y"].to_numpy(float)[ok]
    out: dict[str, float] = {}
    if len(t) < 3:
        return out
    change = psi - psi[0]
    dpsi = np.diff(psi)
    crossings = np.flatnonzero(np.sign(delta[1:]) * np.sign(delta[:-1]) < 0) + 1
    for k, i in enumerate(crossings, start=1):
        turns = np.flatnonzero(np.sign(dpsi[i:-1]) * np.sign(dpsi[i + 1 :]) < 0)
        if not turns.size:
            break
        e = i + int(turns[0]) + 1
        check = psi_check_deg if psi_check_deg is not None else abs(math.degrees(change[i]))
        out[f"overshoot_{k}_deg"] = abs(math.degrees(change[e])) - check
        out[f"overshoot_{k}_time_s"] = float(t[e] - t[0])
    along = (x - x[0]) * math.cos(psi[0]) + (y - y[0]) * math.sin(psi[0])
    across = -(x - x[0]) * math.sin(psi[0]) + (y - y[0]) * math.cos(psi[0])
    for name, angle, coord in (("advance_m", 90.0, along), ("tactical_diameter_m", 180.0, across)):
        hit = np.flatnonzero(np.abs(change) >= math.radians(angle))
        if hit.size:
            out[name] = float(abs(coord[hit[0]]))
    full = np.flatnonzero(np.abs(change) >= 2.0 * math.pi)
    if full.size and {"r", "u", "v"} <= set(table.columns):
        r = table["r"].to_numpy(float)[ok]
        u, v = table["u"].to_numpy(float)[ok], table["v"].to_numpy(float)[ok]
        out["turn_rate_deg_s"] = math.degrees(float(np.mean(np.abs(r[full[0] :]))))
        out["drift_end_deg"] = abs(math.degrees(math.atan2(-v[-1], u[-1])))
    return out


def compare(predicted: pd.DataFrame, reference: pd.DataFrame, psi_check_deg: float | None = None) -> dict:
    """Figures of both runs and their errors: ``<figure>`` (reference), ``<figure>/predicted``, overshoot and
    time errors [deg, s] and advance / tactical diameter errors [%]; heading RMSE [deg] and position RMSE [m]
    over the samples both have."""
    ref, pred = maneuver_figures(reference, psi_check_deg), maneuver_figures(predicted, psi_check_deg)
    out: dict[str, float] = {}
    for k, v in ref.items():
        out[k] = v
        if k in pred:
            out[f"{k}/predicted"] = pred[k]
            if k.endswith(("_m", "_deg_s")):
                out[f"{k}/error_pct"] = 100.0 * (pred[k] - v) / v
            else:
                out[f"{k}/error"] = pred[k] - v
    ok = np.isfinite(predicted["psi"].to_numpy(float))
    if ok.sum() > 1:
        out["heading_rmse_deg"] = math.degrees(rmse(reference["psi"][ok], predicted["psi"][ok]))
        d = np.hypot(reference["x"][ok] - predicted["x"][ok], reference["y"][ok] - predicted["y"][ok])
        out["position_rmse_m"] = float(np.sqrt(np.mean(d**2)))
    out["predicted_fraction"] = float(ok.mean())
    return out
