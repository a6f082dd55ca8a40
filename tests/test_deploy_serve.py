"""End to end: a finished `pine simulation` run -> `pine export` (latest run of the stage) -> `mlflow models serve`
on 127.0.0.1 -> a real HTTP request in both input schemas, answered as the model answers."""

from __future__ import annotations

import json
import os
import signal
import socket
import subprocess
import sys
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import compose_config as _compose
from conftest import tiny_study

ROOT = Path(__file__).resolve().parents[1]
TINY = tiny_study(figures="false", **{"simulator.dt": 0.5})
SERVE_STARTUP_S = 45.0  # bounded wait for the server (it answered after ~16 s on the loaded 2-core machine)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _post(url: str, frame: pd.DataFrame) -> pd.DataFrame:
    body = json.dumps(
        {"dataframe_split": {"columns": list(frame.columns), "data": frame.to_numpy().tolist()}}
    ).encode()
    req = urllib.request.Request(url, data=body, headers={"Content-Type": "application/json"}, method="POST")
    with urllib.request.urlopen(req, timeout=10) as resp:
        return pd.DataFrame(json.loads(resp.read())["predictions"])


@pytest.mark.slow
def test_simulation_run_to_served_model(tmp_path):
    import mlflow

    from pine.deploy import registry
    from pine.deploy.frame import FrameSpec, states_from_log
    from pine.model import PineModel
    from pine.stages import export, simulation

    uri = f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}"
    simulation.run(
        _compose("simulation", TINY + ["experiment=paper_sim", f"tracking.uri={uri}"]), tmp_path / "sim"
    )
    result = export.run(
        _compose("export", ["source.stage=simulation", f"tracking.uri={uri}"]), tmp_path / "export"
    )
    assert result["model_uri"] == "models:/pine-kass@champion"
    info = json.loads((tmp_path / "export" / "export.json").read_text())
    mlflow.set_tracking_uri(uri)
    trained = mlflow.get_run(info["provenance"]["run_id"])
    assert (
        trained.data.tags["pine.method"] == "pine_lp_ld"
        and info["provenance"]["stage_run_id"] == trained.data.tags["mlflow.parentRunId"]
    )
    assert (
        registry.locate_model(trained)[1] == "pine_model"
    )  # source.run_id=<that run> resolves to the same artifacts
    model = PineModel.load(tmp_path / "sim" / "models" / "pine_lp_ld")  # the same model as in the run dir

    port = _free_port()
    env = {
        **os.environ,
        "MLFLOW_TRACKING_URI": uri,
        "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
    }
    cmd = [
        str(Path(sys.executable).parent / "mlflow"),
        "models",
        "serve",
        "-m",
        "models:/pine-kass@champion",
        "--env-manager",
        "local",
        "-h",
        "127.0.0.1",
        "-p",
        str(port),
        "-w",
        "1",
    ]
    proc = subprocess.Popen(
        cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        deadline = time.monotonic() + SERVE_STARTUP_S
        while True:
            assert proc.poll() is None, (
                f"mlflow models serve exited: {proc.stdout.read().decode(errors='replace')[-2000:]}"
            )
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/ping", timeout=2) as r:
                    if r.status == 200:
                        break
            except (urllib.error.URLError, ConnectionError, OSError):
                pass
            assert time.monotonic() < deadline, f"server not up after {SERVE_STARTUP_S} s"
            time.sleep(0.5)
        states = pd.DataFrame(
            {
                "u": [7.9, 7.5],
                "v": [0.1, -0.3],
                "r": [0.001, -0.004],
                "x": [100.0, 900.0],
                "y": [5.0, -40.0],
                "psi": [0.05, -0.2],
            }
        )
        got = _post(f"http://127.0.0.1:{port}/invocations", states)
        want = model.predict(states)
        for f in "XYN":
            np.testing.assert_allclose(got[f].to_numpy(), want[f], rtol=1e-6)
        voyage = pd.DataFrame(
            {
                "time": [1.7e9, 1.7e9 + 1, 1.7e9 + 2],
                "lat": [37.3, 37.30005, 37.3001],
                "lon": [126.4, 126.40003, 126.40006],
                "sog": [15.0, 15.1, 15.1],
                "cog": [25.0, 25.5, 26.0],
                "hdg": [24.0, 24.2, 24.6],
                "rot": [12.0, 18.0, 24.0],
            }
        )
        got_v = _post(f"http://127.0.0.1:{port}/invocations", voyage)
        want_v = model.predict(states_from_log(voyage, FrameSpec.from_dict(info["frame"])))
        for f in "XYN":
            np.testing.assert_allclose(got_v[f].to_numpy(), want_v[f], rtol=1e-6)
    finally:
        try:
            os.killpg(proc.pid, signal.SIGTERM)
            proc.wait(timeout=10)
        except ProcessLookupError:
            pass
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait(timeout=5)


@pytest.mark.slow
def test_voyage_run_to_stream_reproduces_batch(tmp_path, shared_voyage):
    """`pine voyage` on the real Seapath NMEA log -> `pine export` -> `pine estimate` on the same file: the stream
    (heading rate centred as the voyage stage's Savitzky-Golay, 5 fixes late) gives the batch predictions again."""
    from pine.stages import estimate, export
    from pine.stages.voyage import run_voyage

    uri = f"sqlite:///{tmp_path / 'mlruns' / 'mlflow.db'}"
    run_voyage(
        _compose(
            "voyage", ["data=nbp1406_nmea", "trainer.epochs=100", "figures=false", f"tracking.uri={uri}"]
        ),
        tmp_path / "voy",
    )
    export.run(
        _compose("export", ["source.stage=voyage", f"tracking.uri={uri}", "onnx.enabled=false"]),
        tmp_path / "exp",
    )
    info = json.loads((tmp_path / "exp" / "export.json").read_text())
    voyage_cfg = _compose("voyage", ["data=nbp1406_nmea"]).voyage
    assert (
        info["frame"]["crs"].startswith("EPSG:327") and info["frame"]["rot"] == "heading"
    )  # no ROT sentence: r from the heading
    assert info["frame"]["heading"] == voyage_cfg.heading  # true_north or grid, as the run transformed it
    assert info["dt"] == 1.0 and info["frame"]["rate_at"] == "center"
    nmea = shared_voyage / "openrvdas_NBP1406_s330-2014-08-01.nmea"
    metrics = estimate.run(
        _compose(
            "estimate",
            [
                f"model_uri={info['alias_uri']}",
                f"tracking.uri={uri}",
                "source.kind=file",
                f"source.path={nmea}",
                "output.path=e.csv",
                "log_run=false",
                "backend=torch",
            ],
        ),
        tmp_path / "est",
    )
    assert metrics["nmea/bad_total"] == 0
    stream = pd.read_csv(tmp_path / "est" / "e.csv")
    stream["time"] = pd.to_datetime(stream["time"], utc=True).astype("datetime64[ns, UTC]")
    batch = pd.read_parquet(tmp_path / "voy" / "predictions_test.parquet")
    batch["time"] = batch["time"].astype("datetime64[ns, UTC]")
    both = pd.merge_asof(
        batch.sort_values("time"),
        stream.sort_values("time"),
        on="time",
        direction="nearest",
        tolerance=pd.Timedelta("50ms"),
    )
    both = both.dropna(subset=["X"])
    assert len(both) >= 0.95 * len(batch)  # all but the last (window-1)/2 fixes of the log
    from pine.metrics import r2_score

    for f in "XYN":  # the same up to the resampling of jittered logger times (ms) inside the rate window
        scale = np.abs(both[f"{f}_pine"]).max()
        assert np.max(np.abs(both[f] - both[f"{f}_pine"])) <= 1e-2 * scale, f
        assert r2_score(both[f"{f}_pine"].to_numpy(), both[f].to_numpy()) > 0.999, f
