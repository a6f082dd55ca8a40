"""The streaming estimator: fixes in, the model's forces on its time grid out, as soon as each exists."""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterable, Iterator

import numpy as np
import pandas as pd

from pine.deploy.frame import FrameSpec, StreamFrame, fix_channels
from pine.deploy.streaming.checks import ModelCheck, StreamMismatch, require_causal
from pine.deploy.streaming.clock import CLOCK_TOLERANCE_S, StreamClock
from pine.deploy.streaming.step import ForceStep, _Window, window_stream
from pine.deploy.streaming.telemetry import StreamStats
from pine.deploy.validate import check_fix
from pine.model.window import is_window
from pine.schema import TIMED_STATE_COLUMNS
from pine.voyage.nmea.assemble import NmeaAssembler

PRESENCE_FIXES = 10  # fixes without a channel the model reads before the stream is refused
# the dataset channels a stream gives a model beyond the states, and the sentences that carry them
CHANNEL_SOURCES = {"delta": "rudder: NMEA RSA, NMEA 2000 PGN 127245", "n": "revolutions: RPM, PGN 127488"}


def stream_channels(model) -> list[str]:
    """The dataset columns beyond the timed states that a window ``model`` reads (delta, n:
    :func:`pine.deploy.frame.fix_channels`); a ValueError for one the stream does not carry."""
    extra = [c for c in model.feature_columns if c not in TIMED_STATE_COLUMNS]
    # a window model reads them from each state row (WindowStream); a pointwise one from the grid's states only
    bad = [c for c in extra if c not in CHANNEL_SOURCES or not is_window(getattr(model, "spec", None))]
    if bad:
        raise ValueError(
            f"the model needs column(s) {bad}, which an NMEA stream does not carry (it gives position, "
            f"velocity, heading and {list(CHANNEL_SOURCES)})"
        )
    return extra


