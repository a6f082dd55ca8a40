"""Cross-ship benchmark: one default config, four ships from a 7 m model to a 320 m tanker, no per-ship tuning.

Ships (conf/ship/): the KASS-proxy (164 m), KVLCC2 full scale (320 m), the KVLCC2 L7 model (7 m) and the
Gunnerus-proxy (29 m). Maneuvers: 10/10 and 20/20 zigzags and a 35 deg turning circle (the maneuver configs'
1200 s, dt 0.1 s). Sensors: ideal, and "realistic" per platform (README "Cross-ship benchmark"): a ship at sea
carries the sea-going sensors (sensors=realistic), the model in a basin optical tracking (sensors=realistic_tank).

Rows: forward EKF and EKF + RTS (``pine ekf``'s library path: the stage config composed with only ship, maneuver
and sensors chosen, so the EKF is conf/ekf/default.yaml), and PINE(L_p+L_d) of the recommended experiment
(``pine simulation-study experiment=sim_recommended`` for ideal sensors, ``experiment=sim_realistic`` for
realistic ones: trained on the 10/10, tested on the 20/20, its forward-EKF labels from the same default EKF),
R^2 against the simulator's exact forces.

Usage: .venv/bin/python benchmarks/bench_cross_ship.py [--ships kass,kvlcc2,...] [--no-pine] [--epochs E]
       [--duration S] [--tune]      (--tune: ekf.tune.mode=auto everywhere, for the default decision)
The table is printed as Markdown (the README's "Cross-ship benchmark" table).
"""

from __future__ import annotations

import argparse
import logging
import time

from hydra.core.global_hydra import GlobalHydra

from pine.config import compose
from pine.metrics import force_metrics
from pine.schema import FORCES

SHIPS = ("kass", "kvlcc2", "kvlcc2_l7", "gunnerus")
MANEUVERS = ("zigzag_10_10", "zigzag_20_20", "turning_35")
# realistic sensors by platform: instruments do not scale with the hull (README "Cross-ship benchmark")
REALISTIC = {"kvlcc2_l7": "realistic_tank"}
PINE_EXPERIMENT = {"ideal": "sim_recommended", "realistic": "sim_realistic"}


def sensors_of(ship: str, kind: str) -> str:
    """The sensors option of ``kind`` (ideal | realistic) for a ship's platform."""
    return "ideal" if kind == "ideal" else REALISTIC.get(ship, "realistic")


def _compose(name: str, overrides: list[str]):
    GlobalHydra.instance().clear()
    try:
        return compose(name, overrides)
    finally:
        GlobalHydra.instance().clear()


def ekf_case(ship: str, maneuver: str, kind: str, extra: list[str] = ()) -> dict[str, float]:
    """Forward EKF and RTS R^2 per force (``ekf/<F>/r2``, ``rts/<F>/r2``) of one simulated run."""
    from pine.ekf import run_ekf
    from pine.ekf.tune import auto_tune
    from pine.simulated import load_dataset, truth_of

    cfg = _compose(
        "ekf",
        [
            f"ship={ship}",
            f"maneuver={maneuver}",
            f"sensors={sensors_of(ship, kind)}",
            "ekf.smoother=rts",
            *extra,
        ],
    )
    table, meta, ship_obj, _ = load_dataset(cfg)
    sigmas = meta.get("sensor_sigmas")
    ekf_cfg, _ = auto_tune(table, ship_obj, cfg.ekf, sigmas)
    res = run_ekf(table, ekf_cfg)
    truth = truth_of(table)
    return {**force_metrics(truth, res.forces, "ekf"), **force_metrics(truth, res.smoothed_forces, "rts")}


def pine_case(ship: str, kind: str, extra: list[str] = ()) -> dict[str, float]:
    """PINE(L_p+L_d) of the recommended experiment: 10/10 train -> 20/20 test R^2 (``pine/<F>/r2``)."""
    from pine.model import train_model
    from pine.simulated import prepare_simulation

    over = [f"ship={ship}", f"experiment={PINE_EXPERIMENT[kind]}", *extra]
    if kind == "realistic":
        over.append(f"sensors={sensors_of(ship, kind)}")
    cfg = _compose("simulation", over)
    data = prepare_simulation(cfg)
    fit = train_model(cfg, data, "pine_lp_ld", log_to_mlflow=False)
    truth = {f: data.test[f].to_numpy() for f in FORCES}
    return force_metrics(truth, fit.model.predict(data.test, "test run"), "pine")


def fmt(metrics: dict, prefix: str) -> str:
    return " / ".join(f"{metrics[f'{prefix}/{f}/r2']:.4f}" for f in FORCES)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--ships", default=",".join(SHIPS))
    ap.add_argument("--no-pine", action="store_true")
    ap.add_argument("--epochs", type=int, default=None, help="PINE epochs (default: the experiment's 3000)")
    ap.add_argument("--duration", type=float, default=None, help="maneuver duration [s] (default 1200)")
    ap.add_argument("--tune", action="store_true", help="ekf.tune.mode=auto (the tuning option, not default)")
    args = ap.parse_args()
    logging.getLogger("pine").setLevel(logging.WARNING)
    ships = [s for s in args.ships.split(",") if s]
    extra = ["ekf.tune.mode=auto"] if args.tune else []
    sim_extra = [f"maneuver.duration={args.duration}"] if args.duration else []
    print("| ship | maneuver | sensors | forward EKF X / Y / N | EKF + RTS X / Y / N |")
    print("|---|---|---|---|---|")
    t0 = time.perf_counter()
    for ship in ships:
        for kind in ("ideal", "realistic"):
            for man in MANEUVERS:
                m = ekf_case(ship, man, kind, [*extra, *sim_extra])
                print(f"| {ship} | {man} | {sensors_of(ship, kind)} | {fmt(m, 'ekf')} | {fmt(m, 'rts')} |")
    print(f"\n(EKF rows: {time.perf_counter() - t0:.0f} s)\n")
    if args.no_pine:
        return
    print("| ship | sensors | experiment | PINE(L_p+L_d) 20/20 X / Y / N | time |")
    print("|---|---|---|---|---|")
    over = [*extra]
    if args.epochs:
        over.append(f"trainer.epochs={args.epochs}")
    if args.duration:
        over += [f"train_maneuver.duration={args.duration}", f"test_maneuver.duration={args.duration}"]
    for ship in ships:
        for kind in ("ideal", "realistic"):
            t1 = time.perf_counter()
            m = pine_case(ship, kind, over)
            print(
                f"| {ship} | {sensors_of(ship, kind)} | {PINE_EXPERIMENT[kind]} | {fmt(m, 'pine')} "
                f"| {time.perf_counter() - t1:.0f} s |"
            )


if __name__ == "__main__":
    main()
