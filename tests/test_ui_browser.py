"""What a person sees in the MLflow UI over a store made by a tiny sweep and a `pine export` (the session's
``exported_run``, shared with the deploy and serve tests), checked in a real
browser (Playwright for Python driving Debian's chromium package; Playwright's own browser download is not
reachable here), and the same store checked through the MLflow API.

Screenshots go to ``$PINE_UI_SCREENSHOTS`` (default: ``outputs/ui-screenshots/`` in the checkout) and to the test's
tmp dir. The browser test is skipped with the reason when playwright or chromium is missing (``.ci/run``
installs chromium with apt-get).
"""

from __future__ import annotations

import os
import signal
import socket
import subprocess
import sys
import time
import urllib.request
from pathlib import Path

import pytest

from conftest import EXPORTED_JOBS as JOBS
from conftest import ROOT, copy_store

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def store(exported_run, tmp_path_factory):
    """The session's shared store (conftest ``exported_run``: a 2-job sweep of the simulation study, tiny, ideal
    sensors, and the export of its newest PINE(L_p+L_d) as pine-kass@champion), copied for this module."""
    tmp = tmp_path_factory.mktemp("ui_store")
    return {"uri": copy_store(exported_run, tmp), "artifacts": exported_run["artifacts"], "tmp": tmp}


def _runs(uri: str):
    import mlflow

    client = mlflow.MlflowClient(tracking_uri=uri)
    exp = client.get_experiment_by_name("pine-simulation")
    return client, exp, client.search_runs([exp.experiment_id], max_results=500)


def test_sweep_and_registry_as_stored(store):
    """The sweep parent carries the swept overrides, a summary table, the best job and the sweep's duration; its
    jobs are named by their overrides and hold the headline metrics; models are named by method; the registered
    version's source run is the training run; experiment and registered model are described."""
    client, exp, runs = _runs(store["uri"])
    parent = next(r for r in runs if r.data.tags.get("pine.role") == "sweep")
    jobs = [r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id]
    assert {j.info.run_name for j in jobs} == JOBS
    assert parent.data.params == {"sweep.loss.lambda_d": "0,1"}
    for job in jobs:
        assert {"pine_lp_ld/test/X/r2", "ekf/test/N/r2"} <= set(job.data.metrics)
        assert next(iter(job.data.metrics)) == "pine_lp_ld/test/X/r2"  # logged first: the UI's default axis
        assert job.data.params["loss.lambda_d"] in ("0", "1")
    summary = client.download_artifacts(parent.info.run_id, "sweep_summary.csv", str(store["tmp"]))
    import pandas as pd

    table = pd.read_csv(summary)
    assert set(table["job"]) == JOBS and "pine_lp_ld/test/X/r2" in table
    best = table.sort_values("pine_lp_ld/test/X/r2", ascending=False).iloc[0]
    assert parent.data.tags["pine.best_job"] == best["job"]
    assert parent.info.end_time >= max(j.info.start_time for j in jobs)  # not 14 ms: the sweep's duration
    import mlflow

    mlflow.set_tracking_uri(store["uri"])
    models = mlflow.search_logged_models(experiment_ids=[exp.experiment_id], output_format="list")
    assert {m.name for m in models} == {"pine_lp", "pine_lp_ld"}
    version = client.get_model_version_by_alias("pine-kass", "champion")
    trained = client.get_run(version.run_id)
    assert (
        trained.data.tags["pine.method"] == "pine_lp_ld" and trained.info.experiment_id == exp.experiment_id
    )
    assert client.get_registered_model("pine-kass").description.startswith("PINE force estimator")
    assert "pine simulation-study" in exp.tags["mlflow.note.content"]


