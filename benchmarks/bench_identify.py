"""Issue 15 targets: `pine identify` trained on the 10/10 zigzag only (identify.prior=empirical), predicting the
20/20 zigzag and the 35 deg turning circle, for KASS-proxy and KVLCC2, ideal and realistic sensors, and the
estimator comparison: RTS, forward-EKF and PINE labels (PINE trained on the run inside the stage) and the exact
forces as the ceiling. Each (ship, sensors) is one real stage run with ``compare_labels`` (the EKF runs once,
PINE trains once; MLflow in outputs/bench_identify/mlruns).

Prints one row per label source: label R^2, 1st/2nd overshoot error [deg], tactical diameter error [%], the
relative error of Y_v, Y_r, N_v, N_r [%], the identification + prediction wall time [s] of that source (1200 s
at 10 Hz, 200 bootstrap refits, both validation maneuvers), and which targets it meets; then the stage's wall
time. Usage: python benchmarks/bench_identify.py [--quick] [--ships kass,kvlcc2] [--labels rts,ekf,pine,truth]
[--sensors ideal,realistic] [--neural] [extra overrides...]; --quick shortens every run (a check that it
works); --neural adds the neural variant (F = -M_A a + f(u, v, r, delta, n)) trained on the first label source.
--sets: identified from several maneuvers at once (SETS: both 10/10s and both 35 deg turnings; both 10/10s and the
20/20), one stage run each, the held-out maneuvers' table (predictions.csv) with the issue-22 targets.
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

import pandas as pd
from omegaconf import OmegaConf

from pine.config import compose
from pine.config.stages import stage_named
from pine.runtime import run_stage

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ("Y_v", "Y_r", "N_v", "N_r")
# (overshoot [deg], tactical diameter [%], linear coefficients [%] or None) per sensors
TARGETS = {"ideal": (0.5, 5.0, 10.0), "realistic": (1.5, 10.0, None)}


def common(ship: str, sensors: str, labels: str) -> list[str]:
    """The overrides every bench run has: ship, sensors, primary labels, the bench's own store, no figures."""
    return [
        f"ship={ship}",
        f"sensors={sensors}",
        f"identify.labels={labels}",
        f"tracking.uri=sqlite:///{ROOT / 'outputs' / 'bench_identify' / 'mlruns' / 'mlflow.db'}",
        "figures=false",
    ]


def run_case(ship: str, sensors: str, labels: list[str], quick: bool, extra: list[str]) -> dict:
    out = ROOT / "outputs" / "bench_identify" / f"{ship}-{sensors}"
    overrides = [
        *common(ship, sensors, labels[0]),
        f"compare_labels=[{','.join(labels[1:])}]",
    ]
    if quick:
        overrides += [
            "maneuver.duration=300",
            "simulator.dt=0.5",
            "identify.bootstrap=20",
            "trainer.epochs=300",
        ]
        overrides += ["validation.zigzag_20_20.duration=300", "validation.turning_35.duration=400"]
    if sensors == "realistic":  # PINE on smoothed states, as the simulation study's realistic recipe
        smooth = OmegaConf.to_container(OmegaConf.load(ROOT / "conf/experiment/sim_realistic.yaml").smooth)
        overrides.append(f"smooth={_hydra(smooth)}")
    t0 = time.perf_counter()
    metrics = run_stage(stage_named("identify"), compose("identify", [*overrides, *extra]), out)
    return {**metrics, "wall_s": time.perf_counter() - t0}


def _hydra(node) -> str:
    """A mapping as a Hydra override value ({a:{b:1.0}})."""
    if isinstance(node, dict):
        return "{" + ",".join(f"{k}:{_hydra(v)}" for k, v in node.items()) + "}"
    return str(node)


def row(ship: str, sensors: str, labels: str, m: dict) -> str:
    z, tc = "predict/zigzag_20_20/", "predict/turning_35/"
    os1 = m.get(f"{z}overshoot_1_deg/error", float("nan"))
    os2 = m.get(f"{z}overshoot_2_deg/error", float("nan"))
    td = m.get(f"{tc}tactical_diameter_m/error_pct", float("nan"))
    lin = [m.get(f"coef/{c}/rel_error_pct", float("nan")) for c in LINEAR]
    t_os, t_td, t_lin = TARGETS[sensors]
    met = [
        f"overshoots {'met' if max(abs(os1), abs(os2)) <= t_os else 'MISSED'}",
        f"TD {'met' if abs(td) <= t_td else 'MISSED'}",
    ]
    if t_lin is not None and not all(math.isnan(v) for v in lin):  # the neural model has no coefficients
        met.append(f"linear {'met' if max(map(abs, lin)) <= t_lin else 'MISSED'}")
    r2 = "/".join(f"{m.get(f'labels/{f}/r2', 1.0):.2f}" for f in "XYN")  # truth: 1 by definition
    reached = m.get(f"{tc}predicted_fraction", float("nan"))  # < 1: the turn's prediction left 5-300 % of U0
    cells = [
        r2,
        f"{os1:+6.2f}",
        f"{os2:+6.2f}",
        f"{td:+6.1f}",
        f"{reached:.2f}",
        *(f"{v:+6.1f}" for v in lin),
        f"{m.get('fit/lambda', float('nan')):.0e}",
    ]
    seconds = m.get("time/identify_s", m.get("time/train_s", 0.0)) + m["time/predict_s"]  # neural: training
    return (
        f"| {ship} | {sensors} | {labels} | " + " | ".join(cells) + f" | {seconds:.1f} | {', '.join(met)} |"
    )


