"""EKF throughput: fast (numba) vs filterpy engine on a 237,600-step run (66 h at 1 Hz, the paper's voyage).

The measurements are one continuous 20/20 zigzag of the default ship (conf/ship/kass.yaml) with realistic
sensors, simulated for 237,600 s at dt = 1 s (1-2 minutes of MMG simulation, not timed; cached in
outputs/bench_ekf/measurements_<steps>.parquet for the next run).
The fast engine runs all 237,600 steps (after one warm-up call that loads the numba cache); the filterpy
engine is timed on the first ``--filterpy-steps`` steps (default 5,000) and its rate extrapolated,
which is printed as such. The fast engine calls its kernel in chunks of ``pine.ekf.filter.CHUNK_STEPS`` (for the
progress line); ``--repeats`` interleaved runs of the chunked passes and of one kernel call per pass (the chunk
set to the record's length) measure what the chunking costs, filter and filter + RTS smoother.
Usage: python benchmarks/bench_ekf.py [--steps N] [--filterpy-steps N] [--repeats N].
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config import load_option
from pine.schema import FORCES, TIMED_STATE_COLUMNS

ROOT = Path(__file__).resolve().parents[1]


def measurements(steps: int) -> tuple[pd.DataFrame, dict]:
    from pine.data import read_dataset, write_dataset
    from pine.simulator import simulate_dataset

    cache = ROOT / "outputs" / "bench_ekf" / f"measurements_{steps}.parquet"
    if cache.exists():
        return read_dataset(cache)

    ship = instantiate(load_option("ship", "kass"))
    maneuver = instantiate(load_option("maneuver", "zigzag_20_20"))
    sensors = instantiate(load_option("sensors", "realistic"))
    sim = OmegaConf.to_container(load_option("simulator", "mmg"))
    sim["dt"] = 1.0
    maneuver.duration = float(steps - 1)
    table, meta, _, _ = simulate_dataset(ship, maneuver, sensors, sim)
    table = table[list(TIMED_STATE_COLUMNS)].iloc[:steps].reset_index(drop=True)
    write_dataset(table, cache, meta)
    return table, meta


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=237_600)
    ap.add_argument("--filterpy-steps", type=int, default=5_000)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    import pine.ekf.filter as ekf_filter_module
    from pine.ekf import run_ekf

    t0 = time.perf_counter()
    table, meta = measurements(args.steps)
    print(f"simulated {len(table)} samples in {time.perf_counter() - t0:.1f} s (not part of the timing)")
    cfg = OmegaConf.to_container(load_option("ekf", "default"))
    cfg["check_pd"] = True
    mass, sig = instantiate(load_option("ship", meta["ship"])), meta["sensor_sigmas"]  # noise scales with it

    chunk = ekf_filter_module.CHUNK_STEPS
    n_s = min(len(table), 100_000)
    cfg_s = {**cfg, "engine": "fast", "smoother": "rts"}
    run_ekf(table.iloc[:200], mass, cfg_s, sensor_sigmas=sig)  # compile / load cache
    walls: dict[tuple[str, int], list[float]] = {}
    last = {}
    for r in range(args.repeats):
        for c in (chunk, len(table)) if r % 2 == 0 else (len(table), chunk):  # interleaved, order alternating
            ekf_filter_module.CHUNK_STEPS = c
            t0 = time.perf_counter()
            res = run_ekf(table, mass, {**cfg, "engine": "fast"}, sensor_sigmas=sig)
            walls.setdefault(("filter", c), []).append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            run_ekf(table.iloc[:n_s], mass, cfg_s, sensor_sigmas=sig)
            walls.setdefault(("rts", c), []).append(time.perf_counter() - t0)
            last[c] = res
    ekf_filter_module.CHUNK_STEPS = chunk
    res_fast = last[chunk]
    one = last[len(table)]
    identical = np.array_equal(res_fast.x, one.x) and np.array_equal(res_fast.P_diag, one.P_diag)
    wall_fast = min(walls[("filter", chunk)])
    rate_fast = len(table) / wall_fast

    n_fp = min(args.filterpy_steps, len(table))
    t0 = time.perf_counter()
    res_fp = run_ekf(table.iloc[:n_fp], mass, {**cfg, "engine": "filterpy"}, sensor_sigmas=sig)
    wall_fp = time.perf_counter() - t0
    rate_fp = n_fp / wall_fp
    diff = max(
        float(
            np.max(np.abs(res_fp.forces[f] - res_fast.forces[f][:n_fp]))
            / np.max(np.abs(res_fast.forces[f][:n_fp]))
        )
        for f in FORCES
    )

    print(f"steps: {len(table)} (dt = 1 s, order {cfg['order']}, check_pd on, smoother off)")
    print(
        f"fast engine (numba):   {rate_fast:12,.0f} steps/s  ({wall_fast:.2f} s for {len(table)} steps, incl. run_ekf setup;"
        f" best of {args.repeats}, chunks of {chunk})"
    )
    print(f"  chunked and one-call filter bit-identical (x, diag P): {identical}")
    for what, steps in (("filter", len(table)), ("rts", n_s)):
        a, b = walls[(what, chunk)], walls[(what, len(table))]
        label = "EKF" if what == "filter" else f"EKF + RTS ({steps} steps)"
        print(
            f"  {label}: chunks of {chunk} {steps / min(a):,.0f} steps/s (median {steps / np.median(a):,.0f}), "
            f"one call {steps / min(b):,.0f} (median {steps / np.median(b):,.0f}): "
            f"chunked / one call {min(b) / min(a):.3f} (best), {np.median(b) / np.median(a):.3f} (median)"
        )
    print(
        f"filterpy engine:       {rate_fp:12,.0f} steps/s  (timed on the first {n_fp} steps: {wall_fp:.2f} s; "
        f"extrapolated {len(table) / rate_fp:.0f} s for {len(table)} steps)"
    )
    print(f"ratio fast / filterpy: {rate_fast / rate_fp:12,.1f} x")
    print(f"max relative force difference on the common {n_fp} steps: {diff:.2e}")

    wall_s = min(walls[("rts", chunk)])
    print(
        f"fast EKF + RTS smoother: {n_s / wall_s:10,.0f} steps/s ({n_s} steps; stores two (T, 15, 15) arrays)"
    )


if __name__ == "__main__":
    main()
