"""Sea current from the speed through water (issue 23): prints, asserts nothing.

The synthetic voyage (data=synthetic_current: the korea route) in a 0.5 m/s tidal current turning once per
12.42 h (a circular tidal ellipse) with a speed log 3 % high, through the whole ``pine voyage`` stage three
times: (1) with the current states (voyage.current=auto), (2) the same log with voyage.current=off (over-ground
inputs), (3) the same voyage sailed without any current. Figures:

* current RMSE [m/s] in the first 10 minutes and after them (targets: <= 0.05 m/s after 10 min), along and
  across the heading (STW sees the current along the heading; across it only heading changes resolve it), of
  the RTS-smoothed estimate PINE's inputs use and of the forward filter alone;
* the log scale error estimate against the true 3 % (target: within 0.5 %) and its std;
* test force R^2 of PINE and of the EKF against the truth, (1) against (3) (target: within 0.01) and (2);
* ingest + current filter + EKF wall time of (1) (target: < 30 s on the 66 h voyage).

Usage: .venv/bin/python benchmarks/bench_current.py [--quick]   (--quick: a 3 h voyage at 12 kn)
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from pine.config.voyage import CurrentFilter

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
ROOT = Path(__file__).resolve().parents[1]
KN = 3600.0 / 1852.0  # kn per m/s
CURRENT_MS = 0.5
SCALE_ERROR = 0.03
ROTATING = f"{{amplitude_kn: {CURRENT_MS * KN:.4f}, minor_kn: {CURRENT_MS * KN:.4f}, mean_kn: 0.0}}"
STILL = "{amplitude_kn: 0.0, minor_kn: 0.0, mean_kn: 0.0}"
QUICK_H = 3.0
PRIOR = CurrentFilter()


def _quick() -> list[str]:
    """A 3 h voyage at 12 kn without the logging gap, train on its first half, test on the rest."""
    return [
        f"data.synthetic.duration_h={QUICK_H}",
        "data.synthetic.speed_kn=12.0",
        "data.synthetic.gaps=[]",
        "voyage.train.start=2025-05-17T12:05:00Z",
        "voyage.train.end=2025-05-17T13:30:00Z",
        "voyage.test.start=2025-05-17T13:36:00Z",
        "voyage.test.end=2025-05-17T15:00:00Z",
    ]


def _voyage(d: Path, name: str, current: str, extra: list[str]) -> tuple[dict, float]:
    """``pine voyage data=synthetic_current`` with the scenario's current ``current`` into ``d/name``: (metrics,
    wall time [s])."""
    logs = d / ("still" if current == STILL else "current")
    t0 = time.perf_counter()
    subprocess.run(
        [
            str(ROOT / ".venv/bin/pine"),
            "voyage",
            "data=synthetic_current",
            f"data.path={logs / 'voyage_log.parquet'}",
            f"data.truth={logs / 'voyage_truth.parquet'}",
            f"data.synthetic.current={current}",
            f"data.synthetic.log.scale_error={SCALE_ERROR}",
            f"tracking.uri=sqlite:///{d}/mlflow.db",
            f"hydra.run.dir={d / name}",
            "figures=false",
            *extra,
        ],
        check=True,
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    return json.loads((d / name / "metrics.json").read_text()), time.perf_counter() - t0


def _r2(m: dict, who: str) -> str:
    return " ".join(f"{f} {m.get(f'test/{who}/{f}/r2', float('nan')):.4f}" for f in "XYN")


def main() -> None:
    extra = _quick() if "--quick" in sys.argv else []
    what = f"{QUICK_H:g} h voyage (--quick)" if extra else "66 h voyage"
    print(
        f"bench_current: {what}, {CURRENT_MS} m/s rotating tidal current, log scale error {SCALE_ERROR:.0%}"
    )
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        with_c, wall_c = _voyage(d, "with_current", ROTATING, extra)
        off, wall_off = _voyage(d, "current_off", ROTATING, [*extra, "voyage.current=off"])
        still, wall_still = _voyage(d, "no_current", STILL, extra)
    m = with_c
    print(
        f"current RMSE: first 10 min {m['current/rmse_first_10min_ms']:.3f} m/s, after {m['current/rmse_after_10min_ms']:.3f} m/s "
        f"(target <= 0.05: {'met' if m['current/rmse_after_10min_ms'] <= 0.05 else 'missed'}); after 10 min along the "
        f"heading {m['current/rmse_along_heading_after_10min_ms']:.3f}, across it {m['current/rmse_across_heading_after_10min_ms']:.3f} m/s; "
        f"unresolved (std > 0.8 prior) {m['current/unresolved_fraction']:.0%} of the time"
    )
    print(
        f"forward filter alone: first 10 min {m['current/filtered_rmse_first_10min_ms']:.3f} m/s, after "
        f"{m['current/filtered_rmse_after_10min_ms']:.3f} m/s (along {m['current/filtered_rmse_along_heading_after_10min_ms']:.3f}, "
        f"across {m['current/filtered_rmse_across_heading_after_10min_ms']:.3f})"
    )
    k_err = m["current/log_scale"] - SCALE_ERROR
    print(
        f"log scale error: {m['current/log_scale']:+.2%} +- {m['current/log_scale_std']:.2%} (true {SCALE_ERROR:+.0%}, off by "
        f"{k_err:+.2%}; target within 0.5 %: {'met' if abs(k_err) <= 0.005 else 'missed'}"
        f"{' by chance: its std is near the prior, not resolved' if m['current/log_scale_std'] > 0.5 * PRIOR.scale_sigma else ''}), "
        f"offset {m['current/log_offset_kn']:+.3f} kn"
    )
    for name, mm in (
        ("with current states", with_c),
        ("voyage.current=off", off),
        ("voyage without current", still),
    ):
        print(f"test R^2 {name:24s} PINE {_r2(mm, 'pine')} | EKF {_r2(mm, 'ekf')}")
    worst = max(abs(with_c[f"test/pine/{f}/r2"] - still[f"test/pine/{f}/r2"]) for f in "XYN")
    print(
        f"PINE R^2 with current vs the no-current voyage: largest difference {worst:.4f} (target <= 0.01: {'met' if worst <= 0.01 else 'missed'})"
    )
    print(
        f"ingest + current filter + EKF {m['time/ingest_transform_ekf_s']:.1f} s (current filter {m['time/current_s']:.2f} s; "
        f"target < 30 s on the 66 h voyage); stage walls {wall_c:.0f} / {wall_off:.0f} / {wall_still:.0f} s"
    )
    print(f"load: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")


if __name__ == "__main__":
    main()
