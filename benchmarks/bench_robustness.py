"""The robustness matrix of real-time PINE (issue 21): ships x sensor noise x sample rate x estimator.

Each cell is one ``pine lag-study`` (``pine.runtime.run_stage`` with overrides: the 10/10 zigzag trains, the 20/20
tests, experiment ``sim_realtime``, lags 0 and 5 s), which gives the forward EKF, the fixed-lag smoother (5 s),
causal PINE, 5 s PINE and the batch RTS smoother on the samples every one of them has; plus offline PINE (the
``sim_realistic`` recipe: a pointwise model on zero-phase smoothed states, trained with ``train_model`` on the same
simulation, scored on all its test samples). Noise: the sigmas of ``conf/sensors/realistic.yaml`` times 0.5, 1,
2, 3. Rates: 10 Hz (``simulator.dt=0.1``) and 1 Hz (``simulator.dt=1``, the window sampled every 1 s).
Reported per cell and estimator: R^2 of X / Y / N and the coverage of the nominal 95 % band. The model-based
filter (``ekf.ship_model``, pine.ekf.hull): ``pine identify`` on the cell's own 10/10 (its sensors and rate, RTS
labels, empirical prior), then the same lag study with ``ekf.ship_model.source=file`` on that identified ship:
its forward filter ("model-based EKF") and causal PINE on it ("PINE causal, model-based"); ``--no-model`` skips it.

Usage:
python benchmarks/bench_robustness.py --quick                       # kass, noise 1x and 3x, 10 Hz, short runs
python benchmarks/bench_robustness.py --ships kass,kvlcc2 --noise 1,3 --rates 10
python benchmarks/bench_robustness.py                               # the whole matrix (slow on 2 cores)
python benchmarks/bench_robustness.py --no-model --override ekf.tune.mode=em   # every cell with EM-tuned Q
"""

from __future__ import annotations

import argparse
import logging
import tempfile
import time
from pathlib import Path

import numpy as np

SHIPS = ("kass", "kvlcc2", "kvlcc2_l7", "gunnerus")
NOISE = (0.5, 1.0, 2.0, 3.0)
RATES = (10.0, 1.0)
REALISTIC = ("position_m", "speed_m_s", "heading_deg", "rot_deg_s")
SIGMAS: dict[str, float] = {}  # the realistic sigmas, read once (main)
ESTIMATORS = {  # column -> the lag study's metric prefix
    "forward EKF": "ekf",
    "fixed-lag 5 s": "fixed_lag/lag_5",
    "PINE causal": "pine/lag_0",
    "PINE 5 s": "pine/lag_5",
    "RTS": "rts",
    "PINE offline": "offline",
    "model-based EKF": "model/ekf",
    "PINE causal, model-based": "model/pine/lag_0",
}


def realistic_sigmas() -> dict[str, float]:
    """The sigmas of conf/sensors/realistic.yaml (the lag study's sensors, through sim_realtime)."""
    from pine.config import compose

    sensors = compose("lag_study", []).sensors
    assert sensors.name == "realistic", sensors.name
    return {k: float(sensors[k]) for k in REALISTIC}


def cell_overrides(ship: str, noise: float, rate_hz: float, train_s: float, test_s: float) -> list[str]:
    """The overrides of one cell, shared by the lag study and the offline model."""
    dt = 1.0 / rate_hz
    step = max(0.5, dt)
    out = [
        f"ship={ship}",
        f"simulator.dt={dt:g}",
        f"model.window_step_s={step:g}",
        f"model.window_s={max(2.0, 2 * step):g}",
        f"train_maneuver.duration={train_s:g}",
        f"test_maneuver.duration={test_s:g}",
    ]
    return out + [f"sensors.{k}={v * noise:g}" for k, v in SIGMAS.items()]


def lag_study(overrides: list[str], work: Path) -> dict:
    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    cfg = compose(
        "lag_study",
        [*overrides, "lags_s=[0,5]", "figures=false", f"tracking.uri=sqlite:///{work / 'mlflow.db'}"],
    )
    return run_stage(stage_named("lag_study"), cfg, work / "lag_study")


def offline_pine(overrides: list[str]) -> dict:
    """Offline PINE (experiment sim_realistic: zero-phase smoothed states in, the future used) on the cell's
    simulation: R^2 and coverage on every test sample it estimates."""
    from pine import tradeoff
    from pine.config import compose
    from pine.model import train_model
    from pine.simulated import prepare_simulation

    drop = ("model.window_step_s", "model.window_s")
    cfg = compose(
        "simulation", ["experiment=sim_realistic", *(o for o in overrides if not o.startswith(drop))]
    )
    data = prepare_simulation(cfg)
    model = train_model(cfg, data, log_to_mlflow=False).model
    est = model.predict(data.test, "test run")
    truth = tradeoff.truth_of(data.test)
    rows = tradeoff.common_rows(truth, [est])
    return tradeoff.score(truth, est, rows, "offline")


