"""Issue 12, the stream: time stamps (corrupted, jumping, backwards, a clock set back), the model against the
stream (ship, sample time), end-to-end latency in metrics.json and MLflow. Each case runs the real
``pine estimate`` stage (or its StreamingEstimator) with a real 1 Hz history model (conftest.stream_model) on
the real Seapath log (1 Hz, logger stamps) or on lines written by the project's NMEA writer."""

from __future__ import annotations

import json
import random
import re
import shutil
from datetime import datetime, timedelta, timezone

import numpy as np
import pandas as pd
import pytest

from conftest import compose_config as _compose
from pine.deploy.soak import synthetic_log
from pine.voyage.nmea import NmeaAssembler, log_to_nmea

SEAPATH = "openrvdas_NBP1406_s330-2014-08-01.nmea"


def _estimate(model_dir, lines, tmp_path, *overrides, name="est"):
    """``pine estimate`` (the stage function) on ``lines`` from a file; (metrics, estimates table)."""
    from pine.stages.estimate import run
    from pine.stages.report import reported

    run = reported(run)

    src = tmp_path / f"{name}.nmea"
    src.write_text("\n".join(lines) + "\n")
    cfg = _compose(
        "estimate",
        [
            f"model_uri={model_dir}",
            "source.kind=file",
            f"source.path={src}",
            "output.path=est.csv",
            "output.time_format=posix",
            "backend=torch",
            "log_run=false",
            *overrides,
        ],
    )
    metrics = run(cfg, tmp_path / name)
    return metrics, pd.read_csv(tmp_path / name / "est.csv")


def _shift_stamp(line: str, seconds: float) -> str:
    stamp, rest = line.split(" ", 1)
    t = datetime.fromisoformat(stamp.replace("Z", "+00:00")) + timedelta(seconds=seconds)
    return t.astimezone(timezone.utc).strftime("%Y-%m-%dT%H:%M:%S.%fZ") + " " + rest


