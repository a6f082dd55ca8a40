"""``pine estimate``: real-time force estimates from an NMEA 0183 stream (stdin, file, UDP on localhost).

The model comes from the registry (``model=models:/pine-kass@champion``, read as state dict + JSON, no pickle)
or a saved model directory. Each estimate is written (CSV or JSON lines: time, X, Y, N) and flushed the
moment the fix that completes it has arrived. Bad sentences are counted per reason and reported at the end
(stderr, ``metrics.json`` and, with ``log_run``, an MLflow run); they never stop the stream.
"""

from __future__ import annotations

import logging
import sys
import time
from pathlib import Path

from omegaconf import DictConfig, OmegaConf

from pine.config import plain
from pine.deploy.frame import FrameSpec
from pine.deploy.registry import load_model
from pine.deploy.sources import open_source
from pine.deploy.streaming import ModelCheck, StreamingEstimator, StreamMismatch
from pine.deploy.writers import EstimateWriter
from pine.stages.report import StageResult
from pine.voyage.nmea import NmeaAssembler

log = logging.getLogger("pine.estimate")


def _logs_to_stderr() -> None:
    """Estimates own stdout; Hydra's console log handler moves to stderr."""
    for logger in (logging.getLogger(), logging.getLogger("pine")):
        for h in logger.handlers:
            if isinstance(h, logging.StreamHandler) and getattr(h, "stream", None) is sys.stdout:
                h.setStream(sys.stderr)


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config: the stream's estimates written as they come; returns the result (a
    refused stream's counts are reported, then its refusal raised)."""
    out = Path(out)
    to_stdout = cfg.output.path in (None, "", "-")
    if to_stdout:
        _logs_to_stderr()
    t0 = time.perf_counter()
    model, deploy, onnx_path = load_model(cfg.model_uri, cfg.tracking)
    frame, dt = _frame(cfg, deploy)
    assembler, lines, writer, check = _stream_parts(cfg, out, model, deploy, frame, to_stdout)
    try:
        est = StreamingEstimator(
            model,
            frame,
            dt=dt,
            max_gap_s=cfg.max_gap_s,
            backend=str(cfg.backend),
            onnx_path=str(onnx_path) if onnx_path else None,
            on_estimate=writer.write,
            check=check,
        )
    except StreamMismatch:
        writer.close()
        raise
    t_load = time.perf_counter() - t0
    t1 = time.perf_counter()
    refused = _stream(est, lines, assembler, writer)
    wall = time.perf_counter() - t1
    metrics = {
        **{f"nmea/{k}": v for k, v in assembler.report().items()},
        **{f"stream/{k}": v for k, v in est.stats.summary().items()},
        **check.metrics(),
        "time/load_s": t_load,
        "time/stream_s": wall,
        "stream/backend": str(cfg.backend),
        "stream/dt": dt if dt else 0.0,
    }
    return StageResult(
        "estimate",
        metrics,
        run_name=f"estimate-{model.ship.get('name', '')}",
        tracked=bool(cfg.log_run),
        err_lines=_summary(metrics, assembler, est, str(cfg.backend)),
        error=refused,
    )


def _frame(cfg: DictConfig, deploy: dict):
    """(frame, resampling step or None): the model's deployment record, overridden by the stage's ``frame``."""
    given = {k: v for k, v in OmegaConf.to_container(cfg.frame, resolve=True).items() if v is not None}
    frame = FrameSpec.from_dict({**(deploy.get("frame") or {}), **given})
    dt = cfg.dt if cfg.dt is not None else deploy.get("dt")
    return frame, (dt if cfg.resample else None)


def _stream_parts(cfg: DictConfig, out: Path, model, deploy: dict, frame, to_stdout: bool):
    """(NMEA assembler, the source's lines, the estimate writer, the model check) of the stream."""
    oc = cfg.output
    assembler = NmeaAssembler(
        **plain(cfg.nmea)
    )  # the batch reader's options (pine.config.voyage.NmeaOptions)
    lines = open_source(**plain(cfg.source))  # its keywords are the source node's keys
    writer = EstimateWriter(
        oc.format,
        None if to_stdout else (out / oc.path if not Path(str(oc.path)).is_absolute() else oc.path),
        oc.time_format,
        with_std=getattr(model, "uncertainty", None) is not None,
    )
    check = ModelCheck(
        str(cfg.model_uri),
        model.ship.get("name", ""),
        deploy.get("dt"),
        frame,
        uses_position=bool({"x", "y"} & set(model.feature_names)),
        on_mismatch=cfg.check.on_mismatch,
        stream_ship=cfg.check.ship,
        rate_tolerance=float(cfg.check.rate_tolerance),
        fixes=int(cfg.check.fixes),
    )
    return assembler, lines, writer, check


def _stream(est, lines, assembler, writer):
    """Run the stream to its end (or the user's stop); the refusal of a mismatched stream, or None."""
    try:
        for _ in est.estimates(lines, assembler):
            pass  # the writer (on_estimate) has each estimate the moment it exists
    except KeyboardInterrupt:
        log.info("stopped by the user")
    except StreamMismatch as exc:  # the counts so far still go to metrics.json; then one line, exit 2
        return exc
    finally:
        writer.close()
    return None


def _summary(metrics: dict, assembler, est, backend: str) -> list[str]:
    """The stream's summary line for stderr and the first bad sentence of each reason."""
    report = assembler.report()
    bad = ", ".join(
        f"{k[4:]} {v}" for k, v in report.items() if k.startswith("bad_") and k != "bad_total" and v
    )
    summary = (
        f"pine estimate: {report['lines']} lines, {report['fixes']} fixes, {est.stats.estimates} estimates, "
        f"{report['bad_total']} bad sentences ({bad or 'none'}), "
        f"model step median {metrics.get('stream/step_ms_median', float('nan')):.3f} ms ({backend}), "
        f"line -> estimate p50 {metrics.get('stream/latency_ms_median', float('nan')):.3f} ms, "
        f"p99 {metrics.get('stream/latency_ms_p99', float('nan')):.3f} ms"
    )
    times = {k: v for k, v in est.stats.summary().items() if k.startswith(("time_", "clock_", "gaps")) and v}
    if times:
        summary += f"; time stamps: {', '.join(f'{k} {v}' for k, v in times.items())}"
    return [summary, *(f"  first {reason}: {line}" for reason, line in assembler.examples.items())]
