"""A 4-job ablation multirun (`pine simulation-study -m loss.lambda_d=0,1 seed=0,1`) with Hydra's basic launcher
(one job after the other) and with hydra/launcher=joblib on 2 workers, back to back: wall times and speed-up.

    .venv/bin/python benchmarks/bench_multirun.py             # the default simulation study per job
    .venv/bin/python benchmarks/bench_multirun.py --quick     # shrunk jobs (short maneuvers, 300 epochs)
    .venv/bin/python benchmarks/bench_multirun.py --workers 4 # hydra.launcher.n_jobs

Each launcher gets a fresh MLflow store under --dir; the script checks that the four jobs nest under one parent.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
QUICK = ["train_maneuver.duration=300", "test_maneuver.duration=300", "trainer.epochs=300", "figures=false"]


def sweep(d: Path, launcher: list[str], extra: list[str]) -> float:
    uri = f"sqlite:///{d / 'mlruns' / 'mlflow.db'}"
    cmd = [
        sys.executable,
        "-m",
        "pine.cli",
        "simulation-study",
        "-m",
        "loss.lambda_d=0,1",
        "seed=0,1",
        *extra,
    ]
    cmd += [*launcher, f"hydra.sweep.dir={d / 'sweep'}", f"tracking.uri={uri}", "log_models=false"]
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MLFLOW_DISABLE_TELEMETRY": "true"}
    t0 = time.perf_counter()
    with open(d / "log.txt", "w") as log:
        rc = subprocess.run(cmd, cwd=ROOT, env=env, stdout=log, stderr=subprocess.STDOUT).returncode
    wall = time.perf_counter() - t0
    if rc:
        raise SystemExit(f"{launcher or 'basic'}: exit code {rc}; see {d / 'log.txt'}")
    import mlflow

    runs = mlflow.MlflowClient(tracking_uri=uri).search_runs(
        [mlflow.MlflowClient(tracking_uri=uri).get_experiment_by_name("pine-simulation").experiment_id]
    )
    parents = [r for r in runs if r.data.tags.get("pine.role") == "sweep"]
    jobs = [r for r in runs if parents and r.data.tags.get("mlflow.parentRunId") == parents[0].info.run_id]
    assert len(parents) == 1 and len(jobs) == 4, (len(parents), len(jobs))
    return wall


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument(
        "--dir", type=Path, default=Path("/tmp/pine-bench-multirun") / time.strftime("%Y%m%d-%H%M%S")
    )
    args = ap.parse_args()
    extra = QUICK if args.quick else []
    load0 = os.getloadavg()[0]
    walls = {}
    for name, launcher in (
        ("basic", []),
        ("joblib", ["hydra/launcher=joblib", f"hydra.launcher.n_jobs={args.workers}"]),
    ):
        d = (args.dir / name).resolve()
        d.mkdir(parents=True, exist_ok=True)
        walls[name] = sweep(d, launcher, extra)
    print(
        f"bench_multirun: 4-job ablation (loss.lambda_d=0,1 x seed=0,1){' --quick' if args.quick else ''}, "
        f"{os.cpu_count()} CPUs"
    )
    print(f"  basic launcher (sequential)     {walls['basic']:7.1f} s")
    print(f"  joblib launcher, {args.workers} workers      {walls['joblib']:7.1f} s")
    print(f"  speed-up                        {walls['basic'] / walls['joblib']:7.2f}x")
    print(f"  load average before {load0:.2f}, after {os.getloadavg()[0]:.2f} (1 min); runs in {args.dir}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
