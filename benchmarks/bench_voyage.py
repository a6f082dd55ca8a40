"""Voyage speed figures (issue 6 targets): prints, asserts nothing.

1. ``pine simulate-voyage`` core: the 66 h synthetic voyage (237,600 RK4 steps at 1 s) [s];
2. ingestion + transform + EKF over the whole 66 h log (target < 30 s) [s], each part separately: as the data
   config reads it, and as ``pine voyage data.path=...`` reads it without one (format detected, the header map,
   ``voyage.dt=auto``);
3. with ``--full``: the whole ``pine voyage data=synthetic_voyage`` stage (target < 10 min), its own timers.

Usage: .venv/bin/python benchmarks/bench_voyage.py [--full] [--hours H]   (H: a shorter voyage, to try it out)
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.config import compose
    from pine.ekf import run_ekf
    from pine.schema import TIMED_STATE_COLUMNS
    from pine.voyage import log_to_states, read_log
    from pine.voyage.scenario import synthetic_voyage, write_synthetic

    cfg = compose("voyage", ["data=synthetic_voyage"])  # as pine voyage composes it
    ship = instantiate(cfg.ship)
    syn = OmegaConf.to_container(compose("simulate_voyage").synthetic)
    data, vcfg, ekf_cfg = (OmegaConf.to_container(cfg[k], resolve=True) for k in ("data", "voyage", "ekf"))
    synthetic_voyage(
        ship, {**syn, "duration_h": 0.05, "gaps": [], "speed_kn": 12.0}
    )  # numba compile (cached on disk after the first run)
    t0 = time.perf_counter()
    if "--hours" in sys.argv:
        syn = {
            **syn,
            "duration_h": float(sys.argv[sys.argv.index("--hours") + 1]),
            "gaps": [],
            "speed_kn": 12.0,
        }
    log_df, truth, info = synthetic_voyage(ship, syn)
    t_sim = time.perf_counter() - t0
    with tempfile.TemporaryDirectory() as d:
        path = Path(d) / "voyage_log.parquet"
        write_synthetic(log_df, truth, info, path, Path(d) / "voyage_truth.parquet")
        t0 = time.perf_counter()
        log2, rep = read_log({**data, "path": str(path)})
        t_read = time.perf_counter() - t0
        t0 = time.perf_counter()
        log_auto, rep_auto = read_log({"path": str(path)})  # data=auto: reader and columns detected
        t_read_auto = time.perf_counter() - t0
    t0 = time.perf_counter()
    states = log_to_states(log2, vcfg, str(path))
    t_tr = time.perf_counter() - t0
    t0 = time.perf_counter()
    states_auto = log_to_states(log_auto, {**vcfg, "dt": "auto"}, str(path))
    t_tr_auto = time.perf_counter() - t0
    assert len(states_auto) == len(states)  # the same states: 1 s detected
    t0 = time.perf_counter()
    n = 0
    for _, seg in states.groupby("segment"):
        run_ekf(
            seg[list(TIMED_STATE_COLUMNS)].reset_index(drop=True),
            ship,
            ekf_cfg,
            dt=float(vcfg["dt"]),
        )
        n += len(seg)
    t_ekf = time.perf_counter() - t0
    print(
        f"synthetic voyage: {info['samples']} logged samples of {int(info['duration_s'])} s simulated in {t_sim:.2f} s (RK4 kernel {info['simulate_wall_s']:.2f} s)"
    )
    print(
        f"read {t_read:.2f} s + transform {t_tr:.2f} s + EKF ({n} samples, {states['segment'].nunique()} segments) {t_ekf:.2f} s "
        f"= {t_read + t_tr + t_ekf:.2f} s  (target < 30 s)"
    )
    print(
        f"without a data config (reader {rep_auto.reader} detected, dt auto = {states_auto.attrs['dt']:g} s): read "
        f"{t_read_auto:.2f} s + transform {t_tr_auto:.2f} s + the same EKF = {t_read_auto + t_tr_auto + t_ekf:.2f} s"
    )
    print(f"load: {os.getloadavg()[0]:.2f} (1 min), {os.cpu_count()} CPUs")
    if "--full" in sys.argv:
        with tempfile.TemporaryDirectory() as d:
            t0 = time.perf_counter()
            subprocess.run(
                [
                    str(ROOT / ".venv/bin/pine"),
                    "voyage",
                    f"tracking.uri=sqlite:///{d}/mlflow.db",
                    f"hydra.run.dir={d}/run",
                ],
                check=True,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.DEVNULL,
            )
            wall = time.perf_counter() - t0
            import json

            m = json.loads(Path(d, "run", "metrics.json").read_text())
            print(
                f"pine voyage data=synthetic_voyage: {wall:.1f} s wall (target < 600 s); stage timers: ingest+transform+EKF "
                f"{m['time/ingest_transform_ekf_s']:.1f} s, training {m['train/wall_s']:.1f} s, total {m['time/total_s']:.1f} s"
            )
            print(
                {
                    k: round(v, 4)
                    for k, v in m.items()
                    if k.startswith("test/") and k.count("/") == 3 and "_vs_" not in k
                }
            )


if __name__ == "__main__":
    main()