def identified_ship(ship: str, noise: float, rate_hz: float, train_s: float, work: Path) -> Path:
    """``pine identify`` on the cell's 10/10 (its sensors and rate): the path of the identified ship YAML."""
    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    overrides = [
        f"ship={ship}",
        f"simulator.dt={1.0 / rate_hz:g}",
        f"maneuver.duration={train_s:g}",
        "sensors=realistic",
        *(f"sensors.{k}={v * noise:g}" for k, v in SIGMAS.items()),
        "figures=false",
        f"tracking.uri=sqlite:///{work / 'mlflow.db'}",
    ]
    run_stage(stage_named("identify"), compose("identify", overrides), work / "identify")
    return work / "identify" / "ship" / "identified.yaml"


def cell(
    ship: str, noise: float, rate_hz: float, train_s: float, test_s: float, with_model: bool, extra=()
) -> dict:
    overrides = cell_overrides(ship, noise, rate_hz, train_s, test_s) + list(extra)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        metrics = lag_study(overrides, Path(tmp))
        if with_model:
            path = identified_ship(ship, noise, rate_hz, train_s, Path(tmp))
            based = lag_study(
                [*overrides, "ekf.ship_model.source=file", f"ekf.ship_model.path={path}"], Path(tmp) / "model"
            )
            metrics.update({f"model/{k}": v for k, v in based.items()})
    metrics.update(offline_pine(overrides))
    metrics["wall_s"] = time.perf_counter() - t0
    return metrics


def fmt(metrics: dict, prefix: str, what: str) -> str:
    vals = [metrics.get(f"{prefix}/{f}/{what}") for f in ("X", "Y", "N")]
    if any(v is None or not np.isfinite(v) for v in vals):
        return "–"
    return " / ".join(f"{v:.3f}" for v in vals)


def table(results: list[tuple[tuple, dict]], what: str) -> str:
    head = "| ship | noise | rate | " + " | ".join(ESTIMATORS) + " |"
    lines = [head, "|" + "---|" * (3 + len(ESTIMATORS))]
    for (ship, noise, rate), m in results:
        cells = " | ".join(fmt(m, p, what) for p in ESTIMATORS.values())
        lines.append(f"| {ship} | {noise:g}x | {rate:g} Hz | {cells} |")
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="kass, noise 1x and 3x, 10 Hz, 120 s / 120 s runs")
    ap.add_argument("--ships", default=",".join(SHIPS))
    ap.add_argument("--noise", default=",".join(f"{v:g}" for v in NOISE))
    ap.add_argument("--rates", default=",".join(f"{v:g}" for v in RATES), help="sample rates [Hz]")
    ap.add_argument("--train-s", type=float, default=None, help="10/10 duration [s] (default: the config's)")
    ap.add_argument("--test-s", type=float, default=None, help="20/20 duration [s] (default: the config's)")
    ap.add_argument("--out", default=None, help="write the tables to this markdown file")
    ap.add_argument("--no-model", action="store_true", help="leave out the model-based filter")
    ap.add_argument(
        "--override",
        action="append",
        default=[],
        help="a config override for every cell's stages, e.g. ekf.tune.mode=em (repeatable)",
    )
    args = ap.parse_args()
    logging.disable(logging.INFO)
    ships, noise, rates = args.ships.split(","), [float(v) for v in args.noise.split(",")], args.rates
    rates = [float(v) for v in rates.split(",")]
    train_s, test_s = args.train_s, args.test_s
    if args.quick:
        ships, noise, rates = ["kass"], [1.0, 3.0], [10.0]
        train_s, test_s = train_s or 120.0, test_s or 120.0
    from pine.config import compose

    SIGMAS.update(realistic_sigmas())
    base = compose("lag_study", [])
    train_s = train_s or float(base.train_maneuver.duration)
    test_s = test_s or float(base.test_maneuver.duration)
    results = []
    for ship in ships:
        for k in noise:
            for rate in rates:
                try:
                    m = cell(ship, k, rate, train_s, test_s, not args.no_model, args.override)
                except (
                    Exception,
                    SystemExit,
                ) as exc:  # one failed cell (e.g. a config a rate rules out) is reported
                    print(f"cell {ship} {k:g}x {rate:g} Hz failed: {exc!r}", flush=True)
                    continue
                results.append(((ship, k, rate), m))
                print(f"cell {ship} {k:g}x {rate:g} Hz: {m['wall_s']:.0f} s", flush=True)
    text = (
        f"train 10/10 {train_s:g} s, test 20/20 {test_s:g} s; overrides {args.override or 'none'}\n\n"
        f"R^2 X / Y / N\n\n{table(results, 'r2')}\n\n"
        f"coverage of the nominal 95 % band X / Y / N\n\n{table(results, 'cov95')}\n"
    )
    print(text)
    if args.out:
        Path(args.out).write_text(text)


if __name__ == "__main__":
    main()
