"""Soak of the real-time path (issue 12): a long synthetic 1 Hz log replayed over UDP on 127.0.0.1 at 50x by the
replay tool (a separate process) into the stream of ``pine estimate`` (``pine.deploy.soak.run_soak``).

Reports: hours of log streamed, wall time, lines sent / read / accounted for, estimates, end-to-end latency
(datagram received -> estimate flushed to a file) p50 / p99 / max, RSS at start and end and the memory growth
in MB per hour of log (slope over the last two thirds of the run). Targets: latency p99 < 5 ms; memory flat.

Model: a real 1 Hz PINE with a one-sample history window (the linear body-frame recipe of sim_recommended),
fitted briefly on a KASS-proxy 10/10 zigzag sampled at 1 s (the weights do not change the cost).
Usage: python benchmarks/bench_soak.py [--quick] [--seconds 240] [--speed 50] [--backend onnx|torch]
(240 s at 50x = 3.3 h of log; --quick: 30 s, 25 min of log; ``make test`` runs a 3 s version as
tests/test_deploy_soak.py, which checks that nothing is lost; the flat memory is checked here, where the log is long
enough for a slope).
Checks (exit 1 when one fails): no line lost, memory growth < 5 MB per hour of log, latency p99 < 5 ms.
"""

from __future__ import annotations

import argparse
import os
import tempfile

from checks import check, finish

MAX_GROWTH_MB_PER_LOG_HOUR = 5.0  # a month at sea (720 h) would then stay below 3.6 GB: flat, not leaking


def build_model():
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.config import compose
    from pine.data import chronological_split
    from pine.model import fit_pine
    from pine.simulator import simulate_dataset

    cfg = compose(
        "simulation", ["experiment=sim_recommended", "train_maneuver.duration=600", "simulator.dt=1.0"]
    )
    ship = instantiate(cfg.ship)
    table, _, _, _ = simulate_dataset(
        ship, instantiate(cfg.train_maneuver), instantiate(cfg.sensors), OmegaConf.to_container(cfg.simulator)
    )
    train, val = chronological_split(table, 0.75)
    loss = {"lambda_d": 0.0, "lambda_p": 1.0}
    return fit_pine(
        train, val, ship, cfg.model, loss, {"epochs": 50, "val_every": 50}, cfg.physics, log_to_mlflow=False
    ).model


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument(
        "--seconds", type=float, default=240.0, help="replay wall time [s] (log = seconds x speed)"
    )
    ap.add_argument("--quick", action="store_true", help="30 s of replay (25 min of log)")
    ap.add_argument("--speed", type=float, default=50.0)
    ap.add_argument("--backend", default="onnx", choices=["onnx", "torch"])
    args = ap.parse_args()
    if args.quick:
        args.seconds = min(args.seconds, 30.0)
    import torch

    torch.set_num_threads(1)
    from pine.deploy.frame import FrameSpec
    from pine.deploy.soak import run_soak

    model = build_model()
    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (1 min) at start")
    with tempfile.TemporaryDirectory(prefix="pine-bench-soak-") as tmp:
        r = run_soak(
            model,
            FrameSpec(origin="first"),
            seconds=args.seconds,
            speed=args.speed,
            backend=args.backend,
            workdir=tmp,
        )
    print(
        f"soak ({args.backend}): {r['log_hours']:.2f} h of 1 Hz log over UDP at {args.speed:g}x in {r['wall_s']:.0f} s\n"
        f"   lines sent {r['lines_sent']}, read {r['lines']}, accounted for {r['accounted']} (bad {r['bad_total']}); "
        f"fixes {r['fixes']}, estimates {r['stream/estimates']}, gaps {r['stream/gaps']}\n"
        f"   latency, datagram received -> estimate flushed: p50 {r['stream/latency_ms_median']:.3f} ms, "
        f"p99 {r['stream/latency_ms_p99']:.3f} ms, max {r['stream/latency_ms_max']:.3f} ms  (target p99 < 5 ms)\n"
        f"   model step p50 {r['stream/step_ms_median']:.3f} ms, p99 {r['stream/step_ms_p99']:.3f} ms\n"
        f"   memory: RSS {r['rss_mb_start']:.1f} -> {r['rss_mb_end']:.1f} MB; growth {r['growth_mb_per_log_hour']:.3f} MB "
        f"per hour of log (last two thirds of the run)"
    )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")
    check("every line sent read and accounted for", r["lines"] == r["lines_sent"] == r["accounted"])
    check(
        f"memory flat: growth < {MAX_GROWTH_MB_PER_LOG_HOUR} MB per hour of log",
        r["growth_mb_per_log_hour"] < MAX_GROWTH_MB_PER_LOG_HOUR,
        f"{r['growth_mb_per_log_hour']:.3f}",
    )
    check("latency p99 < 5 ms", r["stream/latency_ms_p99"] < 5.0, f"{r['stream/latency_ms_p99']:.3f} ms")
    finish()


if __name__ == "__main__":
    main()
