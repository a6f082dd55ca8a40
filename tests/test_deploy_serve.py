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

ROOT = Path(__file__).resolve().parents[1]
TINY = ["train_maneuver.duration=150", "test_maneuver.duration=150", "simulator.dt=0.5", "trainer.epochs=40", "trainer.val_every=20", "figures=false"]
SERVE_STARTUP_S = 45.0  # bounded wait for the server (it answered after ~16 s on the loaded 2-core machine)


def _compose(name, overrides):
    from hydra import compose, initialize_config_dir
    from hydra.core.global_hydra import GlobalHydra

    GlobalHydra.instance().clear()
    try:
        with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
            return compose(config_name=name, overrides=overrides)
    finally:
        GlobalHydra.instance().clear()


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _post(url: str, frame: pd.DataFrame) -> pd.DataFrame:
    body = json.dumps({"dataframe_split": {"columns": list(frame.columns), "data": frame.to_numpy().tolist()}}).encode()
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
    simulation.run(_compose("simulation", TINY + [f"tracking.uri={uri}"]), tmp_path / "sim")
    result = export.run(_compose("export", ["source.stage=simulation", f"tracking.uri={uri}"]), tmp_path / "export")
    assert result["model_uri"] == "models:/pine-kass@champion"
    info = json.loads((tmp_path / "export" / "export.json").read_text())
    mlflow.set_tracking_uri(uri)
    trained = mlflow.get_run(info["provenance"]["run_id"])
    assert trained.data.tags["pine.method"] == "pine_lp_ld" and info["provenance"]["stage_run_id"] == trained.data.tags["mlflow.parentRunId"]
    assert registry.locate_model(trained)[1] == "pine_model"  # source.run_id=<that run> resolves to the same artifacts
    model = PineModel.load(tmp_path / "sim" / "models" / "pine_lp_ld")  # the same model as in the run dir

    port = _free_port()
    env = {**os.environ, "MLFLOW_TRACKING_URI": uri, "PATH": f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}"}
    cmd = [str(Path(sys.executable).parent / "mlflow"), "models", "serve", "-m", "models:/pine-kass@champion", "--env-manager", "local",
           "-h", "127.0.0.1", "-p", str(port), "-w", "1"]
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True)
    try:
        deadline = time.monotonic() + SERVE_STARTUP_S
        while True:
            assert proc.poll() is None, f"mlflow models serve exited: {proc.stdout.read().decode(errors='replace')[-2000:]}"
            try:
                with urllib.request.urlopen(f"http://127.0.0.1:{port}/ping", timeout=2) as r:
                    if r.status == 200:
                        break
            except (urllib.error.URLError, ConnectionError, OSError):
                pass
            assert time.monotonic() < deadline, f"server not up after {SERVE_STARTUP_S} s"
            time.sleep(0.5)
        states = pd.DataFrame({"u": [7.9, 7.5], "v": [0.1, -0.3], "r": [0.001, -0.004], "x": [100.0, 900.0], "y": [5.0, -40.0], "psi": [0.05, -0.2]})
        got = _post(f"http://127.0.0.1:{port}/invocations", states)
        want = model.predict(states)
        for f in "XYN":
            np.testing.assert_allclose(got[f].to_numpy(), want[f], rtol=1e-6)
        voyage = pd.DataFrame({"time": [1.7e9, 1.7e9 + 1, 1.7e9 + 2], "lat": [37.3, 37.30005, 37.3001], "lon": [126.4, 126.40003, 126.40006],
                               "sog": [15.0, 15.1, 15.1], "cog": [25.0, 25.5, 26.0], "hdg": [24.0, 24.2, 24.6], "rot": [12.0, 18.0, 24.0]})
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
