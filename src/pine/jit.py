"""Numba's machine code for the compiled kernels, built once ahead of the first run (``make install`` runs this).

The kernels (the EKF and its smoothers, the current filter, the voyage simulator, the identified model's
prediction) are ``numba.njit(cache=True)``: compiled on first use, then loaded from the cache beside their
sources. On a fresh checkout the first filter run of a stage spent about 8 s compiling, and every process that
started before the cache existed (a test worker, a launcher's job) compiled the same code again. This module
calls each kernel once, on a few samples, with the argument types the stages give it, so that the cache is
there before any of them runs. Nothing here is a result: the numbers are thrown away.

Usage: ``python -m pine.jit`` (prints how long it took).
"""

from __future__ import annotations

import time

import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config import load_option
from pine.config.voyage import CurrentFilter
from pine.ekf import resolve, run_ekf
from pine.ekf.current import run_current_filter
from pine.ekf.fixed_lag import fixed_lag_smooth
from pine.ekf.tune import em_tune, prediction_score
from pine.identify.predict import initial_state, predict_history
from pine.schema import KNOT
from pine.simulator import simulate_dataset
from pine.simulator.mmg import MMGModel
from pine.voyage.synthetic import simulate_voyage


def warm() -> float:
    """Call every compiled kernel once (KASS-proxy, a 30 s zigzag at 10 Hz and a 20 min synthetic voyage);
    returns the wall time [s]."""
    t0 = time.perf_counter()
    ship = instantiate(load_option("ship", "kass"))
    maneuver = instantiate(OmegaConf.merge(load_option("maneuver", "zigzag_10_10"), {"duration": 30.0}))
    table, meta, _, _ = simulate_dataset(
        ship, maneuver, instantiate(load_option("sensors", "realistic")), {"dt": 0.1}
    )
    base = OmegaConf.to_container(load_option("ekf", "default"))
    sigmas = meta.get("sensor_sigmas")
    for ship_model in ({"source": "none"}, {"source": "ship", "select": "fixed"}):
        settings = resolve({**base, "smoother": "rts", "ship_model": ship_model}, ship, sigmas)
        res = run_ekf(table, settings, keep_filtered=True, progress=False)
        fixed_lag_smooth(res, [5])
        prediction_score(table, settings, horizon_s=2.0)
    em_tune(table, resolve({**base, "tune": {"mode": "em", "em_iterations": 1}}, ship, sigmas))
    predict_history(MMGModel(ship).params, table, initial_state(table, 0.0))
    # the voyage simulator (with its speed log) and the current filter it feeds
    log_df, _, _ = simulate_voyage(ship, duration_s=1200.0, start_time="2025-05-17T12:00:00Z", speed_kn=12.0)
    _current_filter(log_df)
    return time.perf_counter() - t0


def _current_filter(log_df) -> None:
    """The current filter on the voyage's speed over ground, heading and a speed log 1 % high."""
    t = np.arange(len(log_df), dtype=float)
    u = np.asarray(log_df["sog"], dtype=float) * KNOT
    psi = np.radians(np.asarray(log_df["hdg"], dtype=float))
    run_current_filter(t, u, psi, u * 1.01, CurrentFilter(), v=np.zeros_like(u), r=np.zeros_like(u))


def main() -> None:
    print(f"numba: the compiled kernels are in the cache ({warm():.1f} s)")


if __name__ == "__main__":
    main()
