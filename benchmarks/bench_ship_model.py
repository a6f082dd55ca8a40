"""The model-based filter (``ekf.ship_model``, issue 21) and the noise-tuning objectives, without ground truth.

For each ship (conf/ship/{kass,kvlcc2,kvlcc2_l7,gunnerus}.yaml) and sensor noise k x the realistic sigmas: the
10/10 zigzag (1200 s, 10 Hz) trains, the 20/20 tests. ``pine identify`` (RTS labels, empirical prior) runs on
the 10/10 with those sensors; then the forward EKF on the 20/20:

- ``model-free``: conf/ekf/default.yaml (the paper's filter);
- ``model Y,N``: the default ``ekf.ship_model`` form (``forces=[Y, N]``) on the identified ship, ``q_scale``
  chosen by innovation likelihood on the 10/10 (``select=nll``);
- ``model X,Y,N``: the same with the identified surge force too;
- ``true model``: the ship's own MMG (``source=ship``), the ceiling;
- with ``--tune``: the model-free filter with Q tuned on the 10/10 (``ekf.tune.mode=auto``, 40 trials) by the
  innovation NLL and by the 10 s prediction error (``ekf.tune.objective=prediction``), and by EM on the RTS
  smoother (``ekf.tune.mode=em``), with the tuning's wall time.

R^2 X / Y / N on the 20/20's rows past every filter's warm-up (``EKFResult.valid`` of each, the same rows for
all), and the chosen q_scale.
Usage: python benchmarks/bench_ship_model.py [--ships kass,kvlcc2] [--noise 1,3] [--tune]
"""

from __future__ import annotations

import argparse
import logging
import tempfile
from pathlib import Path

import numpy as np
from hydra.utils import instantiate
from omegaconf import OmegaConf

from pine.config import compose, load_option
from pine.config.stages import stage_named
from pine.ekf import resolve, run_ekf
from pine.ekf.tune import auto_tune, select_ship_model
from pine.metrics import r2_score
from pine.runtime import run_stage
from pine.schema import FORCES
from pine.simulator import simulate_dataset

SHIPS = ("kass", "kvlcc2", "kvlcc2_l7", "gunnerus")
SIGMAS = ("position_m", "speed_m_s", "heading_deg", "rot_deg_s")


def run_of(ship, maneuver: str, k: float):
    sc = load_option("sensors", "realistic")
    for key in SIGMAS:
        sc[key] = float(sc[key]) * k
    table, meta, _, _ = simulate_dataset(
        ship, instantiate(load_option("maneuver", maneuver)), instantiate(sc), {"dt": 0.1}
    )
    return table, meta


def identified(name: str, k: float, work: Path) -> Path:
    sc = load_option("sensors", "realistic")
    overrides = [
        f"ship={name}",
        "sensors=realistic",
        "figures=false",
        f"tracking.uri=sqlite:///{work / 'db'}",
    ]
    overrides += [f"sensors.{key}={float(sc[key]) * k:g}" for key in SIGMAS]
    run_stage(stage_named("identify"), compose("identify", overrides), work / "identify")
    return work / "identify" / "ship" / "identified.yaml"


def r2(test, res, rows) -> str:
    return " / ".join(f"{r2_score(test[f].to_numpy()[rows], res.forces[f][rows]):.3f}" for f in FORCES)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", default=",".join(SHIPS))
    ap.add_argument("--noise", default="1,3")
    ap.add_argument("--tune", action="store_true", help="also the model-free filter with Q tuned both ways")
    args = ap.parse_args()
    logging.disable(logging.WARNING)
    base = OmegaConf.to_container(load_option("ekf", "default"))
    base.pop("defaults", None)
    cols = ["model-free", "model Y,N", "model X,Y,N", "true model"] + (
        ["tuned: innovation", "tuned: prediction 10 s", "tuned: EM"] if args.tune else []
    )
    tail = " | q_scale Y,N / X,Y,N |" + (
        " tuning wall s: innovation / prediction / EM |" if args.tune else ""
    )
    print("| ship | noise | " + " | ".join(cols) + tail)
    print("|---|---|" + "---|" * (len(cols) + 1 + args.tune))
    for name in args.ships.split(","):
        ship = instantiate(load_option("ship", name))
        for k in (float(v) for v in args.noise.split(",")):
            train, meta_train = run_of(ship, "zigzag_10_10", k)
            test, meta_test = run_of(ship, "zigzag_20_20", k)
            sig_train, sig_test = meta_train.get("sensor_sigmas"), meta_test.get("sensor_sigmas")
            chosen = []
            with tempfile.TemporaryDirectory() as tmp:
                path = identified(name, k, Path(tmp))
                variants = [
                    base,
                    {**base, "ship_model": {"source": "file", "path": str(path)}},
                    {**base, "ship_model": {"source": "file", "path": str(path), "forces": ["X", "Y", "N"]}},
                    {**base, "ship_model": {"source": "ship", "forces": ["X", "Y", "N"]}},
                ]
                results = []
                for i, cfg in enumerate(variants):
                    s, metrics = select_ship_model(train, resolve(cfg, ship, sig_train))
                    if i in (1, 2):
                        chosen.append(f"{metrics['ekf/ship_model/q_scale']:g}")
                    results.append(run_ekf(test, s.for_sensors(sig_test), progress=False))
            walls = []
            if args.tune:
                for mode, objective in (("auto", "innovation"), ("auto", "prediction"), ("em", "innovation")):
                    tune = {**base["tune"], "mode": mode, "objective": objective, "timeout_s": 600.0}
                    s, metrics = auto_tune(train, resolve({**base, "tune": tune}, ship, sig_train))
                    walls.append(f"{metrics['ekf/tune/wall_s']:.1f}")
                    results.append(run_ekf(test, s.for_sensors(sig_test), progress=False))
            rows = np.logical_and.reduce([res.valid for res in results])  # past every filter's warm-up
            cells = [r2(test, res, rows) for res in results]
            line = f"| {name} | {k:g}x | " + " | ".join(cells) + f" | {' / '.join(chosen)} |"
            print(line + (f" {' / '.join(walls)} |" if args.tune else ""), flush=True)


if __name__ == "__main__":
    main()
