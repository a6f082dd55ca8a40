"""A registered PINE served by ``mlflow models serve`` on 127.0.0.1, and a bounded load test against it.

:class:`ServedModel` starts the server exactly as the README does (``--env-manager local -h 127.0.0.1``),
waits for ``/ping`` and stops the whole process group on exit; :func:`load` sends the same request from
``clients`` threads (one keep-alive connection each), bounded in count and in time, and reports requests/s
and latency percentiles. Used by the served-model tests and ``benchmarks/bench_serve.py``; loopback only.
"""

from __future__ import annotations

import http.client
import json
import os
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time
import urllib.error
import urllib.request
from pathlib import Path

import numpy as np

HOST = "127.0.0.1"  # servers started here listen on the loopback interface only


def free_port() -> int:
    with socket.socket() as s:
        s.bind((HOST, 0))
        return s.getsockname()[1]


def wait_for_ping(url: str, proc: subprocess.Popen, startup_s: float) -> None:
    """Poll ``<url>/ping`` until 200; a server that exits or stays silent for ``startup_s`` raises."""
    deadline = time.monotonic() + startup_s
    while True:
        if proc.poll() is not None:
            log = getattr(proc, "log_path", None)
            out = Path(log).read_text(errors="replace")[-3000:] if log else ""
            raise RuntimeError(f"mlflow models serve exited ({proc.returncode}): {out}")
        try:
            with urllib.request.urlopen(f"{url}/ping", timeout=2) as r:
                if r.status == 200:
                    return
        except (urllib.error.URLError, ConnectionError, OSError):
            pass
        if time.monotonic() > deadline:
            raise RuntimeError(f"{url}: no answer to /ping after {startup_s:.0f} s")
        time.sleep(0.5)


def stop(proc: subprocess.Popen) -> None:
    """SIGTERM to the server's process group (uvicorn and its workers), SIGKILL after 10 s."""
    if proc.poll() is not None:
        return
    try:
        os.killpg(proc.pid, signal.SIGTERM)
        proc.wait(timeout=10)
    except ProcessLookupError:
        pass
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait(timeout=5)


class ServedModel:
    """``with ServedModel("models:/pine-kass@champion", tracking_uri) as url: ...``: the model served on
    127.0.0.1 (a free port unless given), ``workers`` server workers, stopped on exit."""

    def __init__(
        self,
        model_uri: str,
        tracking_uri: str,
        port: int | None = None,
        workers: int = 1,
        startup_s: float = 120.0,
    ):
        self.model_uri, self.tracking_uri = model_uri, tracking_uri
        self.port = port or free_port()
        self.workers, self.startup_s = int(workers), float(startup_s)
        self.url = f"http://{HOST}:{self.port}"
        self.proc: subprocess.Popen | None = None

    def __enter__(self) -> str:
        bindir = Path(sys.executable).parent
        env = {
            **os.environ,
            "MLFLOW_TRACKING_URI": self.tracking_uri,
            "PATH": f"{bindir}{os.pathsep}{os.environ.get('PATH', '')}",
        }
        cmd = [str(bindir / "mlflow"), "models", "serve", "-m", self.model_uri, "--env-manager", "local"]
        cmd += ["-h", HOST, "-p", str(self.port), "-w", str(self.workers)]
        # the server logs every request: to a file, since a pipe nobody reads fills after ~64 KB (some 800
        # requests) and then blocks the server in its logging call
        self.log = tempfile.NamedTemporaryFile(prefix="pine-serve-", suffix=".log", delete=False)
        self.proc = subprocess.Popen(
            cmd, env=env, stdout=self.log, stderr=subprocess.STDOUT, start_new_session=True
        )
        self.proc.log_path = self.log.name
        try:
            wait_for_ping(self.url, self.proc, self.startup_s)
        except BaseException:
            stop(self.proc)
            raise
        return self.url

    def __exit__(self, *exc) -> None:
        if self.proc is not None:
            stop(self.proc)
            self.log.close()
            Path(self.log.name).unlink(missing_ok=True)


def invocation(frame, params: dict | None = None) -> bytes:
    """The JSON body of ``/invocations`` for a DataFrame (``dataframe_split``), with optional ``params``."""
    body = {
        "dataframe_split": {"columns": [str(c) for c in frame.columns], "data": frame.to_numpy().tolist()}
    }
    if params:
        body["params"] = params
    return json.dumps(body).encode()


def post(url: str, body: bytes, timeout: float = 30.0) -> tuple[int, dict]:
    """(HTTP status, JSON answer) of one POST to ``<url>/invocations``."""
    req = urllib.request.Request(
        f"{url}/invocations", data=body, headers={"Content-Type": "application/json"}, method="POST"
    )
    try:
        with urllib.request.urlopen(req, timeout=timeout) as resp:
            return resp.status, json.loads(resp.read())
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read() or b"{}")


def load(
    url: str, body: bytes, clients: int, requests: int, max_s: float = 60.0, timeout: float = 30.0
) -> dict:
    """``clients`` threads each send up to ``requests`` POSTs of ``body`` on a keep-alive connection, all
    stopping at ``max_s``. Returns requests, ok (HTTP 200), errors, wall_s, rps (answered / wall),
    p50_ms, p99_ms, max_ms (per request)."""
    host, port = url.split("//", 1)[1].split(":")
    if host != HOST:
        raise ValueError(f"load tests go to {HOST} only, not {host}")
    deadline = time.monotonic() + max_s
    times: list[list[float]] = [[] for _ in range(clients)]
    status: list[list[int]] = [[] for _ in range(clients)]
    start = threading.Barrier(clients + 1)

    def client(k: int) -> None:
        conn = http.client.HTTPConnection(host, int(port), timeout=timeout)
        start.wait()
        try:
            for _ in range(requests):
                if time.monotonic() > deadline:
                    break
                t0 = time.perf_counter()
                try:
                    conn.request("POST", "/invocations", body, {"Content-Type": "application/json"})
                    resp = conn.getresponse()
                    resp.read()
                    code = resp.status
                except (OSError, http.client.HTTPException):
                    conn.close()
                    conn = http.client.HTTPConnection(host, int(port), timeout=timeout)
                    code = 0
                times[k].append(time.perf_counter() - t0)
                status[k].append(code)
        finally:
            conn.close()

    threads = [threading.Thread(target=client, args=(k,), daemon=True) for k in range(clients)]
    for t in threads:
        t.start()
    start.wait()
    t0 = time.perf_counter()
    for t in threads:
        t.join(max_s + timeout + 5)
    wall = time.perf_counter() - t0
    lat = np.array([x for per in times for x in per]) * 1e3
    codes = [c for per in status for c in per]
    ok = sum(c == 200 for c in codes)
    return {
        "clients": clients,
        "requests": len(codes),
        "ok": ok,
        "errors": len(codes) - ok,
        "wall_s": wall,
        "rps": ok / wall if wall > 0 else 0.0,
        "p50_ms": float(np.percentile(lat, 50)) if lat.size else float("nan"),
        "p99_ms": float(np.percentile(lat, 99)) if lat.size else float("nan"),
        "max_ms": float(lat.max()) if lat.size else float("nan"),
    }
