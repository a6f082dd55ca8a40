"""Lag study floors (issue 14): ``pine lag-study`` (experiment=sim_realtime, realistic sensors, window models at
lags 0 and 2 s) on short 10/10 training and 20/20 test zigzags, the accuracy figures of the README's "Real-time
PINE" on a workload of seconds.

Workload (formerly the floor of tests/test_realtime.py, whose module now trains its window models for fewer
epochs and checks their behaviour): 200 s training, 120 s test, 300 epochs.
Checks (exit 1 when one fails): PINE Y R^2 > 0.95 at both lags, the RTS smoother's Y R^2 > 0.99, the fixed-lag
smoother at 2 s at least as good as the forward EKF on Y.

Usage: .venv/bin/python benchmarks/bench_lag_study.py [--quick]   (--quick: the same run; it takes seconds)
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path

from checks import check, finish, start_fixed_workload

LAGS = (0.0, 2.0)


def main() -> None:
    start_fixed_workload("the lag study floors")
    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    with tempfile.TemporaryDirectory(prefix="pine-bench-lag-") as tmp:
        tmp = Path(tmp)
        cfg = compose(
            "lag_study",
            [
                "train_maneuver.duration=200",
                "test_maneuver.duration=120",
                "trainer.epochs=300",
                "trainer.val_every=100",
                f"lags_s=[{','.join(f'{v:g}' for v in LAGS)}]",
                "figures=false",
                f"tracking.uri=sqlite:///{tmp / 'mlruns' / 'mlflow.db'}",
            ],
        )
        t0 = time.perf_counter()
        m = run_stage(stage_named("lag-study"), cfg, tmp / "out")
        wall = time.perf_counter() - t0
    print(f"lag study, lags {LAGS}, {wall:.0f} s: test R^2 Y")
    for key in ("ekf", "rts", "fixed_lag/lag_2", "pine/lag_0", "pine/lag_2"):
        print(f"   {key:<16} " + "  ".join(f"{f} {m[f'{key}/{f}/r2']:.4f}" for f in "XYN"))
    for lag in ("lag_0", "lag_2"):
        check(f"PINE {lag} Y R^2 > 0.95", m[f"pine/{lag}/Y/r2"] > 0.95, f"{m[f'pine/{lag}/Y/r2']:.4f}")
    check("RTS Y R^2 > 0.99", m["rts/Y/r2"] > 0.99, f"{m['rts/Y/r2']:.4f}")
    check(
        "fixed-lag 2 s Y R^2 >= forward EKF",
        m["fixed_lag/lag_2/Y/r2"] >= m["ekf/Y/r2"],
        f"{m['fixed_lag/lag_2/Y/r2']:.4f} vs {m['ekf/Y/r2']:.4f}",
    )
    finish()


if __name__ == "__main__":
    main()