def _chromium() -> str | None:
    try:
        out = subprocess.run(["dpkg", "-L", "chromium"], capture_output=True, text=True).stdout
    except FileNotFoundError:
        return None
    return next((line for line in out.splitlines() if line.endswith("lib/chromium/chromium")), None)


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.fixture(scope="module")
def ui(store):
    """`mlflow ui` on 127.0.0.1 over the store (the command the stages print), until the module ends."""
    port = _free_port()
    mlflow_bin = Path(sys.executable).with_name("mlflow")
    proc = subprocess.Popen(
        [
            str(mlflow_bin),
            "ui",
            "--backend-store-uri",
            store["uri"],
            "--default-artifact-root",
            str(store["artifacts"]),
            "--host",
            "127.0.0.1",
            "--port",
            str(port),
            "--workers",
            "1",
        ],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env={**os.environ, "MLFLOW_DISABLE_TELEMETRY": "true"},
        start_new_session=True,  # its own process group: the server's job workers end with it
    )
    url = f"http://127.0.0.1:{port}"
    for _ in range(240):
        try:
            urllib.request.urlopen(url + "/health", timeout=1)
            break
        except OSError:
            if proc.poll() is not None:
                pytest.fail(f"mlflow ui exited: {proc.stderr.read().decode()[-2000:]}")
            time.sleep(0.5)
    else:
        os.killpg(proc.pid, signal.SIGKILL)
        pytest.fail("mlflow ui did not answer within 120 s")
    yield url
    os.killpg(proc.pid, signal.SIGTERM)
    try:  # the server's job workers take up to ~25 s to honour SIGTERM; the store is the test's own
        proc.wait(timeout=3)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def page(ui):
    pw = pytest.importorskip(
        "playwright.sync_api", reason="playwright is not installed (pip install -e '.[dev]')"
    )
    exe = _chromium()
    if exe is None:
        pytest.skip(
            "the Debian chromium package is not installed (apt-get install -y chromium; .ci/run does it)"
        )
    with pw.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=exe, headless=True, args=["--no-sandbox"])
        pg = browser.new_page(viewport={"width": 1500, "height": 950})
        yield pg
        browser.close()


def _shots(tmp_path: Path) -> list[Path]:
    keep = Path(os.environ.get("PINE_UI_SCREENSHOTS", ROOT / "outputs" / "ui-screenshots"))
    keep.mkdir(parents=True, exist_ok=True)
    return [tmp_path, keep]


def _visit(page, url: str) -> None:
    # the UI keeps polling, so "networkidle" never comes: the page's load event, then each step waits for what
    # it reads (wait_for, _until)
    page.goto(url, wait_until="load")


def _until(page, probe, ok, timeout_s: float = 30.0):
    """``probe()`` polled every 0.2 s until ``ok(value)`` or the timeout; the last value (the caller asserts
    on it, so a page that never gets there fails with what it showed)."""
    deadline = time.monotonic() + timeout_s
    value = probe()
    while not ok(value) and time.monotonic() < deadline:
        page.wait_for_timeout(200)
        value = probe()
    return value


def _snap(page, dirs, name: str) -> None:
    for d in dirs:
        page.screenshot(path=str(Path(d) / f"{name}.png"), full_page=True)


def _model_training(page) -> None:
    """MLflow 3 opens an experiment in GenAI mode; the runs table is under "Model training"."""
    button = page.get_by_text("Model training", exact=True)
    grid = page.locator("[role=gridcell]")
    button.or_(grid).first.wait_for(timeout=60000)  # the page is drawn: either the mode switch or the runs
    if button.count():
        button.first.click()


