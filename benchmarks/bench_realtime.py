"""Real-time PINE in a stream (issue 14): end-to-end latency per sample at 10 Hz, one estimate per sample.

Models: window models of ``experiment=sim_realtime`` (lag 0 and ``--lag``), trained on the KASS-proxy 10/10 zigzag
with realistic sensors (``train_model``, as ``pine lag-study`` trains them). The 20/20 test run's measured states
are written as NMEA 0183 (``log_from_states`` + ``log_to_nmea``: RMC, HDT, ROT, and RSA / RPM for the rudder and
revolutions the recipe reads, at 10 Hz), assembled into fixes and
pushed one at a time into ``StreamingEstimator``. Timed per fix: ``push_fix`` (frame transform, the in-model online
EKF, the window, the network, the variance head), i.e. the compute between a sample's arrival and its estimate for
t - lag, not the lag itself; wall clock, and the thread's CPU time, which a loaded machine's waits for a core
do not inflate; and end to end as ``pine estimate`` runs the stream (each NMEA line in -> its estimate written and
flushed to a file). The accuracy of the same models: ``pine lag-study`` (README "Real-time PINE").

Target: one estimate per sample at 10 Hz with p99 < 5 ms. ``--ship-model ship``: the window model's filter is the
model-based one (``ekf.ship_model.source=ship``; an identified model costs the same). Usage:
python benchmarks/bench_realtime.py [--lag 5] [--train-s 600] [--test-s 1200] [--backends torch,onnx]
[--ship-model none|ship]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import pandas as pd


def train(lag: float, train_s: float, test_s: float, ship_model: str = "none"):
    from pine.config import compose
    from pine.model import train_model
    from pine.simulated import prepare_simulation

    cfg = compose(
        "simulation",
        [
            "experiment=sim_realtime",
            f"model.lag_s={lag}",
            f"train_maneuver.duration={train_s}",
            f"test_maneuver.duration={test_s}",
            f"ekf.ship_model.source={ship_model}",
        ],
    )
    data = prepare_simulation(cfg)
    return train_model(cfg, data, log_to_mlflow=False).model, data.test


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--lag", type=float, default=5.0)
    ap.add_argument("--train-s", type=float, default=600.0)
    ap.add_argument("--test-s", type=float, default=1200.0)
    ap.add_argument("--backends", default="torch,onnx")
    ap.add_argument(
        "--ship-model",
        default="none",
        choices=("none", "ship"),
        help="the window model's in-model filter: model-free, or model-based on the ship's MMG (ekf.ship_model)",
    )
    args = ap.parse_args()
    import torch

    torch.set_num_threads(1)
    from pine.deploy.frame import FrameSpec, log_from_states
    from pine.deploy.onnx_export import export_onnx
    from pine.deploy.streaming import StreamingEstimator
    from pine.deploy.writers import EstimateWriter
    from pine.ekf.model import start_samples
    from pine.model.window import measured
    from pine.voyage.nmea import NmeaAssembler, log_to_nmea

    print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (1 min) at start")
    for lag in sorted({0.0, float(args.lag)}):
        model, test = train(lag, args.train_s, args.test_s, args.ship_model)
        # the states and the channels the model reads beyond them (delta, n -> RSA, RPM sentences)
        log = log_from_states(pd.DataFrame({c: measured(test, c) for c in model.spec.columns}))
        lines = log_to_nmea(log)
        fixes = list(NmeaAssembler().feed_many(lines))
        onnx_path = export_onnx(model, Path(tempfile.mkdtemp()) / "model.onnx")
        print(
            f"\nlag {lag:g} s: window {model.spec.window_s:g} s every {model.spec.step_s:g} s, "
            f"inputs {model.spec.inputs}, {len(model.spec.names)} features, net {model.net_cfg}, "
            f"ekf.ship_model.source={args.ship_model}; "
            f"{len(fixes)} fixes at {1 / model.spec.dt:g} Hz"
        )
        for backend in args.backends.split(","):
            est = StreamingEstimator(
                model, FrameSpec(origin="first"), dt=model.spec.dt, backend=backend, onnx_path=str(onnx_path)
            )
            per_fix, cpu, counts = [], [], []
            for f in fixes:
                c0, t0 = time.thread_time(), time.perf_counter()
                out = est.push_fix(f)
                per_fix.append(time.perf_counter() - t0)
                cpu.append(time.thread_time() - c0)
                counts.append(len(out))
            start = start_samples(
                np.array([float(f.time) for f in fixes]), model.spec.filter_settings["init"]
            )
            warm = start + 1 + model.spec.k_lag  # the filter's start
            lat, lat_cpu = np.array(per_fix[warm:]) * 1e3, np.array(cpu[warm:]) * 1e3
            one_each = bool(np.all(np.array(counts[warm:]) == 1))
            # end to end as pine estimate runs it: each NMEA line in -> its estimate written and flushed
            with_std = model.uncertainty is not None  # as pine estimate writes the band beside each estimate
            with (
                tempfile.TemporaryDirectory() as tmp,
                EstimateWriter("csv", Path(tmp) / "e.csv", with_std=with_std) as writer,
            ):
                stream = StreamingEstimator(
                    model,
                    FrameSpec(origin="first"),
                    dt=model.spec.dt,
                    backend=backend,
                    onnx_path=str(onnx_path),
                    on_estimate=writer.write,
                )
                for _ in stream.estimates(lines, NmeaAssembler()):
                    pass
            e2e = stream.stats.summary()
            print(
                f"   {backend:>5}: fix -> estimate median {np.median(lat):.3f} ms, p99 {np.percentile(lat, 99):.3f} ms, "
                f"max {lat.max():.3f} ms over {len(lat)} samples; one estimate per sample: {one_each}; "
                f"{est.stats.estimates} estimates of {len(fixes)} fixes  (target p99 < 5 ms)\n"
                f"          the thread's CPU time per fix (without the waits of a loaded machine): median "
                f"{np.median(lat_cpu):.3f} ms, p99 {np.percentile(lat_cpu, 99):.3f} ms, max {lat_cpu.max():.3f} ms\n"
                f"          end to end (line in -> estimate written and flushed, pine estimate's path): p50 "
                f"{e2e['latency_ms_median']:.3f} ms, p99 {e2e['latency_ms_p99']:.3f} ms, max {e2e['latency_ms_max']:.3f} "
                f"ms over {stream.stats.latency.n} estimates"
            )
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