class StreamingEstimator:
    """Fixes -> estimates on the model's grid. ``dt``: grid step [s] (None: one estimate per fix).

    ``on_estimate(t, X, Y, N[, X_std, Y_std, N_std], valid=...)`` is called for every estimate the moment it
    exists (the standard deviations when the model has an uncertainty head; ``valid`` false while a window
    model's in-model EKF warms up, :mod:`pine.ekf.warmup`); ``check`` compares the model with the stream
    (:class:`ModelCheck`; None: no comparison). The estimates returned are tuples
    (t, X, Y, N[, X_std, Y_std, N_std], valid): warm-up estimates are flagged, never left out.
    """

    def __init__(
        self,
        model,
        frame: FrameSpec,
        dt: float | None = 1.0,
        max_gap_s: float | None = None,
        backend: str = "torch",
        onnx_path: str | None = None,
        on_estimate: Callable[[float, float, float, float], None] | None = None,
        check: ModelCheck | None = None,
    ):
        require_causal(model)
        self.channels = stream_channels(model)
        self.columns = [*TIMED_STATE_COLUMNS, *self.channels]  # what each state row carries
        self.model = model
        self.frame = StreamFrame(frame)
        self.dt = None if dt in (None, 0) else float(dt)
        self.max_gap_s = float(max_gap_s) if max_gap_s else (10.0 * self.dt if self.dt else None)
        self.step = ForceStep(model, backend, onnx_path)
        spec = getattr(model, "spec", None)
        # a window model (real-time PINE) keeps its own filter and window: pine.model.window.WindowStream
        self.window_stream = window_stream(spec, self.dt)
        self.window = (
            (spec.history * spec.history_stride + 1) if self.window_stream is None and spec is not None else 1
        )
        self._grid: list = []
        self._prev: dict | None = None
        self._t0: float | None = None
        self._k = 0
        self.clock = StreamClock(self.max_gap_s)
        self.check = check
        self.on_estimate = on_estimate
        self.stats = StreamStats()
        self._received = 0.0  # perf_counter() when the line being processed arrived
        if check is not None:
            check.start()

    def _restart(self) -> None:
        self._grid.clear()
        self._t0 = None
        self.frame.reset()
        self._prev = None
        if self.window_stream is not None:
            self.window_stream.reset()

    def estimates(self, lines: Iterable[str | bytes], assembler: NmeaAssembler) -> Iterator[tuple]:
        """(t, X, Y, N) for every estimate the NMEA ``lines`` complete, as each completes (bad lines are counted in
        ``assembler``): what ``pine estimate`` runs on its source. A line's ``received`` attribute (a
        :class:`pine.deploy.sources.Line`) is the start of its latency, else the moment it is taken here."""
        clock = None
        for line in lines:
            self._received = getattr(line, "received", None) or time.perf_counter()
            fix = assembler.feed(line)
            now = assembler.now()
            if now is not None:
                if clock is not None:
                    if now < clock - CLOCK_TOLERANCE_S:
                        self.stats.events["clock_back"] += 1
                    elif self.max_gap_s is not None and now - clock > self.max_gap_s:
                        self.stats.events["clock_jumps"] += 1
                clock = now
            if fix is not None:
                yield from self.push_fix(fix)

    def push_fix(self, fix) -> list[tuple]:
        """Consume one fix; return the estimates (t, X, Y, N[, X_std, Y_std, N_std], valid) it completes (0, 1 or a
        few; a window model's estimate is for t - lag, and its first ones come together once its filter has its
        initial samples)."""
        self.stats.fixes += 1
        problem = check_fix(fix)
        if problem is not None:
            self.stats.dropped[f"invalid_{problem[0]}_{problem[1]}"] += 1
            return []
        action = self.clock.admit(float(fix.time))
        if action == "drop":
            self.stats.dropped[self.clock.reason] += 1
            return []
        if action == "restart":  # no states invented across a hole: grid, history and heading rate restart
            if self.clock.reason == "gap":
                self.stats.gaps += 1
            else:
                self.stats.events[self.clock.reason] += 1
            self._restart()
        if self.channels and self._lacks(fix):
            return []
        self.stats.fixes_used += 1
        if self.check is not None:
            self.check.observe(fix)
        state = self.frame.push(fix)
        if state is None:
            return []
        prev, self._prev = self._prev, state
        if self.dt is None:
            return self._estimate(state)
        if self._t0 is None:  # the grid t0 + k dt starts at the first state (or the first after a gap)
            self._t0, self._k = state["t"], 0
            return self._estimate_at(state["t"], prev, state)
        out = []
        tol = 1e-6 * self.dt  # k dt, not a running sum: no drift over a long voyage
        while self._t0 + (self._k + 1) * self.dt <= state["t"] + tol:
            self._k += 1
            out.extend(self._estimate_at(min(self._t0 + self._k * self.dt, state["t"]), prev, state))
        return out

    def _lacks(self, fix) -> bool:
        """Whether ``fix`` lacks a channel the model reads (dropped, counted as ``no_<channel>``); a stream whose
        first ``PRESENCE_FIXES`` fixes all lacked it is refused (StreamMismatch: one line, exit 2)."""
        have = fix_channels(fix)
        missing = [c for c in self.channels if c not in have]
        if not missing:
            return False
        for c in missing:
            self.stats.dropped[f"no_{c}"] += 1
        if not self.stats.fixes_used and self.stats.fixes >= PRESENCE_FIXES:
            raise StreamMismatch(
                "stream",
                f"the model reads {missing} ({', '.join(CHANNEL_SOURCES[c] for c in missing)}), which none of "
                f"the first {PRESENCE_FIXES} fixes carried",
                rule="channel_missing",
            )
        return True

    def _estimate_at(self, t: float, a: dict | None, b: dict) -> list[tuple]:
        if a is None or b["t"] <= a["t"]:
            row = dict(b, t=t)
        else:
            w = (t - a["t"]) / (b["t"] - a["t"])
            row = {k: a[k] + w * (b[k] - a[k]) for k in self.columns}
            row["t"] = t
        return self._estimate(row)

    def _estimate(self, row: dict) -> list[tuple]:
        """The estimates the state ``row`` completes: none while a history window fills, one, or (a window
        model) those for t - lag."""
        if self.window_stream is not None:
            return self._window_estimates(row)
        self._grid.append([row[k] for k in TIMED_STATE_COLUMNS])
        if len(self._grid) > self.window:
            del self._grid[0]
        elif len(self._grid) < self.window:  # the history window is not full yet: its rates would be padded
            self.stats.warmup += 1
            return []
        t0 = time.perf_counter()
        window = np.asarray(self._grid, dtype=np.float64)
        try:
            feats = self.model.features(_Window(window))[-1:]
        except (AttributeError, TypeError):  # a feature code that needs a real DataFrame
            feats = self.model.features(pd.DataFrame(window, columns=list(TIMED_STATE_COLUMNS)))[-1:]
        X, Y, N = self.step(feats)[0]
        est = self._finish((float(row["t"]), float(X), float(Y), float(N), *self._std(feats), True), t0)
        return [] if est is None else [est]

    def _std(self, feats: np.ndarray) -> tuple:
        """(X_std, Y_std, N_std) of one feature row when the model has an uncertainty head, else ()."""
        std = getattr(self.model, "std", None)
        S = std(np.asarray(feats, dtype=float).reshape(1, -1)) if std is not None else None
        return tuple(float(v) for v in S[0]) if S is not None else ()

    def _window_estimates(self, row: dict) -> list[tuple]:
        """The estimates for t - lag that the state ``row`` at t completes (with their standard deviations)."""
        t0 = time.perf_counter()
        out = []
        for t_est, feats, valid in self.window_stream.push_flagged(row):
            F = self.step(feats[None, :].astype(np.float32))[0]
            est = self._finish((t_est, *(float(v) for v in F), *self._std(feats), valid), t0)
            if est is not None:
                out.append(est)
            t0 = time.perf_counter()
        return out

    def _finish(self, est: tuple, t0: float) -> tuple | None:
        """Count, time and hand on one estimate (t, X, Y, N[, std], valid); None for a non-finite force (counted)."""
        self.stats.step.add(time.perf_counter() - t0)
        if not all(math.isfinite(v) for v in est[1:4]):
            self.stats.nonfinite += 1
            return None
        self.stats.estimates += 1
        if self.on_estimate is not None:
            self.on_estimate(*est[:-1], valid=est[-1])
        self.stats.latency.add(time.perf_counter() - self._received)
        return est