def test_mlflow_ui_in_a_real_browser(store, ui, page, tmp_path):
    client, exp, runs = _runs(store["uri"])
    dirs = _shots(tmp_path)

    def body() -> str:
        return page.inner_text("body")

    parent = next(r for r in runs if r.data.tags.get("pine.role") == "sweep")
    jobs = {r.info.run_name: r for r in runs if r.data.tags.get("mlflow.parentRunId") == parent.info.run_id}

    _visit(page, f"{ui}/#/experiments")
    page.get_by_text("pine-simulation", exact=True).first.wait_for(timeout=60000)
    _snap(page, dirs, "1_experiments")
    assert "pine simulation-study" in _until(
        page, body, lambda t: "pine simulation-study" in t
    )  # its description

    _visit(page, f"{ui}/#/experiments/{exp.experiment_id}/runs")
    _model_training(page)
    page.get_by_text(parent.info.run_name).first.wait_for(timeout=60000)
    # the sweep parent's row: its expander (the button in the run-name cell) opens the jobs
    page.locator("[role=gridcell][col-id*='Run Name'] button").first.click()
    page.get_by_text(sorted(JOBS)[0], exact=True).first.wait_for(timeout=30000)
    text = _until(page, body, lambda t: parent.info.run_name in t and all(name in t for name in JOBS))
    _snap(page, dirs, "2_sweep_jobs")
    assert parent.info.run_name in text and all(name in text for name in JOBS), text[:2000]

    ids = [r.info.run_id for r in jobs.values()]
    runs_q = "%5B" + "%2C".join(f"%22{i}%22" for i in ids) + "%5D"
    _visit(page, f"{ui}/#/compare-runs?runs={runs_q}&experiments=%5B%22{exp.experiment_id}%22%5D")
    page.get_by_text("Show diff only").first.wait_for(timeout=60000)
    for toggle in page.get_by_text("Show diff only").all()[:2]:  # parameters, metrics
        toggle.click()

    def params_of(text):
        return text[text.find("Parameters") : text.find("Metrics", text.find("Show diff only"))]

    text = _until(page, body, lambda t: "ekf.engine" not in params_of(t) and "pine_lp_ld/test/X/r2" in t)
    _snap(page, dirs, "3_compare_diff_only")
    params = params_of(text)
    assert "loss.lambda_d" in params and "ekf.engine" not in params, params[:2000]
    assert "pine_lp_ld/test/X/r2" in text, text[:3000]
    # its parallel-coordinates plot by default: the differing params (sorted, at most 3) and the first metric
    # the runs share (MLflow's ParallelCoordinatesPlotPanel), the headline that the jobs log first
    page.get_by_text("Parallel Coordinates Plot", exact=True).first.click()
    titles = page.locator(".pcp-plot .parcoords .axis-title")
    titles.first.wait_for(timeout=30000)
    axes = ["loss.lambda_d", "pine_lp_ld/test/X/r2"]
    shown = _until(page, titles.all_text_contents, lambda t: t == axes)
    _snap(page, dirs, "3b_parallel_coordinates")
    assert shown == axes, shown

    job = next(iter(jobs.values()))
    _visit(page, f"{ui}/#/experiments/{exp.experiment_id}/runs/{job.info.run_id}/artifacts/fig6_test.png")
    img = page.locator("img[src^='blob:']")  # the artifact viewer renders the PNG from a blob
    img.first.wait_for(timeout=60000)
    loaded = _until(page, lambda: img.first.evaluate("i => i.complete && i.naturalWidth > 100"), bool)
    _snap(page, dirs, "4_figure_artifact")
    assert loaded

    version = client.get_model_version_by_alias("pine-kass", "champion")
    _visit(page, f"{ui}/#/models/pine-kass")
    page.get_by_text("PINE force estimator", exact=False).first.wait_for(timeout=60000)
    _snap(page, dirs, "5_registered_model")
    assert "champion" in _until(page, body, lambda t: "champion" in t)
    _visit(page, f"{ui}/#/models/pine-kass/versions/{version.version}")
    page.get_by_text("Source Run").first.wait_for(timeout=60000)
    trained = client.get_run(version.run_id)
    text = _until(page, body, lambda t: "champion" in t and trained.info.run_name in t)
    _snap(page, dirs, "6_model_version")
    assert "champion" in text and trained.info.run_name in text, text[:2000]
