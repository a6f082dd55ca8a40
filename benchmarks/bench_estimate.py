"""Deployment speed: model step latency per sample (real-time path) and batch prediction throughput.

Model: a real PINE of the paper's simulation architecture (5 x 15 tanh, inputs u, v, r, x, y, psi, prime-system
outputs), fitted briefly with fit_pine on a short KASS-proxy 10/10 zigzag (the weights do not change the cost).

1. Step latency: ``StreamingEstimator`` fed one fix at a time from an NMEA stream (``--fixes`` fixes of a
   synthetic 1 Hz log), timing each model step (window -> model.features -> forces), per backend (onnx, torch);
   plus the NMEA line -> fix assembler rate and the whole line -> estimate loop, and the end-to-end latency
   (line in -> estimate written and flushed to a file: p50 / p99 / max, the stream's ``stream/latency_ms_*``).
2. Batch throughput: features (n, 6) float32 -> forces (n, 3) on ``--batch`` samples (default 4,000,000), in
   chunks of ``--chunk`` rows, with onnxruntime and with torch (export_module), ``--threads`` intra-op threads.

Targets (issues 7, 12): step < 1 ms per sample; end-to-end p99 < 5 ms; batch >= 1,000,000 samples/s. Usage:
python benchmarks/bench_estimate.py [--fixes 3000] [--batch 4000000] [--chunk 262144] [--threads 1]
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]


def build_model():
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.config import load_option
    from pine.data import chronological_split
    from pine.model import fit_pine
    from pine.simulator import simulate_dataset

    ship = instantiate(load_option("ship", "kass"))
    man = instantiate(OmegaConf.merge(load_option("maneuver", "zigzag_10_10"), {"duration": 200.0}))
    table, _, _, _ = simulate_dataset(
        ship,
        man,
        instantiate(load_option("sensors", "ideal")),
        OmegaConf.to_container(load_option("simulator", "mmg")),
    )
    train, val = chronological_split(table, 0.75)
    fit = fit_pine(
        train,
        val,
        ship,
        load_option("model", "pine"),
        {"lambda_d": 0.0, "lambda_p": 1.0},
        {"epochs": 20, "val_every": 20},
        log_to_mlflow=False,
    )
    return fit.model, table


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--fixes", type=int, default=3000)
    ap.add_argument("--batch", type=int, default=4_000_000)
    ap.add_argument("--chunk", type=int, default=262_144)
    ap.add_argument("--threads", type=int, default=1)
    args = ap.parse_args()
    import torch

    torch.set_num_threads(args.threads)
    from pine.deploy.frame import FrameSpec
    from pine.deploy.onnx_export import OnnxForces, export_onnx
    from pine.deploy.soak import synthetic_log
    from pine.deploy.streaming import StreamingEstimator
    from pine.deploy.writers import EstimateWriter
    from pine.voyage.nmea import NmeaAssembler, log_to_nmea

    model, table = build_model()
    onnx_path = export_onnx(model, Path(tempfile.mkdtemp()) / "model.onnx")
    print(
        f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (1 min) at start; torch threads {args.threads}"
    )
    print(f"model: {model.net_cfg}, features {model.feature_names}")

    lines = log_to_nmea(synthetic_log(args.fixes))
    t0 = time.perf_counter()
    fixes = list(NmeaAssembler().feed_many(lines))
    t_asm = time.perf_counter() - t0
    print(
        f"\nNMEA assembler: {len(lines)} lines -> {len(fixes)} fixes in {t_asm * 1e3:.1f} ms ({len(lines) / t_asm:,.0f} lines/s, "
        f"{t_asm / len(fixes) * 1e6:.1f} us per fix)"
    )
    print("\n1. real-time step (window -> model.features -> forces), one sample per call:")
    for backend in ("onnx", "torch"):
        est = StreamingEstimator(
            model, FrameSpec(origin="first"), dt=1.0, backend=backend, onnx_path=str(onnx_path)
        )
        for f in fixes[:50]:  # warm-up
            est.push_fix(f)
        est.stats.step.clear()
        t0 = time.perf_counter()
        for f in fixes[50:]:
            est.push_fix(f)
        loop = time.perf_counter() - t0
        s = est.stats.summary()
        print(
            f"   {backend:>5}: model step median {s['step_ms_median'] * 1e3:7.1f} us, p99 {s['step_ms_p99'] * 1e3:7.1f} us, max {s['step_ms_max'] * 1e3:7.1f} us "
            f"| fix -> estimate (frame + step) {loop / (len(fixes) - 50) * 1e6:7.1f} us  (target < 1000 us)"
        )

    print(
        "\n   end to end, each NMEA line in -> its estimate written and flushed to a file (the stream of pine estimate):"
    )
    for backend in ("onnx", "torch"):
        with tempfile.TemporaryDirectory() as tmp, EstimateWriter("csv", Path(tmp) / "e.csv") as writer:
            est = StreamingEstimator(
                model,
                FrameSpec(origin="first"),
                dt=1.0,
                backend=backend,
                onnx_path=str(onnx_path),
                on_estimate=writer.write,
            )
            for _ in est.estimates(lines[:150], NmeaAssembler()):  # warm-up
                pass
            est.stats.latency.clear()
            for _ in est.estimates(lines[150:], NmeaAssembler()):
                pass
        s = est.stats.summary()
        print(
            f"   {backend:>5}: line -> estimate flushed p50 {s['latency_ms_median'] * 1e3:7.1f} us, p99 {s['latency_ms_p99'] * 1e3:7.1f} us, "
            f"max {s['latency_ms_max'] * 1e3:7.1f} us over {est.stats.latency.n} estimates  (target p99 < 5000 us)"
        )

    print(f"\n2. batch prediction, {args.batch:,} samples in chunks of {args.chunk:,}:")
    base = model.features(table)
    rng = np.random.default_rng(0)
    feats = np.ascontiguousarray(
        base[rng.integers(0, len(base), args.batch)]
        * (1 + 0.01 * rng.standard_normal((args.batch, base.shape[1]))),
        dtype=np.float32,
    )
    runners = {"onnxruntime": OnnxForces(onnx_path, threads=args.threads)}
    module = model.export_module()

    def torch_run(x):
        with torch.no_grad():
            return module(torch.from_numpy(x)).numpy()

    runners["torch"] = torch_run
    for name, fn in runners.items():
        fn(feats[: args.chunk])  # warm-up
        best = float("inf")
        for _ in range(3):
            t0 = time.perf_counter()
            for i in range(0, args.batch, args.chunk):
                fn(feats[i : i + args.chunk])
            best = min(best, time.perf_counter() - t0)
        print(
            f"   {name:>11}: {args.batch / best:,.0f} samples/s (best of 3, {best:.2f} s)  (target >= 1,000,000)"
        )
    print(f"\nload average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
