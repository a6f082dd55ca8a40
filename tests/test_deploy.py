"""Deployment (issue 7): NMEA stream with bad sentences, stream == batch, UDP, ONNX == torch, registry export and
load round trip in both input schemas, fine-tuning vs. an equal-budget scratch run.

One real KASS-proxy PINE (the session's ``exported_run``: a tiny sweep of the simulation study, 0.5 s, exported
and registered as pine-kass@champion in a real MLflow store in tmp, copied for this module); every test uses that
model. The fine-tuning floors on a realistic budget are checked by ``benchmarks/bench_finetune.py``.
"""

from __future__ import annotations

import json
import socket
import threading
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import compose_config as _compose
from conftest import copy_store
from pine.schema import KNOT
from pine.voyage.nmea import NmeaAssembler, log_to_nmea, with_checksum
from test_nmea import issue10_expected, issue10_lines

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def trained(exported_run):
    """The exported PINE(L_p+L_d) of the KASS-proxy (100 s 10/10 zigzag at 0.5 s, 30 epochs) in its stage's run
    dir (models/pine_lp_ld beside .hydra/config.yaml), with its training maneuver simulated again."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.model import PineModel
    from pine.simulator import simulate_dataset

    cfg = OmegaConf.load(exported_run["job"] / ".hydra" / "config.yaml")
    table, _, _, _ = simulate_dataset(
        instantiate(cfg.ship),
        instantiate(cfg.train_maneuver),
        instantiate(cfg.sensors),
        OmegaConf.to_container(cfg.simulator),
    )
    model = PineModel.load(exported_run["model_dir"])
    return {"model": model, "dir": exported_run["model_dir"], "table": table}


@pytest.fixture(scope="module")
def voyage_log():
    """A 10 min voyage log (1 s) near Incheon, turning both ways: time, lat, lon, sog [kn], cog, hdg [deg], rot [deg/min]."""
    from pine.voyage.frames import unproject

    t = np.arange(600.0)
    r = np.radians(0.4) * np.sin(2 * np.pi * t / 200.0)  # yaw rate [rad/s]
    psi = np.radians(350.0) + np.cumsum(r)  # crosses North: the heading wraps 359 -> 0
    U, beta = 7.5, np.radians(2.0) * np.sin(2 * np.pi * t / 200.0 + 0.5)
    x0, y0 = 4.13e6, 3.0e5
    course = psi + beta
    x, y = x0 + np.cumsum(U * np.cos(course)), y0 + np.cumsum(U * np.sin(course))
    lat, lon = unproject(x, y, "EPSG:32652")
    times = pd.Timestamp("2025-05-17T22:30:00Z") + pd.to_timedelta(t, unit="s")
    return pd.DataFrame(
        {
            "time": times,
            "lat": lat,
            "lon": lon,
            "sog": np.full_like(t, U / KNOT),
            "cog": np.degrees(course) % 360,
            "hdg": np.degrees(psi) % 360,
            "rot": np.degrees(r) * 60,
        }
    )


def _bad_lines():
    """(line, reason) pairs, one per kind of bad input the stream must survive."""
    good = with_checksum("GPRMC,223000.00,A,3718.000846,N,12624.000402,E,15.13,218.56,170525,,,A")
    return [
        (good[:-2] + ("00" if good[-2:] != "00" else "11"), "checksum"),  # corrupted checksum
        ("$HEHDT,123.4,T", "no_checksum"),  # checksum missing
        ("x*&^% garbage \x00\x01", "parse"),  # line noise
        (with_checksum("GPRMC,223000.00,A,,,,,15.1,218.5,170525,,,A"), "missing"),  # empty position
        (with_checksum("HEHDT,,T"), "missing"),  # empty heading
        (
            with_checksum("GPRMC,223000.00,A,3718.0,N,12624.0,E,102.3,218.5,170525,,,A"),
            "sentinel",
        ),  # SOG 102.3 'not available'
        (with_checksum("HEHDT,511.0,T"), "sentinel"),  # heading 511 'not available'
        (
            with_checksum("GPRMC,223000.00,V,3718.0,N,12624.0,E,15.1,218.5,170525,,,N"),
            "invalid",
        ),  # receiver says invalid
        ("$GPRMC,2230", "no_checksum"),  # truncated
    ]


def _with_bad(lines: list[str]) -> tuple[list[str], dict]:
    bad = _bad_lines()
    out, expected = [], {}
    for i, line in enumerate(lines):
        out.append(line)
        if i % 7 == 3:
            b, reason = bad[(i // 7) % len(bad)]
            out.append(b)
            expected[reason] = expected.get(reason, 0) + 1
    return out, expected


def test_nmea_stream_survives_bad_sentences(voyage_log):
    clean = log_to_nmea(voyage_log)
    noisy, expected = _with_bad(clean)
    a_clean, a_noisy = NmeaAssembler(), NmeaAssembler()
    fixes_clean = list(a_clean.feed_many(clean))
    fixes_noisy = list(a_noisy.feed_many(noisy))
    assert len(fixes_clean) == len(voyage_log)
    assert fixes_noisy == fixes_clean  # bad lines between good ones change nothing
    rep = a_noisy.report()
    assert {r: rep[f"bad_{r}"] for r in expected} == expected
    assert rep["bad_total"] == sum(expected.values()) == len(noisy) - len(clean)
    assert a_clean.report()["bad_total"] == 0
    f = fixes_clean[0]
    assert f.time == pytest.approx(voyage_log["time"].iloc[0].timestamp())
    assert (f.lat, f.lon) == pytest.approx((voyage_log["lat"].iloc[0], voyage_log["lon"].iloc[0]), abs=1e-7)
    assert f.rot == pytest.approx(voyage_log["rot"].iloc[0], abs=0.006)


def test_real_nmea_log_parses_with_logger_prefix(shared_voyage):
    lines = (shared_voyage / "openrvdas_NBP1406_s330-2014-08-01.nmea").read_text().splitlines()
    a = NmeaAssembler(time_source="sentence")
    fixes = list(a.feed_many(lines))
    rep = a.report()
    assert (
        rep["fixes"] == 625 and rep["bad_total"] == 0 and rep["ignored"] == 1875
    )  # README: 625 epochs, PSXN unused
    assert np.allclose(np.diff([f.time for f in fixes]), 1.0) and all(
        f.rot is None for f in fixes
    )  # no ROT sentence in this log
    assert fixes[0].time == pd.Timestamp("2014-08-01T00:00:00.16Z").timestamp()  # RMC/GGA UTC 000000.16
    logger = list(
        NmeaAssembler().feed_many(lines)
    )  # auto: the logger stamps, as pine voyage's NMEA reader uses them
    assert logger[0].time == pd.Timestamp("2014-08-01T00:00:00.522Z").timestamp()
    assert [f.lat for f in logger] == [f.lat for f in fixes]


def test_stream_equals_batch_pyfunc_and_writes_lines(trained, voyage_log, tmp_path):
    """The streaming path gives, estimate by estimate, what the pyfunc's voyage schema gives on the same fixes."""
    from pine.deploy.frame import FrameSpec
    from pine.deploy.pyfunc import predict_frame
    from pine.stages.estimate import run
    from pine.stages.report import reported

    run = reported(run)

    model = trained["model"]
    nmea = tmp_path / "voyage.nmea"
    noisy, expected = _with_bad(log_to_nmea(voyage_log))
    nmea.write_text("\n".join(noisy) + "\n")
    cfg = _compose(
        "estimate",
        [
            f"model_uri={trained['dir']}",
            "source.kind=file",
            f"source.path={nmea}",
            "output.path=est.jsonl",
            "output.format=jsonl",
            "output.time_format=posix",
            "backend=torch",
            "dt=1.0",
            "log_run=false",
            "check.on_mismatch=off",  # a 0.5 s simulation model on a 1 Hz log: the stream machinery only
        ],
    )
    metrics = run(cfg, tmp_path / "est")
    rows = [json.loads(line) for line in (tmp_path / "est" / "est.jsonl").read_text().splitlines()]
    assert len(rows) == len(voyage_log) == metrics["stream/estimates"]
    assert all(row["valid"] is True for row in rows)  # jsonl: a boolean; a pointwise model has no warm-up
    assert metrics["nmea/bad_total"] == sum(expected.values())
    fixes = list(NmeaAssembler().feed_many(noisy))
    log = pd.DataFrame([f.as_dict() for f in fixes])
    deploy = {
        "frame": FrameSpec(
            origin="first", psi0_deg=float(np.degrees(model.norm.in_mean[model.feature_names.index("psi")]))
        ).to_dict()
    }
    batch = predict_frame(model, deploy, log)
    stream = pd.DataFrame(rows)
    assert np.allclose(stream["time"], log["time"])
    for f in "XYN":
        scale = np.abs(batch[f]).max()
        np.testing.assert_allclose(stream[f], batch[f], rtol=1e-5, atol=1e-5 * scale)
    assert (
        metrics["stream/step_ms_median"] < 50
    )  # sanity only; the latency target is measured by benchmarks/bench_estimate.py
    # the run dir's metrics.json holds the counts
    saved = json.loads((tmp_path / "est" / "metrics.json").read_text())
    assert saved["nmea/bad_checksum"] == expected["checksum"]


