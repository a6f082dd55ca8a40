"""Wall time of the paper grid search (`pine search search=paper_grid`) with N worker processes on one study.

    .venv/bin/python benchmarks/bench_search.py                 # the full grid: 100 trainings x 3000 epochs, 2 workers
    .venv/bin/python benchmarks/bench_search.py --quick         # 8 cells (layers {1,3,5,..} x 15 x tanh/relu): per-training figures
    .venv/bin/python benchmarks/bench_search.py --workers 1 --epochs 1000
    .venv/bin/python benchmarks/bench_search.py --workers 1                                    # packs (search.pack_size=auto)
    .venv/bin/python benchmarks/bench_search.py --workers 1 --threads 2                        # ... on 2 threads (trainer.pack_threads)
    .venv/bin/python benchmarks/bench_search.py --workers 1 --engine autograd --history-every 1 search.pack_size=1  # before packing
    .venv/bin/python benchmarks/bench_search.py --workers 1 search=tpe search.n_trials=60       # TPE + median pruner
    .venv/bin/python benchmarks/bench_search.py --compare A/worker0 B/worker0                  # two runs' tables equal?

Every run uses a fresh SQLite study and MLflow store under --dir (default /tmp/pine-bench-search/<time>), so it
measures a cold search: data preparation (simulation + EKF) once per worker, then the trainings. Prints the
measured wall time, the trainings per worker, the mean training time, the best cell, and the machine load.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

ROOT = Path(__file__).resolve().parents[1]
QUICK_SPACE = (
    "[{name:layers,key:model.hidden_layers,grid:[1,2,3,5]},{name:neurons,key:model.width,grid:[15]},"
    "{name:activation,key:model.activation,grid:[tanh,relu]}]"
)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--quick", action="store_true", help="8 cells instead of the 100 of the paper grid")
    ap.add_argument("--epochs", type=int, default=3000)
    ap.add_argument(
        "--dir", type=Path, default=Path("/tmp/pine-bench-search") / time.strftime("%Y%m%d-%H%M%S")
    )
    ap.add_argument(
        "--engine", default="auto", help="trainer.engine of every trial (autograd: the loop before packing)"
    )
    ap.add_argument("--threads", type=int, default=1, help="trainer.pack_threads of every trial")
    ap.add_argument(
        "--history-every",
        type=int,
        default=10,
        help="trainer.history_every (the search's default 10; 1: every epoch logged, as before)",
    )
    ap.add_argument(
        "--compare",
        nargs=2,
        type=Path,
        help="only compare the search_results.csv of two run dirs (cell by cell)",
    )
    ap.add_argument("extra", nargs="*", help="more Hydra overrides for pine search")
    args = ap.parse_args()
    if args.compare:
        return compare(*args.compare)
    d = args.dir.resolve()
    d.mkdir(parents=True, exist_ok=True)
    step = max(1, args.epochs // 6)
    report = [step * k for k in range(1, 7)] if args.epochs % 6 == 0 else [args.epochs]
    ov = [
        f"search.storage=sqlite:///{d / 'optuna.db'}",
        f"tracking.uri=sqlite:///{d / 'mlruns' / 'mlflow.db'}",
        "search.base_overrides=["
        + ",".join(
            f'"{o}"'
            for o in (
                "experiment=paper_sim",  # the schema's base overrides, with these epochs
                f"trainer.epochs={args.epochs}",
                f"trainer.val_every={step}",
                f"trainer.history_every={args.history_every}",
                f"trainer.engine={args.engine}",
                f"trainer.pack_threads={args.threads}",
            )
        )
        + "]",
        f"search.report_epochs=[{','.join(map(str, report))}]",
        "search.study_name=bench",
        *args.extra,
    ]
    if args.quick:
        ov.append(f"search.space={QUICK_SPACE}")
    env = {**os.environ, "OMP_NUM_THREADS": "1", "MLFLOW_DISABLE_TELEMETRY": "true"}
    load0 = os.getloadavg()
    t0 = time.perf_counter()
    procs = []
    for i in range(args.workers):
        log = open(d / f"worker{i}.log", "w")
        procs.append(
            (
                subprocess.Popen(
                    [sys.executable, "-m", "pine.cli", "search", *ov, f"hydra.run.dir={d / f'worker{i}'}"],
                    cwd=ROOT,
                    env=env,
                    stdout=log,
                    stderr=subprocess.STDOUT,
                ),
                log,
            )
        )
        time.sleep(0.5)
    rcs = [p.wait() for p, _ in procs]
    wall = time.perf_counter() - t0
    load1 = os.getloadavg()
    if any(rcs):
        print(f"worker exit codes {rcs}; see {d}/worker*.log")
        return 1
    metrics = [json.loads((d / f"worker{i}" / "metrics.json").read_text()) for i in range(args.workers)]
    df = pd.read_csv(d / "worker0" / "search_results.csv")
    last = df.sort_values("epochs").groupby("trial").tail(1)
    n = metrics[0]["search/trainings"]
    what = "quick 8-cell grid" if args.quick else "paper grid"
    if any(e.startswith("search=") for e in args.extra):
        what = " ".join(args.extra)
    print(
        f"pine search: {what}, {args.epochs} epochs, {args.workers} worker(s), engine {args.engine}, {os.cpu_count()} CPUs"
    )
    print(f"  wall time            {wall:8.1f} s  ({wall / 60:.1f} min)")
    cpu = resource.getrusage(resource.RUSAGE_CHILDREN)
    print(
        f"  CPU time, workers    {cpu.ru_utime + cpu.ru_stime:8.1f} s  (the wall time on an otherwise idle core)"
    )
    print(
        f"  trainings            {n} (per worker {[m['search/trainings_this_worker'] for m in metrics]}), rows {len(df)}, duplicates {metrics[0]['search/duplicates']}"
    )
    print(f"  data prep per worker {metrics[0]['search/data_time_s']:8.1f} s")
    print(
        f"  training wall mean   {last['wall_time_s'].mean():8.2f} s  (min {last['wall_time_s'].min():.2f}, max {last['wall_time_s'].max():.2f})"
    )
    if what != "paper grid":
        print(
            f"  -> 100 trainings / {args.workers} workers at that mean: {100 * last['wall_time_s'].mean() / args.workers / 60:.1f} min (extrapolated)"
        )
    best = ", ".join(f"{k.split('/')[-1]}={v}" for k, v in metrics[0].items() if k.startswith("search/best/"))
    print(f"  best cell            {best}: {metrics[0]['search/best_value']:.4f}")
    print(f"  load average         before {load0[0]:.2f}, after {load1[0]:.2f} (1 min)")
    print(f"  results              {d / 'worker0'}")
    return 0


def compare(a: Path, b: Path) -> int:
    """The two runs' results cell by cell (layers, neurons, activation, epochs): largest relative difference of
    the values, and the best cell of each."""
    keys = ["layers", "neurons", "activation", "epochs"]
    ra, rb = (pd.read_csv(p / "search_results.csv").set_index(keys).sort_index() for p in (a, b))
    common = ra.index.intersection(rb.index)
    va, vb = ra.loc[common, "value"], rb.loc[common, "value"]
    rel = ((va - vb).abs() / vb.abs()).max()
    best = [r["value"].idxmin() for r in (ra, rb)]
    print(f"compare: {len(ra)} / {len(rb)} rows, {len(common)} common cells")
    print(f"  max relative difference of the values  {rel:.2e}")
    print(f"  best cell  {best[0]} {ra['value'].min():.6f}  |  {best[1]} {rb['value'].min():.6f}")
    print(f"  same best cell: {best[0] == best[1]}; ranks equal: {bool((va.rank() == vb.rank()).all())}")
    return 0 if best[0] == best[1] else 1


if __name__ == "__main__":
    sys.exit(main())
