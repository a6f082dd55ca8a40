"""Served model under load (issue 12): a registered PINE served by ``mlflow models serve`` on 127.0.0.1 (the
README's command: ``--env-manager local``), ``--requests`` POSTs per client from 1, 4 and 16 concurrent clients
(one keep-alive connection each, bounded by ``--max-s`` per level), ``pine.deploy.serve.load``.

Reports per concurrency: requests answered, HTTP errors, requests/s, latency p50 / p99 / max per request.
The request: ``--rows`` rows of the states schema (t, u, v, r, x, y, psi), validated and answered in full.
Model: the paper's 5 x 15 tanh PINE of bench_estimate.py, registered in a temporary MLflow store by pine export.
Usage: python benchmarks/bench_serve.py [--requests 200] [--rows 10] [--workers 1] [--max-s 60]
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path

import numpy as np
import pandas as pd

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--requests", type=int, default=200, help="per client and concurrency level")
    ap.add_argument("--rows", type=int, default=10)
    ap.add_argument(
        "--workers", type=int, default=1, help="mlflow models serve -w (the README: its default, 1)"
    )
    ap.add_argument("--max-s", type=float, default=60.0, help="time bound of each concurrency level [s]")
    ap.add_argument("--clients", default="1,4,16")
    args = ap.parse_args()
    from bench_estimate import build_model

    from pine.config import compose
    from pine.deploy.serve import ServedModel, invocation, load, post
    from pine.stages.export import run as export
    from pine.stages.report import reported

    export = reported(export)

    model, _ = build_model()
    with tempfile.TemporaryDirectory(prefix="pine-bench-serve-") as tmp:
        root = Path(tmp)
        model.save(root / "model")
        uri = f"sqlite:///{root / 'mlruns' / 'mlflow.db'}"
        export(
            compose("export", [f"source.path={root / 'model'}", f"tracking.uri={uri}", "verify=false"]),
            root / "export",
        )
        n = args.rows
        t = np.arange(n) * 0.1
        body = invocation(
            pd.DataFrame(
                {"t": t, "u": 7.9, "v": 0.1, "r": 0.001, "x": 7.9 * t, "y": 0.01 * t, "psi": 0.1 + 0.001 * t}
            )
        )
        print(f"machine: {os.cpu_count()} CPUs, load average {os.getloadavg()[0]:.2f} (1 min) at start")
        with ServedModel("models:/pine-kass@champion", uri, workers=args.workers) as url:
            code, answer = post(url, body)
            assert code == 200 and len(answer["predictions"]) == n, answer
            load(url, body, clients=1, requests=20, max_s=10)  # warm-up
            print(f"mlflow models serve -w {args.workers} on {url}, requests of {n} rows (states schema):")
            print("   clients   requests   errors    req/s    p50 ms    p99 ms    max ms")
            for clients in (int(c) for c in args.clients.split(",")):
                r = load(url, body, clients=clients, requests=args.requests, max_s=args.max_s)
                print(
                    f"   {clients:7d} {r['requests']:10d} {r['errors']:8d} {r['rps']:8.1f} {r['p50_ms']:9.2f} "
                    f"{r['p99_ms']:9.2f} {r['max_ms']:9.2f}"
                )
    print(f"load average at end: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()