def _stamped(log: pd.DataFrame) -> list[str]:
    """The writer's RMC/ROT/HDT lines with a logger stamp before each (the clock of the Seapath-style logs)."""
    lines = log_to_nmea(log)
    per_fix = len(lines) // len(log)
    stamps = pd.to_datetime(log["time"], utc=True)
    return [
        stamps.iloc[i // per_fix].strftime("%Y-%m-%dT%H:%M:%S.%fZ") + " " + line
        for i, line in enumerate(lines)
    ]


@pytest.fixture(scope="module")
def seapath(shared_voyage):
    return (shared_voyage / SEAPATH).read_text().splitlines()


def test_corrupted_logger_stamps_are_counted_not_replaced_by_the_previous_one(
    stream_model, seapath, tmp_path
):
    """Issue 12: 69 intact sentences behind a corrupted logger stamp were taken at the previous stamp and not
    counted. Now each is ``bad_stamp`` (its time is unknown), the rest of the log streams as before."""
    rng = random.Random(12)
    lines = list(seapath)
    hit = rng.sample(range(len(lines)), 69)
    for i in hit:
        j = rng.randrange(0, 26)  # a character of the stamp 2014-08-01T00:00:00.285000Z
        lines[i] = lines[i][:j] + "X" + lines[i][j + 1 :]
    metrics, est = _estimate(stream_model["dir"], lines, tmp_path)
    assert metrics["nmea/bad_stamp"] == 69 and metrics["nmea/bad_total"] == 69
    assert metrics["nmea/lines"] == (
        metrics["nmea/blank"] + metrics["nmea/used"] + metrics["nmea/ignored"] + metrics["nmea/bad_total"]
    )
    clean, est_clean = _estimate(stream_model["dir"], seapath, tmp_path, name="clean")
    assert clean["nmea/bad_total"] == 0
    assert 0.9 * len(est_clean) < len(est) <= len(est_clean)  # a fix loses a sentence now and then, no more
    assert np.all(np.diff(est["time"]) > 0) and np.isfinite(est[["X", "Y", "N"]].to_numpy()).all()


def test_one_stamp_five_hours_ahead_is_counted(stream_model, seapath, tmp_path):
    """Issue 12: moving one time stamp 5 h forward left the output unchanged, with no gap and no count.
    On a ZDA line (no fix quantity) it is counted as a clock jump and back; on a whole second of lines (a
    fix dated 5 h ahead) the jump restarts the state like a gap, and the next fix, back on the old timeline,
    shows it was an outlier: the stream restarts there instead of dropping 5 h of fixes as "behind"."""
    zda = next(i for i, line in enumerate(seapath) if "ZDA" in line and i > 1000)
    lines = list(seapath)
    lines[zda] = _shift_stamp(lines[zda], 5 * 3600)
    metrics, est = _estimate(stream_model["dir"], lines, tmp_path, name="zda")
    assert metrics["stream/clock_jumps"] == 1 and metrics["stream/clock_back"] == 1
    first = next(i for i, line in enumerate(seapath) if "ZDA" in line and i > 2000)
    end = next(i for i, line in enumerate(seapath) if "ZDA" in line and i > first)
    lines = list(seapath)
    lines[first:end] = [_shift_stamp(line, 5 * 3600) for line in lines[first:end]]  # one second's burst
    metrics, est = _estimate(stream_model["dir"], lines, tmp_path, name="burst")
    assert metrics["stream/gaps"] == 1 and metrics["stream/time_outlier"] == 1
    t0 = datetime.fromisoformat(seapath[0].split()[0].replace("Z", "+00:00")).timestamp()
    assert est["time"].max() < t0 + 3600  # no estimate dated 5 h ahead, and the log goes on after it
    assert np.all(np.diff(est["time"]) > 0) and len(est) > 600


def test_a_time_jump_larger_than_max_gap_restarts_the_state(stream_model, tmp_path):
    """Every stamp from fix 100 on moves 5 h forward: one gap, no state interpolated across it, the stream
    goes on at the new time (its history window warms up again)."""
    log = synthetic_log(200)
    log.loc[100:, "time"] += pd.Timedelta(hours=5)
    metrics, est = _estimate(stream_model["dir"], _stamped(log), tmp_path)
    assert metrics["stream/gaps"] == 1 and metrics["stream/warmup"] == 2  # the first grid state of each part
    t = est["time"].to_numpy() - log["time"].iloc[0].timestamp()
    assert (
        np.sum(t < 100) == 99 and np.sum(t >= 5 * 3600) == 99 and np.all(np.diff(t)[np.diff(t) < 10] == 1.0)
    )


def test_a_stamp_behind_the_last_fix_is_dropped_and_counted(stream_model, tmp_path):
    """A fix dated 30 s before the previous one is dropped (time_back); a clock set back for good is followed
    after RESYNC_FIXES fixes (time_resync). Estimates never go back within a timeline."""
    from pine.deploy.streaming import RESYNC_FIXES

    log = synthetic_log(120)
    log.loc[60, "time"] -= pd.Timedelta(seconds=30)
    metrics, est = _estimate(stream_model["dir"], _stamped(log), tmp_path)
    assert metrics["stream/time_back"] == 1 and metrics["stream/fixes_used"] == 119
    assert np.all(np.diff(est["time"]) > 0)
    assert metrics["stream/fixes"] == metrics["stream/fixes_used"] + metrics["stream/time_back"]
    log = synthetic_log(120)
    log.loc[60:, "time"] -= pd.Timedelta(hours=1)  # the logger's clock set back 1 h at fix 60
    metrics, est = _estimate(stream_model["dir"], _stamped(log), tmp_path, name="reset")
    assert metrics["stream/time_resync"] == 1 and metrics["stream/time_back"] == RESYNC_FIXES - 1
    back = np.flatnonzero(np.diff(est["time"]) < 0)
    assert len(back) == 1  # one step back: where the stream took the new timeline


def _record_with_dt(stream_model, tmp_path, dt: float):
    """The stream model's directory with another sample time in its record (deploy.json)."""
    d = tmp_path / "model_dt"
    shutil.copytree(stream_model["dir"], d)
    (d / "deploy.json").write_text(json.dumps({**stream_model["deploy"], "dt": dt}))
    return d


def test_a_model_made_for_another_stream_is_refused(stream_model, seapath, tmp_path, capsys):
    """Issue 12: the README's realtime/UDP examples streamed the 10 Hz simulation model over the 1 Hz
    research-vessel log with no warning (N up to 9.8e8 N m). Now the model's sample time is compared with the
    measured fix interval and its ship with the stream's: refused (one line, exit 2), or warned."""
    from pine.config.stages import STAGES
    from pine.runtime import run_stage

    stage = next(s for s in STAGES if s.name == "estimate")
    sim10hz = _record_with_dt(stream_model, tmp_path, 0.1)
    src = tmp_path / "seapath.nmea"
    src.write_text("\n".join(seapath) + "\n")
    base = [f"model_uri={sim10hz}", "source.kind=file", f"source.path={src}", "output.path=e.csv"]
    base += ["log_run=false", "backend=torch"]
    with pytest.raises(SystemExit) as exit_:
        run_stage(stage, _compose("estimate", base), tmp_path / "refused")
    err = capsys.readouterr().err
    assert exit_.value.code == 2 and "Traceback" not in err
    assert re.search(r"fixes come every 1(\.0*)? s .* 0\.1 s: .*\[rule rate_mismatch\]", err), err
    saved = json.loads((tmp_path / "refused" / "metrics.json").read_text())
    assert saved["check/rate_mismatch"] == 1 and saved["stream/fixes_used"] == 4  # decided on 3 intervals
    with pytest.raises(SystemExit):
        run_stage(stage, _compose("estimate", [*base, "check.ship=nb_palmer"]), tmp_path / "ship")
    err = capsys.readouterr().err
    assert "trained for ship 'kass', the stream is from 'nb_palmer'" in err
    assert (
        not (tmp_path / "ship" / "e.csv").read_text().strip().splitlines()[1:]
    )  # refused before any estimate
    warned = run_stage(stage, _compose("estimate", [*base, "check.on_mismatch=warn"]), tmp_path / "warned")
    assert warned["check/rate_mismatch"] == 1 and warned["stream/estimates"] > 600
    ok = run_stage(
        stage, _compose("estimate", [*base[1:], f"model_uri={stream_model['dir']}"]), tmp_path / "ok"
    )
    assert "check/rate_mismatch" not in ok and ok["check/fix_interval_s"] == pytest.approx(1.0, abs=0.05)


def test_end_to_end_latency_in_metrics_json_and_mlflow(stream_model, tmp_path, mlflow_uri):
    """Issue 12: only the model step was timed. Now the latency from a line received to its estimate flushed
    (p50/p99/max) is in metrics.json and the MLflow run of the stream."""
    import mlflow

    log = synthetic_log(60)
    metrics, est = _estimate(
        stream_model["dir"], log_to_nmea(log), tmp_path, "log_run=true", f"tracking.uri={mlflow_uri}"
    )
    assert len(est) == 59 == metrics["stream/estimates"]  # the first grid state warms the history window up
    for k in ("median", "p99", "max"):
        assert 0 < metrics[f"stream/latency_ms_{k}"] < 60_000  # a duration was measured (not a speed check)
    assert (
        metrics["stream/latency_ms_median"]
        <= metrics["stream/latency_ms_p99"]
        <= metrics["stream/latency_ms_max"]
    )
    saved = json.loads((tmp_path / "est" / "metrics.json").read_text())
    assert saved["stream/latency_ms_p99"] == metrics["stream/latency_ms_p99"]
    mlflow.set_tracking_uri(mlflow_uri)
    run = mlflow.search_runs(search_all_experiments=True, output_format="list")[0]
    # MLflow shows 5 significant digits (pine.tracking.shown); metrics.json keeps them all
    assert run.data.metrics["stream/latency_ms_p99"] == pytest.approx(
        metrics["stream/latency_ms_p99"], rel=1e-4
    )


def test_stream_counts_add_up_with_every_kind_of_bad_fix(stream_model):
    """Fixes in = fixes used + dropped by rule; lines in = blank + used + ignored + bad (the assembler)."""
    from pine.deploy.frame import FrameSpec
    from pine.deploy.streaming import StreamingEstimator

    log = synthetic_log(80)
    log.loc[20, "time"] = log.loc[19, "time"]  # a repeat
    log.loc[40, "time"] -= pd.Timedelta(seconds=5)  # back
    lines = _stamped(log) + ["", "# comment", "garbage", "!AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0*26"]
    asm = NmeaAssembler()
    stream = StreamingEstimator(stream_model["model"], FrameSpec(origin="first"), dt=1.0)
    est = list(stream.estimates(lines, asm))
    rep, s = asm.report(), stream.stats.summary()
    assert rep["lines"] == len(lines) == rep["blank"] + rep["used"] + rep["ignored"] + rep["bad_total"]
    assert s["fixes"] == rep["fixes"] == s["fixes_used"] + s["time_repeat"] + s["time_back"]
    assert rep["dropped_repeated_time"] + s["time_repeat"] == 1 and s["time_back"] == 1
    assert np.all(np.diff([e[0] for e in est]) > 0)
