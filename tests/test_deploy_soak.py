"""Issue 12, soak: a synthetic log replayed over UDP on 127.0.0.1 at 50x by the replay tool (another process)
into the real stream, bounded in time (``PINE_SOAK_S`` seconds of replay, default 3: 2.5 min of log;
``PINE_SOAK_S=300`` replays 4.2 h). Every line sent is read and accounted for, no estimate is lost or
non-finite. The memory slope needs a long log: it is asserted here from ``PINE_SOAK_S=30`` on and checked by
``benchmarks/bench_soak.py`` (``make bench-quick``), with the 5 ms p99 latency target (tests never assert wall
times); the figures are printed."""

from __future__ import annotations

import os

import numpy as np
import pandas as pd
import pytest

SOAK_S = float(os.environ.get("PINE_SOAK_S", "3"))
MAX_GROWTH_MB_PER_LOG_HOUR = 5.0  # a month at sea (720 h) would then stay below 3.6 GB: flat, not leaking


@pytest.mark.slow
def test_udp_soak_at_50x_nothing_lost(stream_model, tmp_path):
    from pine.deploy.frame import FrameSpec
    from pine.deploy.soak import run_soak

    result = run_soak(
        stream_model["model"],
        FrameSpec(origin="first"),
        seconds=SOAK_S,
        speed=50.0,
        backend="onnx",
        workdir=tmp_path,
    )
    print(
        f"\nsoak: {result['log_hours']:.2f} h of log in {result['wall_s']:.0f} s, {result['stream/estimates']} estimates, "
        f"latency p50 {result['stream/latency_ms_median']:.2f} ms p99 {result['stream/latency_ms_p99']:.2f} ms "
        f"max {result['stream/latency_ms_max']:.2f} ms, RSS {result['rss_mb_start']:.0f} -> {result['rss_mb_end']:.0f} MB, "
        f"growth {result['growth_mb_per_log_hour']:.2f} MB per hour of log"
    )
    assert result["lines"] == result["lines_sent"] == result["accounted"]  # no line lost, each one counted
    assert (
        result["bad_total"] == 0 and result["stream/fixes"] == result["stream/fixes_used"] == result["fixes"]
    )
    assert result["stream/estimates"] == result["fixes"] - 1  # 1 s model on 1 s fixes; the first warms up
    assert result["stream/gaps"] == 0 and result["stream/nonfinite"] == 0
    assert result["log_hours"] >= SOAK_S * 50 / 3600 * 0.99
    if SOAK_S >= 30:  # 25 min of log or more: enough for a slope past the first calls' one-off allocations
        assert result["growth_mb_per_log_hour"] < MAX_GROWTH_MB_PER_LOG_HOUR, result["samples"]
    written = pd.read_csv(result["estimates_file"])
    assert (
        len(written) == result["stream/estimates"] and np.isfinite(written[["X", "Y", "N"]].to_numpy()).all()
    )
    assert np.allclose(np.diff(written["time"]), 1.0)