@pytest.mark.parametrize("clock", ["tag", "logger", "sentence"])
def test_voyage_reader_and_estimate_stream_give_identical_states(trained, tmp_path, monkeypatch, clock):
    """Issue 10: the same lines (tag-block / logger / sentence clock, HDG with deviation and variation, a 0.0
    variation, AIS interleaved) through ``pine voyage``'s reader and through ``pine estimate``'s stage (the
    fixes its StreamingEstimator receives): identical time, lat, lon, sog, cog, hdg, rot."""
    from pine.deploy.streaming import StreamingEstimator
    from pine.stages.estimate import run
    from pine.stages.report import reported
    from pine.voyage import read_log

    run = reported(run)

    path = tmp_path / "issue10.nmea"
    path.write_text("\n".join(issue10_lines(clock)) + "\n")
    batch, report = read_log({"reader": "nmea", "path": str(path)})
    received = []
    push_fix = StreamingEstimator.push_fix

    def recording_push_fix(self, fix):  # the real method, with a record of what it was given
        received.append(fix)
        return push_fix(self, fix)

    monkeypatch.setattr(StreamingEstimator, "push_fix", recording_push_fix)
    cfg = _compose(
        "estimate",
        [
            f"model_uri={trained['dir']}",
            "source.kind=file",
            f"source.path={path}",
            "output.path=est.csv",
            "backend=torch",
            "log_run=false",
        ],
    )
    metrics = run(cfg, tmp_path / "est")
    stream = pd.DataFrame([f.as_dict() for f in received])
    batch = batch.assign(time=(batch["time"] - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds())
    pd.testing.assert_frame_equal(batch, stream, check_dtype=False, rtol=0, atol=1e-9)
    pd.testing.assert_frame_equal(stream, issue10_expected(clock), check_dtype=False, rtol=0, atol=1e-9)
    assert metrics["stream/fixes"] == report.kept == 3 and metrics["nmea/bad_total"] == 0
    assert metrics["nmea/ignored"] == report.dropped["ignored_vdm"] == 1


def test_resampling_and_gap_restart(trained, voyage_log):
    """2 s fixes -> 1 s estimates (interpolated); a 120 s hole restarts the grid instead of inventing states."""
    from pine.deploy.frame import FrameSpec
    from pine.deploy.streaming import StreamingEstimator

    log = voyage_log.iloc[::2].reset_index(drop=True)
    log = log[(log.index < 100) | (log.index >= 160)].reset_index(drop=True)  # 120 s without fixes
    stream = StreamingEstimator(trained["model"], FrameSpec(origin="first"), dt=1.0, max_gap_s=10.0)
    est = list(stream.estimates(log_to_nmea(log), NmeaAssembler()))
    t = np.array([e[0] for e in est]) - est[0][0]
    steps = np.diff(t)
    assert np.allclose(steps[steps < 5], 1.0)
    assert (steps > 5).sum() == 1  # exactly the hole
    assert len(est) == (99 * 2 + 1) + ((len(log) - 100 - 1) * 2 + 1)


def test_udp_source(trained, voyage_log):
    from pine.deploy.frame import FrameSpec
    from pine.deploy.sources import udp_lines
    from pine.deploy.streaming import StreamingEstimator

    lines = log_to_nmea(voyage_log.iloc[:40])
    port = {}
    ready = threading.Event()

    def send():
        ready.wait(5)
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        for i in range(
            0, len(lines), 3
        ):  # one fix (RMC, ROT, HDT) per datagram, as a GNSS/gyro bridge sends it
            s.sendto(("\r\n".join(lines[i : i + 3]) + "\r\n").encode(), ("127.0.0.1", port["p"]))
            time.sleep(0.002)
        s.sendto(b"$GPRMC,junk*00\r\n", ("127.0.0.1", port["p"]))
        s.close()

    threading.Thread(target=send, daemon=True).start()
    asm = NmeaAssembler()
    src = udp_lines(0, idle_timeout=1.0, ready=lambda p: (port.__setitem__("p", p), ready.set()))
    est = list(StreamingEstimator(trained["model"], FrameSpec(origin="first"), dt=1.0).estimates(src, asm))
    assert len(est) == 40 and asm.report()["bad_checksum"] == 1


def test_realtime_file_pace(tmp_path, voyage_log):
    from pine.deploy.sources import file_lines

    path = tmp_path / "x.nmea"
    path.write_text("\n".join(log_to_nmea(voyage_log.iloc[:5])) + "\n")
    slept = []
    lines = list(file_lines(path, pace="realtime", speed=2.0, clock=lambda: 0.0, sleep=slept.append))
    assert len(lines) == 15
    assert slept == pytest.approx(
        [0.5, 0.5, 0.5, 1.0, 1.0, 1.0, 1.5, 1.5, 1.5, 2.0, 2.0, 2.0]
    )  # stream time / speed


def test_onnx_equals_torch(trained, tmp_path):
    import torch

    from pine.deploy.onnx_export import OnnxForces, export_onnx

    model, table = trained["model"], trained["table"]
    path = export_onnx(model, tmp_path / "m.onnx")
    feats = model.features(table)
    with torch.no_grad():
        ref = model.export_module()(torch.from_numpy(feats)).double().numpy()
    got = OnnxForces(path)(feats).astype(np.float64)
    scale = np.abs(ref).max(axis=0)
    rel = np.abs(got - ref).max(axis=0) / scale  # error relative to each force's magnitude
    assert rel.max() <= 1e-6, rel
    assert OnnxForces(path).feature_names == model.feature_names


@pytest.fixture(scope="module")
def exported(exported_run, tmp_path_factory):
    """pine export of the trained model (registry, alias champion): the session's export, in a copy of its store
    (this module registers more)."""
    uri = copy_store(exported_run, tmp_path_factory.mktemp("export"))
    metrics = json.loads((exported_run["export"] / "metrics.json").read_text())
    return {"uri": uri, "metrics": metrics, "out": exported_run["export"]}


def test_export_registers_pyfunc_and_round_trips_both_schemas(trained, exported, voyage_log):
    import mlflow

    mlflow.set_tracking_uri(exported["uri"])
    client = mlflow.MlflowClient()
    mv = client.get_model_version_by_alias("pine-kass", "champion")
    assert str(mv.version) == "1" and mv.tags["pine.ship"] == "kass"
    # the exported ONNX graph is the torch model (relative to each force's scale)
    assert max(exported["metrics"][f"onnx/{f}/max_rel_err"] for f in "XYN") <= 1e-6
    assert (
        exported["metrics"]["onnx/max_rel_err"] <= 1e-6 and exported["metrics"]["pyfunc/max_abs_diff"] == 0.0
    )
    local = Path(mlflow.artifacts.download_artifacts("models:/pine-kass@champion"))
    assert not list(local.rglob("*.pkl")), "the pyfunc must not be a pickle (models from code + state dict)"
    assert (local / "artifacts" / "pine_model" / "weights.pt").exists() and list(local.rglob("model.onnx"))
    deploy = json.loads(next(local.rglob("deploy.json")).read_text())
    assert deploy["frame"]["origin"] == "first" and deploy["dt"] == pytest.approx(
        0.5
    )  # simulation-trained, dt from the run's Hydra config
    reqs = (local / "requirements.txt").read_text()
    assert "torch==" in reqs and "mlflow==" in reqs

    loaded = mlflow.pyfunc.load_model("models:/pine-kass@champion")
    assert loaded.metadata.signature is not None and loaded.metadata.saved_input_example_info is not None
    model, table = trained["model"], trained["table"]
    states = table[["u", "v", "r", "x", "y", "psi"]].iloc[::10].reset_index(drop=True)
    got = loaded.predict(states)
    want = model.predict(states)
    for f in "XYN":
        np.testing.assert_array_equal(got[f].to_numpy(), want[f])
    # raw voyage fields: the model applies the frame transform itself
    log = voyage_log.assign(time=voyage_log["time"].map(lambda s: s.timestamp()))
    got_v = loaded.predict(log)
    from pine.deploy.frame import FrameSpec, states_from_log

    want_v = model.predict(states_from_log(log, FrameSpec.from_dict(deploy["frame"])))
    assert len(got_v) == len(log)
    for f in "XYN":
        np.testing.assert_allclose(got_v[f].to_numpy(), want_v[f], rtol=1e-12)
    with pytest.raises(Exception, match="states|voyage"):
        loaded.predict(pd.DataFrame({"u": [1.0], "lat": [37.0]}))


def test_estimate_from_registered_model(exported, voyage_log, tmp_path, capsys):
    from pine.stages.estimate import run
    from pine.stages.report import reported

    run = reported(run)

    nmea = tmp_path / "v.nmea"
    nmea.write_text("\n".join(log_to_nmea(voyage_log.iloc[:60])) + "\n$GPRMC,junk*00\n")
    cfg = _compose(
        "estimate",
        [
            "model_uri=models:/pine-kass@champion",
            f"tracking.uri={exported['uri']}",
            "source.kind=file",
            f"source.path={nmea}",
            "output.path=est.csv",
            "backend=onnx",
            "check.on_mismatch=warn",  # the 0.5 s model on 1 Hz fixes: warned, estimates go on
            "check.rate_tolerance=1.5",  # 1 s fixes are 2 x its dt: a mismatch from 1.5 x on
        ],
    )
    metrics = run(cfg, tmp_path / "e")
    text = (tmp_path / "e" / "est.csv").read_text().splitlines()
    # each estimate with its standard deviation beside it (the model's variance head, issue 14)
    assert text[0] == "time,X,Y,N,X_std,Y_std,N_std,valid" and len(text) == 1 + metrics["stream/estimates"]
    # a pointwise model has no filter to warm up: every line valid
    assert {line.rsplit(",", 1)[1] for line in text[1:]} == {"true"}
    assert metrics["stream/estimates"] == 59 * 2 + 1  # 59 s of fixes on the model's 0.5 s grid, + the first
    assert metrics["nmea/bad_checksum"] == 1 and metrics["stream/backend"] == "onnx"
    assert metrics["check/rate_mismatch"] == 1 and metrics["check/fix_interval_s"] == 1.0
    assert "1 bad sentences (checksum 1)" in capsys.readouterr().err


@pytest.mark.slow
def test_finetune_from_the_registry_compares_with_equal_budget_scratch(exported, tmp_path):
    """The registered KASS-proxy model fine-tuned on KVLCC2 zigzags beside the same architecture from scratch,
    both for the same 30 epochs: each is scored against the truth and the eq. 1-3 targets, the comparison and the
    provenance are recorded, the fine-tuned model is registered and serves. The floors (fine-tuned NRMSE < 0.8,
    below the base model and below scratch on a 600 s / 150-epoch budget) are checked by
    ``benchmarks/bench_finetune.py``."""
    import mlflow

    from pine.stages.finetune import run
    from pine.stages.report import reported

    run = reported(run)

    cfg = _compose(
        "finetune",
        [
            "base_model=models:/pine-kass@champion",
            f"tracking.uri={exported['uri']}",
            "ship=kvlcc2",
            "train_maneuver.duration=150",
            "test_maneuver.duration=100",
            "simulator.dt=0.5",
            "trainer.epochs=30",
            "trainer.val_every=15",
            "loss.lambda_d=0",
            "register.name=pine-kvlcc2",
        ],
    )
    metrics = run(cfg, tmp_path / "ft")
    saved = json.loads((tmp_path / "ft" / "metrics.json").read_text())
    assert saved["compare/epochs"] == 30
    for run_ in ("base", "finetune", "scratch"):
        assert np.isfinite(saved[f"{run_}/test/nrmse_mean"]) and saved[f"{run_}/test/nrmse_mean"] > 0, run_
    for run_ in ("finetune", "scratch"):  # vs. truth, SI, and vs. the eq. 1-3 targets
        assert np.isfinite(saved[f"{run_}/val/nrmse_mean"]) and np.isfinite(
            saved[f"{run_}/val/nrmse_phys_mean"]
        )
    assert saved["compare/test/nrmse_mean"] == pytest.approx(
        saved["finetune/test/nrmse_mean"] - saved["scratch/test/nrmse_mean"]
    )
    assert saved["finetune/inputs_refit"] == 0  # same frame (simulations): the base standardization is kept
    # fine-tuning trains: better than the base model as it is on the new ship
    assert saved["finetune/test/nrmse_mean"] < saved["base/test/nrmse_mean"], saved
    mlflow.set_tracking_uri(exported["uri"])
    runs = mlflow.search_runs(
        search_all_experiments=True, filter_string="tags.`pine.stage` = 'finetune'", output_format="list"
    )
    top = [r for r in runs if "mlflow.parentRunId" not in r.data.tags]
    assert len(top) == 1 and top[0].data.params["base_model"] == "models:/pine-kass@champion"
    assert top[0].data.tags["pine.base_model"] == "models:/pine-kass@champion"
    mv = mlflow.MlflowClient().get_model_version_by_alias("pine-kvlcc2", "champion")
    assert mv.tags["pine.base_model"] == "models:/pine-kass@champion"
    loaded = mlflow.pyfunc.load_model("models:/pine-kvlcc2@champion")
    got = loaded.predict(
        pd.DataFrame({"u": [7.9], "v": [0.1], "r": [0.001], "x": [0.0], "y": [0.0], "psi": [0.0]})
    )
    # 'row': the input row (issue 12); 'valid': false only in a window model's filter warm-up (issue 21)
    assert list(got.columns) == ["row", "X", "Y", "N", "valid"] and len(got) == 1
    assert got["valid"].dtype == bool and got["valid"].all()  # a pointwise model has no filter to warm up
    assert np.isfinite(got[["X", "Y", "N"]].to_numpy()).all()
    assert metrics["finetune/test/nrmse_mean"] == saved["finetune/test/nrmse_mean"]


@pytest.mark.slow
def test_cli_stdin_answers_each_fix_before_the_next_arrives(trained, voyage_log, tmp_path):
    """`pine estimate` reading stdin writes each estimate at once (flushed), while the stream is still open."""
    import os
    import subprocess
    import sys

    lines = log_to_nmea(voyage_log.iloc[:5])
    exe = Path(sys.executable).parent / "pine"
    proc = subprocess.Popen(
        [
            str(exe),
            "estimate",
            f"model_uri={trained['dir']}",
            "source.kind=stdin",
            "output.format=jsonl",
            "log_run=false",
            "backend=onnx",
            "dt=1.0",
            "check.on_mismatch=off",  # a 0.5 s simulation model on a 1 Hz log: the flushing only
            f"hydra.run.dir={tmp_path / 'cli'}",
        ],
        stdin=subprocess.PIPE,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        bufsize=1,
        env={**os.environ, "PINE_NUM_THREADS": "1"},
    )
    got = []
    try:
        for i in range(5):
            for line in lines[3 * i : 3 * i + 3]:  # RMC, ROT, HDT of one second
                proc.stdin.write(line + "\n")
            proc.stdin.write("$HEHDT,1*00\n")  # a bad sentence between fixes
            proc.stdin.flush()
            deadline = time.monotonic() + 60
            import select

            while True:  # the estimate of this fix comes back before the next fix is sent
                ready, _, _ = select.select([proc.stdout], [], [], 1.0)
                if ready:
                    answer = proc.stdout.readline()
                    assert answer, proc.stderr.read()  # EOF: the stage ended; its message says why
                    got.append(json.loads(answer))
                    break
                assert proc.poll() is None, proc.stderr.read()
                assert time.monotonic() < deadline, "no estimate within 60 s"
        proc.stdin.close()
        err = proc.stderr.read()
        assert proc.wait(timeout=30) == 0, err
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait(timeout=10)
    assert len(got) == 5 and [g["time"] for g in got] == [f"2025-05-17T22:30:0{i}.000Z" for i in range(5)]
    assert "5 bad sentences (checksum 5)" in err


# -- issue 12: the one input validation, at the registered model (mlflow.pyfunc: batch predict and serving) --
STATES = {"u": [7.9, 7.8, 7.7], "v": [0.1, 0.1, 0.0], "r": [0.001, 0.002, 0.003]}
STATES |= {"x": [10.0, 11.6, 13.1], "y": [5.0, 5.1, 5.2], "psi": [0.1, 0.1, 0.1], "t": [0.0, 0.2, 0.4]}
VOYAGE = {
    "time": [1.7e9, 1.7e9 + 1, 1.7e9 + 2],
    "lat": [37.3, 37.30005, 37.3001],
    "lon": [126.4, 126.40003, 126.40006],
    "sog": [15.0, 15.1, 15.1],
    "cog": [25.0, 25.5, 26.0],
    "hdg": [24.0, 24.2, 24.6],
    "rot": [12.0, 18.0, 24.0],
}
INF, NAN = float("inf"), float("nan")
REFUSED = [  # (case, table, row, column, rule): each answered with a 200 and NaN or a wrong force before
    ("AIS SOG 102.3 (not available)", {**VOYAGE, "sog": [15.0, 102.3, 15.1]}, 1, "sog", "sentinel"),
    ("AIS HDG 511 (not available)", {**VOYAGE, "hdg": [511.0, 24.2, 24.6]}, 0, "hdg", "sentinel"),
    ("Infinity", {**STATES, "u": [7.9, INF, 7.7]}, 1, "u", "not_finite"),
    ("NaN", {**STATES, "v": [0.1, 0.1, NAN]}, 2, "v", "missing"),
    ("null", {**STATES, "r": [0.001, None, 0.003]}, 1, "r", "missing"),
    ("duplicated t", {**STATES, "t": [0.0, 0.2, 0.2]}, 2, "t", "time_duplicate"),
    ("decreasing t", {**STATES, "t": [0.4, 0.2, 0.0]}, 1, "t", "time_decreasing"),
    ("lat out of range", {**VOYAGE, "lat": [37.3, 97.3, 37.3001]}, 1, "lat", "out_of_range"),
    (
        "time in milliseconds",
        {**VOYAGE, "time": [1.7e12, 1.7e12 + 1e3, 1.7e12 + 2e3]},
        0,
        "time",
        "time_range",
    ),
    ("text for a number", {**STATES, "u": [7.9, "fast", 7.7]}, 1, "u", "not_a_number"),
]


@pytest.fixture(scope="module")
def registered(exported):
    """``mlflow.pyfunc.load_model("models:/pine-kass@champion")``: what serving and batch predict run."""
    import mlflow

    mlflow.set_tracking_uri(exported["uri"])
    return mlflow.pyfunc.load_model("models:/pine-kass@champion")


@pytest.mark.parametrize("case, table, row, column, rule", REFUSED, ids=[c[0] for c in REFUSED])
def test_registered_model_refuses_invalid_input_naming_row_column_rule(
    registered, case, table, row, column, rule
):
    from mlflow.exceptions import MlflowException

    with pytest.raises(MlflowException) as exc:
        registered.predict(pd.DataFrame(table))
    assert exc.value.error_code == "INVALID_PARAMETER_VALUE"
    assert f"row {row}, column {column!r}" in exc.value.message and f"[rule {rule}]" in exc.value.message


def test_registered_model_takes_iso_time_empty_and_skip_as_documented(registered):
    """ISO time was refused by MLflow's float conversion; an empty request or one without the schema's columns
    was 'the input columns are wrong'. on_invalid=skip leaves invalid rows out, each estimate names its row."""
    from mlflow.exceptions import MlflowException

    iso = pd.DataFrame(
        {**VOYAGE, "time": ["2023-11-14T22:13:20Z", "2023-11-14T22:13:21Z", "2023-11-14T22:13:22Z"]}
    )
    got_iso, got_posix = registered.predict(iso), registered.predict(pd.DataFrame(VOYAGE))
    pd.testing.assert_frame_equal(got_iso, got_posix)
    assert list(got_iso["row"]) == [0, 1, 2] and np.isfinite(got_iso[["X", "Y", "N"]].to_numpy()).all()
    with pytest.raises(MlflowException, match=r"no rows \[rule no_rows\]"):
        registered.predict(pd.DataFrame({c: [] for c in STATES}))
    with pytest.raises(MlflowException, match=r"column 'psi': is missing .*\[rule missing_column\]"):
        registered.predict(pd.DataFrame({c: v for c, v in STATES.items() if c != "psi"}))
    bad = pd.DataFrame({**VOYAGE, "hdg": [24.0, 511.0, 24.6]})
    skipped = registered.predict(bad, params={"on_invalid": "skip"})
    assert list(skipped["row"]) == [0, 2] and np.isfinite(skipped[["X", "Y", "N"]].to_numpy()).all()
    with pytest.raises(MlflowException, match=r"on_invalid='nope'"):
        registered.predict(bad, params={"on_invalid": "nope"})


def test_history_model_needs_its_past_and_time_order(stream_model):
    """A model with a history window (inputs u, v, r, t): a decreasing t flipped the sign of its acceleration
    term and a duplicated t gave NaN. Both are refused; its first row has no past and gets no estimate."""
    from types import SimpleNamespace

    from mlflow.exceptions import MlflowException

    from pine.deploy.pyfunc import ARTIFACT, PinePyfunc

    pyfunc = PinePyfunc()
    pyfunc.load_context(SimpleNamespace(artifacts={ARTIFACT: str(stream_model["dir"])}))
    table = stream_model["table"][["t", "u", "v", "r"]].iloc[100:110].reset_index(drop=True)
    got = pyfunc.predict(None, table)
    want = stream_model["model"].predict(table)
    assert list(got["row"]) == list(range(1, 10))  # row 0: the rate window would reach before the request
    np.testing.assert_allclose(got["X"], want["X"][1:], rtol=1e-6)
    for t, rule in (
        ([*table["t"][:5], *table["t"][:5]], "time_decreasing"),
        ([0.0, 0.0, *table["t"][2:]], "time_duplicate"),
    ):
        with pytest.raises(MlflowException, match=rf"\[rule {rule}\]"):
            pyfunc.predict(None, table.assign(t=t))
    with pytest.raises(MlflowException, match=r"needs 1 earlier equally spaced row.*\[rule warmup\]"):
        pyfunc.predict(None, table.iloc[:1])
    with pytest.raises(MlflowException, match=r"row 5, column 't': step 3 s .*\[rule time_step\]"):
        pyfunc.predict(None, table.assign(t=table["t"] + (table.index >= 5) * 2.0))
