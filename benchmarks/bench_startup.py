"""The forward EKF's start-up and warm-up (issue 21): the old start against the default, on four ships and two noises.

Each ship (conf/ship/{kass,kvlcc2,kvlcc2_l7,gunnerus}.yaml) sails the 20/20 zigzag (1200 s at 10 Hz) with the
realistic sensors' sigmas times k (1 and 3); the forward EKF (conf/ekf/default.yaml) runs with

- ``before``: the start before issue 21 (``ekf.init.method=savgol``, ``samples=21``, ``std_factor=0``: the mean
  of eq. 1-3 on 2 s of Savitzky-Golay derivatives, the force P0 of ``ekf.P0`` alone);
- ``after``: the default (``method=fit``, ``fit_s=10``, ``std_factor=1``: least-squares lines through u, v, r
  over 10 s, the force P0 widened by the fit's own std).

Per force: R^2 over every row (``all``), over the rows past the filter's warm-up (``valid``, the stage metrics'
headline ``ekf/<f>/r2``; ekf.warmup: each filter its own rows), over the rows after 60 s (``60s``: the same rows
for both), and the RMS error over the first 100 s in units of std(truth); and the warm-up [s] each filter flags. Extra ``key=value`` arguments override the ekf config of both
(e.g. ``init.fit_s=5``). Usage: python benchmarks/bench_startup.py [--ships kass,kvlcc2] [key=value ...]
"""

from __future__ import annotations

import argparse
import copy

import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config import load_option
from pine.ekf import run_ekf
from pine.metrics import r2_score
from pine.schema import FORCES
from pine.simulator import simulate_dataset

SHIPS = ("kass", "kvlcc2", "kvlcc2_l7", "gunnerus")
NOISE = (1.0, 3.0)
FILTERS = {
    "before": {"init": {"method": "savgol", "samples": 21, "std_factor": 0.0}},
    "after": {},
}


def measurements(ship_name: str, k: float):
    """(ship, table, metadata) of the 20/20 zigzag with k x the realistic sensor sigmas."""
    ship = instantiate(load_option("ship", ship_name))
    sc = load_option("sensors", "realistic")
    for key in ("position_m", "speed_m_s", "heading_deg", "rot_deg_s"):
        sc[key] = float(sc[key]) * k
    table, meta, _, _ = simulate_dataset(
        ship, instantiate(load_option("maneuver", "zigzag_20_20")), instantiate(sc), {"dt": 0.1}
    )
    return ship, table, meta


def with_overrides(cfg: dict, overrides: dict, extra: list[str]) -> dict:
    out = copy.deepcopy(cfg)
    for group, values in overrides.items():
        out[group].update(values)
    for item in extra:
        key, value = item.split("=", 1)
        *path, last = key.split(".")
        node = out
        for p in path:
            node = node[p]
        node[last] = type(node[last])(value) if node[last] is not None else value
    return out


def scores(table, res) -> dict:
    t = table["t"].to_numpy()
    early, late = t - t[0] < 100.0, t - t[0] >= 60.0
    out = {"warmup_s": res.warmup_s}
    for f in FORCES:
        y, e = table[f].to_numpy(), res.forces[f]
        out[f] = (
            r2_score(y, e),
            r2_score(y[res.valid], e[res.valid]) if res.valid.any() else float("nan"),
            r2_score(y[late], e[late]),
            float(np.sqrt(np.mean((e[early] - y[early]) ** 2)) / y.std()),
        )
    return out


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", default=",".join(SHIPS))
    ap.add_argument("overrides", nargs="*", help="ekf config key=value for both filters")
    args = ap.parse_args()
    base = OmegaConf.to_container(load_option("ekf", "default"))
    print("| ship | noise | start | X R^2 all / valid / 60s / err100 | Y ... | N ... | warm-up [s] |")
    print("|---|---|---|---|---|---|---|")
    for ship_name in args.ships.split(","):
        for k in NOISE:
            ship, table, meta = measurements(ship_name, k)
            for name, over in FILTERS.items():
                cfg = with_overrides(base, over, args.overrides)
                res = run_ekf(table, ship, cfg, sensor_sigmas=meta.get("sensor_sigmas"))
                s = scores(table, res)
                cells = " | ".join(
                    f"{a:.3f} / {b:.3f} / {c:.3f} / {d:.2f}x" for a, b, c, d in (s[f] for f in FORCES)
                )
                print(f"| {ship_name} | {k:g}x | {name} | {cells} | {s['warmup_s']:.1f} |", flush=True)


if __name__ == "__main__":
    main()
