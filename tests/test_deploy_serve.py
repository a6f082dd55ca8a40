"""End to end: a finished `pine simulation` run -> `pine export` (latest run of the stage) -> `mlflow models serve`
on 127.0.0.1, started by docs/deployment.md's own command -> its curl requests and real HTTP requests in both
input schemas, answered as the model answers; bad requests answered with HTTP 400 naming row, column, rule."""

from __future__ import annotations

import json
import os
import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from conftest import compose_config as _compose
from conftest import copy_store, fresh_mlflow
from pine.deploy.serve import free_port
from test_deploy import VOYAGE

ROOT = Path(__file__).resolve().parents[1]
SERVE_STARTUP_S = (
    90.0  # bounded wait for the server (it answered after ~16-40 s on the loaded 2-core machine)
)
DEPLOYMENT = ROOT / "docs" / "deployment.md"  # the README's Deployment section, moved


def deployment_commands() -> list[str]:
    """The shell commands of docs/deployment.md's first code block, continuation lines joined, comments left
    out."""
    text = DEPLOYMENT.read_text()
    section = text[text.index("# Deployment") :]
    begin = section.index("```bash") + len("```bash")
    block = section[begin : section.index("```", begin)]
    commands, current = [], ""
    for line in block.splitlines():
        current = f"{current} {line.strip()}" if current else line.strip()
        if current.endswith("\\"):
            current = current[:-1].rstrip()
            continue
        if current and not current.startswith("#"):
            commands.append(current)
        current = ""
    return commands


def _readme_shell(command: str, cwd: Path, port: int, **popen) -> subprocess.Popen:
    """A command of docs/deployment.md through bash in ``cwd`` (the project root the page assumes: .venv,
    mlruns), the page's port 5001 moved to ``port`` (tests of several engineers run at once on one machine)."""
    env = {**os.environ, "PINE_HOME": str(cwd), "PINE_NUM_THREADS": "1"}
    return subprocess.Popen(
        ["bash", "-c", re.sub(r"\b5001\b", str(port), command)], cwd=cwd, env=env, **popen
    )


def _curl(command: str, cwd: Path, port: int) -> tuple[int, dict]:
    """(HTTP status, JSON) of a curl command of the page, run as written (with curl's status code appended);
    without curl on the machine, its -d payload is posted to its URL as curl would."""
    if shutil.which("curl"):
        proc = _readme_shell(command + " -w '\\n%{http_code}'", cwd, port, stdout=subprocess.PIPE, text=True)
        out, _ = proc.communicate(timeout=60)
        body, _, code = out.rpartition("\n")
        return int(code), json.loads(body)
    args = shlex.split(command)
    from pine.deploy.serve import post

    return post(f"http://127.0.0.1:{port}", args[args.index("-d") + 1].encode())


def _finite_predictions(answer: dict) -> pd.DataFrame:
    got = pd.DataFrame(answer["predictions"])
    assert len(got) and np.isfinite(got[["X", "Y", "N"]].to_numpy()).all(), answer
    return got


# the requests that got a 200 with NaN or a wrong force, or a misleading message: (table, row, column, rule)
_TWO = {
    "u": [7.9, 7.9],
    "v": [0.1, 0.1],
    "r": [0.001, 0.001],
    "x": [0.0, 0.8],
    "y": [0.0, 0.0],
    "psi": [0.0, 0.0],
}
SERVED_REFUSALS = [
    ({**_TWO, "t": [0.0, 0.1], "u": [7.9, float("inf")]}, 1, "u", "not_finite"),
    ({**_TWO, "t": [0.0, 0.0]}, 1, "t", "time_duplicate"),
    ({**_TWO, "t": [0.1, 0.0]}, 1, "t", "time_decreasing"),
    ({**_TWO, "t": [0.0, 0.1], "v": [0.1, None]}, 1, "v", "missing"),
]


