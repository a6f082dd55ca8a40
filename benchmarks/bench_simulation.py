"""Wall time of the whole default `pine simulation-study` (the story: experiment=sim_story, four studies) as a user
runs it; target < 90 s on 2 cores.

Usage: .venv/bin/python benchmarks/bench_simulation.py [hydra overrides]   (MLflow goes to a temporary store)
"""

from __future__ import annotations

import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pine.schema import FORCES

ROOT = Path(__file__).resolve().parents[1]


def main(overrides: list[str]) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        cmd = [
            str(ROOT / ".venv/bin/pine"),
            "simulation",
            f"hydra.run.dir={tmp}/run",
            f"tracking.uri=sqlite:///{tmp}/mlruns/mlflow.db",
            *overrides,
        ]
        t0 = time.perf_counter()
        proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True)
        wall = time.perf_counter() - t0
        if proc.returncode != 0:
            print(proc.stdout[-3000:], proc.stderr[-3000:])
            raise SystemExit(f"pine simulation failed (rc {proc.returncode})")
        metrics = json.loads(Path(tmp, "run", "metrics.json").read_text())
    print(f"bench_simulation: pine simulation {' '.join(overrides)}")
    print(f"  wall (process, imports included): {wall:6.1f} s   (target < 90 s)")
    for key in sorted(k for k in metrics if k.startswith("time/")):
        print(f"  {key:<28} {metrics[key]:7.2f} s")
    print(
        "  test R^2 X/Y/N: "
        + "  ".join(
            f"{m} " + "/".join(f"{metrics[f'{m}/test/{f}/r2']:.3f}" for f in FORCES)
            for m in ("ekf", "pine_lp", "pine_lp_ld")
        )
    )


if __name__ == "__main__":
    main(sys.argv[1:])
