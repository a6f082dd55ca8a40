"""Soak of the real-time path: a long synthetic voyage log replayed over UDP on 127.0.0.1 at a speed factor
(``python -m pine.deploy.replay ... --udp``, a separate process, as an onboard source would be) into the
stream of ``pine estimate`` (UDP source, assembler, model check, time rules, model, writer), bounded in time.

Measures what a long unattended run needs: memory (RSS of this process sampled along the log; the growth as
MB per hour of log, a least-squares slope over the last two thirds of the run), that every line sent was read and
accounted for (``lines`` = blank + used + ignored + bad), and the end-to-end latency (datagram received ->
estimate flushed to the file). Used by ``tests/test_deploy_soak.py`` and ``benchmarks/bench_soak.py``.
"""

from __future__ import annotations

import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd

from pine.deploy.serve import HOST
from pine.deploy.sources import udp_lines
from pine.deploy.streaming.checks import ModelCheck
from pine.deploy.streaming.estimator import StreamingEstimator
from pine.deploy.writers import EstimateWriter
from pine.voyage.frames import unproject
from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.write import log_to_nmea


def synthetic_log(n: int, dt: float = 1.0, start: str = "2025-05-17T22:30:00Z") -> pd.DataFrame:
    """A voyage log of ``n`` fixes every ``dt`` s near Incheon, turning gently both ways (sog 14.6 kn): time,
    lat, lon, sog [kn], cog, hdg [deg], rot [deg/min]."""
    t = np.arange(float(n)) * dt
    r = np.radians(0.3) * np.sin(2 * np.pi * t / 300.0)
    psi = np.radians(30.0) + np.cumsum(r) * dt
    x, y = 4.13e6 + np.cumsum(7.5 * dt * np.cos(psi)), 3.0e5 + np.cumsum(7.5 * dt * np.sin(psi))
    lat, lon = unproject(x, y, "EPSG:32652")
    return pd.DataFrame(
        {
            "time": pd.Timestamp(start) + pd.to_timedelta(t, unit="s"),
            "lat": lat,
            "lon": lon,
            "sog": np.full(n, 14.6),
            "cog": np.degrees(psi) % 360,
            "hdg": np.degrees(psi) % 360,
            "rot": np.degrees(r) * 60,
        }
    )


def rss_mb() -> float:
    """Resident set size of this process [MB] (Linux /proc; ru_maxrss elsewhere, a peak, not a level)."""
    try:
        with open("/proc/self/statm") as fh:
            return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE") / 1e6
    except OSError:  # pragma: no cover - not Linux
        import resource

        return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e3


def growth_mb_per_hour(log_h: np.ndarray, rss: np.ndarray) -> float:
    """Least-squares slope of RSS [MB] against log time [h] over the last two thirds of the run (the first
    third holds the one-off allocations of the first calls: the first 0.2 h of log at 50x, measured)."""
    keep = log_h >= log_h[0] + (log_h[-1] - log_h[0]) / 3.0
    if keep.sum() < 3 or np.ptp(log_h[keep]) <= 0:
        return float("nan")
    return float(np.polyfit(log_h[keep], rss[keep], 1)[0])


def run_soak(
    model,
    frame,
    seconds: float = 60.0,
    speed: float = 50.0,
    dt: float = 1.0,
    backend: str = "onnx",
    onnx_path: str | None = None,
    samples: int = 100,
    workdir: str | Path | None = None,
) -> dict:
    """Replay ``seconds`` x ``speed`` s of a 1/``dt`` Hz log over UDP at ``speed`` into the stream of ``model``.

    Returns the figures: log_hours, wall_s, lines_sent, lines (read), accounted (blank + used + ignored + bad),
    fixes, estimates, the stream's counts, latency_ms_{median,p99,max}, rss_mb_{start,end},
    growth_mb_per_log_hour, and ``samples`` (log hours, RSS MB) pairs."""
    work = Path(workdir or tempfile.mkdtemp(prefix="pine-soak-"))
    work.mkdir(parents=True, exist_ok=True)
    n = int(seconds * speed / dt) + 1
    every = max(1, n // int(samples))
    log = synthetic_log(n, dt)
    nmea = work / "soak.nmea"
    lines = log_to_nmea(log)
    nmea.write_text("\n".join(lines) + "\n", encoding="ascii")
    port: dict = {}
    ready = threading.Event()
    source = udp_lines(
        0, host=HOST, idle_timeout=5.0, ready=lambda p: (port.__setitem__("p", p), ready.set())
    )  # a lost datagram would end the run 5 s after the last one; else it ends with the last line sent
    writer = EstimateWriter("csv", work / "estimates.csv", "posix")
    check = ModelCheck("soak model", model.ship.get("name", ""), dt, frame, on_mismatch="refuse")
    est = StreamingEstimator(
        model, frame, dt=dt, backend=backend, onnx_path=onnx_path, on_estimate=writer.write, check=check
    )
    assembler = NmeaAssembler()
    sender: subprocess.Popen | None = None
    rss: list[tuple[float, float]] = []
    t0_log = log["time"].iloc[0].timestamp()

    def start_sender() -> None:
        nonlocal sender
        ready.wait(10)
        sender = subprocess.Popen(
            [sys.executable, "-m", "pine.deploy.replay", str(nmea), "--udp", f"{HOST}:{port['p']}"]
            + ["--speed", str(speed)],
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
        )

    threading.Thread(target=start_sender, daemon=True).start()
    watchdog = time.monotonic() + seconds * 1.5 + 60.0  # the run stops by itself, whatever happens
    rss_start = rss_mb()
    wall0 = time.perf_counter()
    try:
        for k, _ in enumerate(est.estimates(_bounded(source, len(lines), watchdog), assembler)):
            if k % every == 0:
                rss.append((((est.clock.last or t0_log) - t0_log) / 3600.0, rss_mb()))
    finally:
        writer.close()
        if sender is not None and sender.poll() is None:
            sender.kill()
        if sender is not None:
            sender.wait(timeout=10)
    wall = time.perf_counter() - wall0
    rep = assembler.report()
    stats = est.stats.summary()
    h, mb = (np.array(c, dtype=float) for c in zip(*rss)) if rss else (np.zeros(0), np.zeros(0))
    return {
        "log_hours": (n - 1) * dt / 3600.0,
        "speed": speed,
        "wall_s": wall,
        "lines_sent": len(lines),
        "lines": rep["lines"],
        "accounted": rep["blank"] + rep["used"] + rep["ignored"] + rep["bad_total"],
        "bad_total": rep["bad_total"],
        "fixes": rep["fixes"],
        **{f"stream/{k}": v for k, v in stats.items()},
        "rss_mb_start": rss_start,
        "rss_mb_end": rss_mb(),
        "growth_mb_per_log_hour": growth_mb_per_hour(h, mb) if len(h) else float("nan"),
        "samples": list(zip(h.tolist(), mb.tolist())),
        "estimates_file": str(work / "estimates.csv"),
    }


def _bounded(lines, count: int, deadline: float):
    """The first ``count`` lines of a source, or fewer when ``deadline`` (time.monotonic) passes."""
    for k, line in enumerate(lines, 1):
        yield line
        if k >= count or time.monotonic() > deadline:
            return