@pytest.mark.slow
def test_simulation_run_to_served_model_and_the_readme_commands(tmp_path, exported_run):
    """`pine simulation-study` -> `pine export` (the session's ``exported_run``, its store copied to the page's
    $PWD/mlruns/mlflow.db) -> docs/deployment.md's own `mlflow models serve` line on 127.0.0.1 -> the page's curl
    commands (HTTP 200, finite forces), its replay and stdin `pine estimate` commands; the
    issue's bad requests get an HTTP 400 whose top-level message names the row, the column and the rule."""
    import mlflow

    from pine.deploy import registry
    from pine.deploy.frame import FrameSpec, states_from_log
    from pine.deploy.serve import invocation, load, post, stop, wait_for_ping
    from pine.deploy.soak import synthetic_log
    from pine.model import PineModel
    from pine.stages import export
    from pine.stages.report import reported

    uri = copy_store(exported_run, tmp_path)  # the page's $PWD/mlruns/mlflow.db, PWD = tmp_path
    info = exported_run["info"]  # pine export's export.json: the latest run of the simulation stage
    assert info["alias_uri"] == "models:/pine-kass@champion" and info["provenance"]["stage"] == "simulation"
    mlflow.set_tracking_uri(uri)
    trained = mlflow.get_run(info["provenance"]["run_id"])
    assert (
        trained.data.tags["pine.method"] == "pine_lp_ld"
        and info["provenance"]["stage_run_id"] == trained.data.tags["mlflow.parentRunId"]
    )
    assert (
        registry.locate_model(trained)[1] == "pine_model"
    )  # source.run_id=<that run> resolves to the same artifacts
    model = PineModel.load(exported_run["model_dir"])  # the same model as in the run dir
    deploy = json.loads(
        next(Path(mlflow.artifacts.download_artifacts(info["alias_uri"])).rglob("deploy.json")).read_text()
    )
    assert deploy["ship"]["name"] == "kass" and deploy["dt"] == 0.5 and deploy["frame"]["origin"] == "first"
    assert deploy["trained_on"] == {"stage": "simulation", "data": "simulated", "history_window": 0}

    commands = deployment_commands()
    serve = " && ".join(
        c for c in commands if c.startswith("export MLFLOW_TRACKING_URI=") or " mlflow models serve " in c
    )
    curls = [c for c in commands if c.startswith("curl ")]
    assert "mlflow models serve -m models:/pine-kass@champion" in serve and len(curls) == 2
    (tmp_path / ".venv").symlink_to(Path(sys.prefix))  # the page runs from the project root: $PWD/.venv
    port = free_port()
    url = f"http://127.0.0.1:{port}"
    proc = _readme_shell(
        serve, tmp_path, port, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, start_new_session=True
    )
    try:
        wait_for_ping(url, proc, SERVE_STARTUP_S)
        for command in curls:  # the page's requests, as written
            code, answer = _curl(command, tmp_path, port)
            assert code == 200, answer
            assert list(_finite_predictions(answer)["row"]) == [0, 1, 2]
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
        code, answer = post(url, invocation(states))
        got, want = _finite_predictions(answer), model.predict(states)
        for f in "XYN":
            np.testing.assert_allclose(got[f].to_numpy(), want[f], rtol=1e-6)
        voyage = pd.DataFrame(VOYAGE)
        code, answer = post(url, invocation(voyage))
        got_v = _finite_predictions(answer)
        want_v = model.predict(states_from_log(voyage, FrameSpec.from_dict(info["frame"])))
        for f in "XYN":
            np.testing.assert_allclose(got_v[f].to_numpy(), want_v[f], rtol=1e-6)
        for table, row, column, rule in SERVED_REFUSALS:  # what the client sees: a 400 and a message
            code, answer = post(url, invocation(pd.DataFrame(table)))
            assert code == 400 and answer["error_code"] == "INVALID_PARAMETER_VALUE", answer
            assert (
                f"row {row}, column {column!r}" in answer["message"] and f"[rule {rule}]" in answer["message"]
            )
        sentinel = voyage.assign(sog=[15.0, 102.3, 15.1], hdg=[24.0, 24.2, 511.0])
        code, answer = post(url, invocation(sentinel))
        assert (
            code == 400 and "row 1, column 'sog': 102.3 is the AIS 'not available' code" in answer["message"]
        )
        code, answer = post(url, invocation(sentinel, {"on_invalid": "skip"}))
        assert code == 200 and list(_finite_predictions(answer)["row"]) == [0]
        code, answer = post(url, b'{"dataframe_split": {"columns": ["u","v","r","x","y","psi"], "data": []}}')
        assert code == 400 and "[rule no_rows]" in answer["message"]
        busy = load(
            url, invocation(states), clients=4, requests=10, max_s=60
        )  # concurrent clients, all answered
        assert busy["ok"] == busy["requests"] == 40, busy
    finally:
        stop(proc)

    # the page's stream commands: a voyage log -> NMEA (replay), then stdin -> pine estimate -> stdout, with the
    # model they name registered (here the same small model, recorded at the log's 1 s)
    reported(export.run)(
        _compose(
            "export",
            [
                f"source.path={exported_run['model_dir']}",
                f"tracking.uri={uri}",
                "name=pine-kass-voyage",
            ]
            + ["dt=1.0", "onnx.enabled=false", "verify=false"],
        ),
        tmp_path / "export_voyage",
    )
    log = tmp_path / "outputs" / "synthetic_voyage" / "voyage_log.parquet"
    log.parent.mkdir(parents=True)
    synthetic_log(120).to_parquet(log)
    replay = next(c for c in commands if c.startswith("python -m pine.deploy.replay") and "--nmea" in c)
    stdin = next(c for c in commands if c.startswith("cat voyage.nmea | pine estimate"))
    for command in (replay, stdin):  # "from the virtual environment" (README, Two commands): activated
        run = _readme_shell(
            "source .venv/bin/activate && " + command,
            tmp_path,
            port,
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        out, err = run.communicate(timeout=300)
        assert run.returncode == 0, err
    rows = [json.loads(line) for line in out.splitlines()]
    assert len(rows) == 120 and all(np.isfinite([r["X"], r["Y"], r["N"]]).all() for r in rows)
    assert "120 fixes, 120 estimates, 0 bad sentences" in err


@pytest.mark.slow
def test_voyage_run_to_stream_reproduces_batch(tmp_path, shared_voyage, mlflow_template):
    """`pine voyage` on the real Seapath NMEA log -> `pine export` -> `pine estimate` on the same file: the stream
    (heading rate centred as the voyage stage's Savitzky-Golay, 5 fixes late) gives the batch predictions again."""
    from pine.stages import estimate, export
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage

    run_voyage = reported(run_voyage)

    uri = fresh_mlflow(mlflow_template, tmp_path)
    run_voyage(
        _compose(
            "voyage", ["data=nbp1406_nmea", "trainer.epochs=100", "figures=false", f"tracking.uri={uri}"]
        ),
        tmp_path / "voy",
    )
    reported(export.run)(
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
    metrics = reported(estimate.run)(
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