# issue 22: identified from several maneuvers, the held-out ones predicted (predictions.csv of each stage run)
SETS = {
    "zigzags+turnings": "zigzag_10_10,zigzag_m10_m10,turning_35,turning_m35",
    "zigzags": "zigzag_10_10,zigzag_m10_m10,zigzag_20_20",
}
# per sensors: (overshoot [deg] of the 20/20 from zigzags+turnings, TD and advance [%] of the turning from zigzags)
SET_TARGETS = {"ideal": (0.5, 3.0), "realistic": (1.0, 5.0)}


def run_sets(ships, sensors_list, labels: str, quick: bool, extra: list[str]) -> None:
    """One stage run per (ship, sensors, training set): the leave-out table of its held-out maneuvers, with each
    target met or missed, and the stage's wall time."""
    print("| ship | sensors | trained on | held out | OS1 / OS2 err [deg] | advance / TD err [%] | turn rate err [%] "
          "| heading RMSE [deg] | reached | undetermined it needs | target |")  # fmt: skip
    print("|" + "---|" * 11)
    for ship in ships:
        for sensors in sensors_list:
            for name, maneuvers in SETS.items():
                out = ROOT / "outputs" / "bench_identify" / f"{ship}-{sensors}-{name}"
                overrides = [*common(ship, sensors, labels), f"identify.maneuvers=[{maneuvers}]"]
                if quick:
                    overrides += ["simulator.dt=0.5", "identify.bootstrap=20"]
                t0 = time.perf_counter()
                m = run_stage(stage_named("identify"), compose("identify", [*overrides, *extra]), out)
                wall = time.perf_counter() - t0
                table = pd.read_csv(out / "predictions.csv").set_index("maneuver")
                t_os, t_turn = SET_TARGETS[sensors]
                for held, r in table.iterrows():
                    os_ = (r.overshoot_1_error_deg, r.overshoot_2_error_deg)
                    turn = (r.advance_error_pct, r.tactical_diameter_error_pct)
                    verdict = ""
                    if name == "zigzags+turnings" and held == "zigzag_20_20":
                        verdict = "met" if max(map(abs, os_)) <= t_os else f"MISSED (> {t_os} deg)"
                    if name == "zigzags" and held == "turning_35":
                        ok = max(map(abs, turn)) <= t_turn and r.predicted_fraction == 1.0
                        verdict = "met" if ok else f"MISSED (> {t_turn} % or not completed)"
                    print(
                        f"| {ship} | {sensors} | {name} | {held} | {os_[0]:+.2f} / {os_[1]:+.2f} | "
                        f"{turn[0]:+.1f} / {turn[1]:+.1f} | {r.turn_rate_error_pct:+.1f} | {r.heading_rmse_deg:.2f} "
                        f"| {r.predicted_fraction:.2f} | {r.undetermined_dependence:.0f} | {verdict} |",
                        flush=True,
                    )
                print(f"|   {ship} {sensors} {name}: stage {wall:.1f} s (identify {m['time/identify_s']:.1f} s, "
                      f"EKF {m.get('time/ekf_s', 0):.1f} s, {m['identifiability/undetermined']:.0f} undetermined) |",
                      flush=True)  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
    ap.add_argument(
        "--sets",
        action="store_true",
        help="identify from the issue-22 training sets and print the leave-out table (first label source only)",
    )
    ap.add_argument("--ships", default="kass,kvlcc2")
    ap.add_argument("--sensors", default="ideal,realistic")
    ap.add_argument("--labels", default="rts,ekf,pine,truth")
    ap.add_argument(
        "--neural",
        action="store_true",
        help="also the neural variant (identify.neural.enabled=true) on the first label source: row 'neural-<labels>'",
    )
    ap.add_argument("overrides", nargs="*", help="more config overrides for every stage run")
    args = ap.parse_args()
    if args.sets:
        run_sets(
            args.ships.split(","),
            args.sensors.split(","),
            args.labels.split(",")[0],
            args.quick,
            args.overrides,
        )
        return
    if args.neural:
        args.overrides.append("identify.neural.enabled=true")
    print("| ship | sensors | labels | label R^2 X/Y/N | OS1 err [deg] | OS2 err [deg] | TD err [%] | turn reached | Y_v [%] | Y_r [%] | N_v [%] "
          "| N_r [%] | lambda | identify + predict [s] | targets |")  # fmt: skip
    print("|" + "---|" * 15)
    labels = args.labels.split(",")
    for ship in args.ships.split(","):
        for sensors in args.sensors.split(","):
            m = run_case(ship, sensors, labels, args.quick, args.overrides)
            for i, source in enumerate(labels):
                prefix = "" if i == 0 else f"compare/{source}/"
                own = {k[len(prefix) :]: v for k, v in m.items() if k.startswith(prefix)}
                print(row(ship, sensors, source, own), flush=True)
            if args.neural:
                own = {k[len("neural/") :]: v for k, v in m.items() if k.startswith("neural/")}
                own.update({k: v for k, v in m.items() if k.startswith("labels/")})  # its labels' quality
                print(row(ship, sensors, f"neural-{labels[0]}", own), flush=True)
            print(
                f"|   {ship} {sensors}: stage {m['time/stage_s']:.1f} s (EKF {m.get('time/ekf_s', 0):.1f} s, "
                f"PINE training {m.get('time/pine_train_s', float('nan')):.1f} s) |",
                flush=True,
            )


if __name__ == "__main__":
    main()
