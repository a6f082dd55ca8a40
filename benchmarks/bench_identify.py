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
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

from omegaconf import OmegaConf

from pine.config import compose
from pine.config.stages import stage_named
from pine.runtime import run_stage

ROOT = Path(__file__).resolve().parents[1]
LINEAR = ("Y_v", "Y_r", "N_v", "N_r")
# (overshoot [deg], tactical diameter [%], linear coefficients [%] or None) per sensors
TARGETS = {"ideal": (0.5, 5.0, 10.0), "realistic": (1.5, 10.0, None)}


def run_case(ship: str, sensors: str, labels: list[str], quick: bool, extra: list[str]) -> dict:
    out = ROOT / "outputs" / "bench_identify" / f"{ship}-{sensors}"
    overrides = [
        f"ship={ship}",
        f"sensors={sensors}",
        f"identify.labels={labels[0]}",
        f"compare_labels=[{','.join(labels[1:])}]",
        f"tracking.uri=sqlite:///{ROOT / 'outputs' / 'bench_identify' / 'mlruns' / 'mlflow.db'}",
        "figures=false",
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


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true")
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
