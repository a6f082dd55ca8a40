"""Real-time estimation: NMEA lines in, one (time, X, Y, N) per model time step out, as soon as possible.

Pipeline per line: :class:`~pine.voyage.nmea.NmeaAssembler` (fix when position, velocity and heading are
fresh) -> the fix's row rules (:func:`pine.deploy.validate.check_fix`) and the stream's time rules
(:class:`StreamClock`) -> :class:`~pine.deploy.frame.StreamFrame` (body-frame state) -> resampling onto the
model's time grid (linear interpolation between the last two states) -> the model's own ``features`` on the
short window it needs (its history) -> forces.

**Time rules** (:class:`StreamClock`, on the times of the fixes; every dropped fix is counted by reason):

- a fix at the time of the last accepted one is dropped (``time_repeat``); a fix before it is dropped
  (``time_back``): estimates never go back in time;
- a step longer than ``max_gap_s`` (a hole in the log, or a time stamp that jumps) restarts the state like a
  gap (``gaps``): the grid, the history window and the heading rate start again; no state is invented;
- right after such a jump, a fix back between the time before the jump and the jumped time shows that the
  jumped stamp was the corrupt one: the stream restarts on the old timeline (``time_outlier``);
- :data:`RESYNC_FIXES` fixes in a row behind the last accepted one that advance among themselves are a clock
  that was set back: the stream restarts on the new timeline (``time_resync``).

The line clock (:meth:`pine.voyage.nmea.NmeaAssembler.now` after each line) is watched too: a step back by
more than :data:`CLOCK_TOLERANCE_S` (``clock_back``) or forward by more than ``max_gap_s`` (``clock_jumps``)
is counted even where it dated no fix (e.g. one corrupted stamp on a ZDA line). Unreadable stamps are the
parser's ``bad_stamp``.

**Warm-up**: a model with a history window gets no estimate until the window holds history x stride + 1
grid states since the (re)start (``warmup``), so no rate is computed from a padded window. An estimate that
is not finite is dropped and counted (``nonfinite``). Counts add up: ``fixes`` = ``fixes_used`` +
``invalid_*`` + ``time_repeat`` + ``time_back``.

**The model against the stream** (:class:`ModelCheck`, ``check.*``): the model's ship against the stream's
(``check.ship``, when given), its sample time against the measured fix interval (median of the first
``check.fixes`` intervals; a stream slower than ``check.rate_tolerance`` x dt is a mismatch), and, for a
model with x, y inputs, its projection (UTM zone) against the first fix. ``check.on_mismatch``: ``refuse``
(:class:`StreamMismatch`, one line and exit 2 at the CLI), ``warn`` or ``off``.

**Latency**: from the moment a line is received (the source's ``received`` stamp: a UDP datagram's arrival,
a line read) to the moment the estimate it completes has been written and flushed (``on_estimate``
returned): p50 / p99 / max in :meth:`StreamStats.summary`, kept in a fixed-size histogram (constant memory
however long the stream runs).

State kept: the assembler's latest fields, the previous state, and the last ``history * stride + 1`` grid
states. The estimate for grid time t_k is written when the first fix at or after t_k arrives.
"""

from __future__ import annotations

import logging
import math
import statistics
import time
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pine.deploy.frame import FrameSpec, StreamFrame
from pine.deploy.validate import InvalidInput, check_fix
from pine.errors import ConfigError
from pine.schema import TIMED_STATE_COLUMNS
from pine.voyage.nmea.assemble import NmeaAssembler

log = logging.getLogger("pine.estimate")

RESYNC_FIXES = 3  # fixes in a row behind the last accepted one (advancing) that reset the stream's clock
CLOCK_TOLERANCE_S = 1.0  # a line clock step back by more than this is counted (multiplexers reorder a little)
ON_MISMATCH = ("refuse", "warn", "off")


class LatencyHistogram:
    """Durations [s] in log-spaced bins (1 us .. 100 s, 2.3 % wide) plus the exact maximum: quantiles in
    constant memory, however many values are added."""

    LO, DECADES, PER_DECADE = 1e-6, 8, 100

    def __init__(self):
        self.counts = np.zeros(self.DECADES * self.PER_DECADE + 2, dtype=np.int64)
        self.n = 0
        self.max = 0.0

    def add(self, seconds: float) -> None:
        if seconds <= self.LO:
            i = 0
        else:
            i = min(int(math.log10(seconds / self.LO) * self.PER_DECADE) + 1, len(self.counts) - 1)
        self.counts[i] += 1
        self.n += 1
        if seconds > self.max:
            self.max = seconds

    def clear(self) -> None:
        self.counts[:] = 0
        self.n, self.max = 0, 0.0

    def quantile(self, q: float) -> float:
        """The ``q`` quantile [s]: the upper edge of the bin that holds it (never above the maximum)."""
        if not self.n:
            return float("nan")
        i = int(np.searchsorted(np.cumsum(self.counts), q * self.n, side="left"))
        upper = self.LO * 10.0 ** (i / self.PER_DECADE)
        return float(min(upper, self.max))

    def summary(self, name: str) -> dict:
        if not self.n:
            return {}
        return {
            f"{name}_ms_median": self.quantile(0.5) * 1e3,
            f"{name}_ms_p99": self.quantile(0.99) * 1e3,
            f"{name}_ms_max": self.max * 1e3,
        }


@dataclass
class StreamStats:
    estimates: int = 0
    fixes: int = 0  # fixes the assembler delivered
    fixes_used: int = 0  # fixes that passed the row and time rules
    gaps: int = 0
    warmup: int = 0
    nonfinite: int = 0
    dropped: Counter = field(default_factory=Counter)  # fixes dropped, per rule (invalid_*, time_*)
    events: Counter = field(default_factory=Counter)  # time_outlier, time_resync, clock_back, clock_jumps
    step: LatencyHistogram = field(default_factory=LatencyHistogram)  # model step [s]
    latency: LatencyHistogram = field(default_factory=LatencyHistogram)  # line received -> estimate flushed

    def summary(self) -> dict:
        out = {
            "estimates": self.estimates,
            "fixes": self.fixes,
            "fixes_used": self.fixes_used,
            "gaps": self.gaps,
            "warmup": self.warmup,
            "nonfinite": self.nonfinite,
        }
        for reason in ("time_repeat", "time_back"):
            out[reason] = int(self.dropped[reason])
        for reason in ("time_outlier", "time_resync", "clock_back", "clock_jumps"):
            out[reason] = int(self.events[reason])
        out.update({k: int(v) for k, v in sorted(self.dropped.items()) if k.startswith("invalid_")})
        out.update(self.step.summary("step"))
        out.update(self.latency.summary("latency"))
        return out


class StreamClock:
    """The stream's time rules on fix times (module docstring). :meth:`admit` (t [s]) -> ``accept``,
    ``restart`` (accept after restarting the state; :attr:`reason` says why: gap, time_outlier, time_resync)
    or ``drop`` (:attr:`reason`: time_repeat, time_back)."""

    def __init__(self, max_gap_s: float | None):
        self.max_gap_s = max_gap_s
        self.last: float | None = None  # time of the last accepted fix
        self._before_jump: float | None = (
            None  # the time before a jump, while only the jumped fix followed it
        )
        self._behind: list[float] = []  # the current run of fixes behind the last accepted one
        self.reason = ""

    def admit(self, t: float) -> str:
        last = self.last
        if last is None:
            return self._take(t, "accept", "")
        if t == last:
            self.reason = "time_repeat"
            return "drop"
        if t < last:
            if self._before_jump is not None and t > self._before_jump:
                return self._take(t, "restart", "time_outlier")
            run = self._behind
            if run and not (run[-1] < t and (self.max_gap_s is None or t - run[-1] <= self.max_gap_s)):
                run.clear()
            run.append(t)
            if len(run) >= RESYNC_FIXES:
                return self._take(t, "restart", "time_resync")
            self.reason = "time_back"
            return "drop"
        if self.max_gap_s is not None and t - last > self.max_gap_s:
            action = self._take(t, "restart", "gap")
            self._before_jump = last
            return action
        return self._take(t, "accept", "")

    def _take(self, t: float, action: str, reason: str) -> str:
        self.last, self.reason = t, reason
        self._before_jump = None
        self._behind.clear()
        return action


class StreamMismatch(InvalidInput):
    """The model was not made for this stream (ship, sample time or projection): ``check.on_mismatch=refuse``."""


@dataclass
class ModelCheck:
    """Compares the model's record (ship name, dt, frame) with the stream (``check.*`` of ``pine estimate``)."""

    model_name: str  # how the messages name the model (its URI)
    ship: str  # the model's ship (model.json)
    dt: float | None  # the model's sample time [s] (deploy.json)
    frame: FrameSpec | None = None
    uses_position: bool = False  # x or y among the model's inputs: the projection must be the training one
    on_mismatch: str = "refuse"
    stream_ship: str | None = None
    rate_tolerance: float = 2.0
    fixes: int = 3
    found: dict = field(default_factory=dict)  # reason -> message of each mismatch found
    interval_s: float | None = None  # the measured median fix interval
    _times: list = field(default_factory=list)

    def __post_init__(self):
        if self.on_mismatch not in ON_MISMATCH:
            raise ConfigError(f"check.on_mismatch={self.on_mismatch!r}: choose one of {list(ON_MISMATCH)}")
        if self.rate_tolerance <= 0 or int(self.fixes) < 1:
            raise ConfigError(
                f"check.rate_tolerance={self.rate_tolerance}, check.fixes={self.fixes}: need > 0 and >= 1"
            )
        self.fixes = int(self.fixes)

    def _describe(self) -> str:
        dt = f"dt {self.dt:g} s" if self.dt else "dt unknown"
        frame = f", frame {self.frame.origin}{' ' + self.frame.crs if self.frame and self.frame.crs else ''}"
        return f"model {self.model_name} (ship {self.ship or '?'}, {dt}{frame if self.frame else ''})"

    def _mismatch(self, reason: str, what: str) -> None:
        if self.on_mismatch == "off" or reason in self.found:
            return
        msg = f"{what}: use a model trained for this stream, or check.on_mismatch=warn to go on anyway"
        self.found[reason] = msg
        if self.on_mismatch == "refuse":
            raise StreamMismatch(self._describe(), msg, rule=f"{reason}_mismatch")
        log.warning("%s: %s", self._describe(), what)

    def start(self) -> None:
        """Before the first line: the ship, when the stream's is known."""
        if self.stream_ship and self.ship and self.stream_ship != self.ship:
            self._mismatch(
                "ship", f"it was trained for ship {self.ship!r}, the stream is from {self.stream_ship!r}"
            )

    def observe(self, fix) -> None:
        """Each accepted fix: the projection on the first, the fix interval once ``fixes`` intervals are in."""
        if self.on_mismatch == "off":
            return
        if not self._times and self.uses_position and self.frame is not None and self.frame.crs:
            from pine.voyage.frames import utm_crs

            zone = utm_crs(fix.lat, fix.lon)
            if zone != self.frame.crs:
                self._mismatch(
                    "frame",
                    f"its x, y inputs are metres in {self.frame.crs}, the stream's first fix "
                    f"({fix.lat:.4f}, {fix.lon:.4f}) lies in {zone}",
                )
        if self.interval_s is not None:
            return
        self._times.append(float(fix.time))
        if len(self._times) > self.fixes:
            self.interval_s = statistics.median(np.diff(self._times).tolist())
            self._times = self._times[:1]
            if self.dt and self.interval_s > self.rate_tolerance * self.dt:
                self._mismatch(
                    "rate",
                    f"the stream's fixes come every {self.interval_s:.3g} s (median of the first {self.fixes} "
                    f"intervals), more than check.rate_tolerance={self.rate_tolerance:g} x the model's "
                    f"{self.dt:g} s",
                )

    def metrics(self) -> dict:
        out = {f"check/{reason}_mismatch": 1 for reason in self.found}
        if self.interval_s is not None:
            out["check/fix_interval_s"] = self.interval_s
        return out


class _Column:
    __slots__ = ("a",)

    def __init__(self, a):
        self.a = a

    def to_numpy(self, dtype=None):
        return self.a if dtype is None else self.a.astype(dtype, copy=False)


class _Window:
    """The few grid states of the window as the read-only table ``model.features`` reads (columns,
    ``table[c].to_numpy()``): building a pandas DataFrame per step cost more than the model itself."""

    columns = list(TIMED_STATE_COLUMNS)
    _index = {c: i for i, c in enumerate(TIMED_STATE_COLUMNS)}

    def __init__(self, values: np.ndarray):
        self.values = values

    def __getitem__(self, column: str) -> _Column:
        return _Column(self.values[:, self._index[column]])

    def __len__(self) -> int:
        return len(self.values)


class ForceStep:
    """features (n, k) float32 -> forces (n, 3) float64 with torch (``PineModel.export_module``) or onnxruntime."""

    def __init__(self, model, backend: str = "torch", onnx_path: str | None = None):
        self.backend = backend
        if backend == "onnx":
            from pine.deploy.onnx_export import OnnxForces, export_onnx

            if onnx_path is None:
                import tempfile

                onnx_path = export_onnx(model, tempfile.mkdtemp(prefix="pine-onnx-") + "/model.onnx")
            self._run = OnnxForces(onnx_path)
        elif backend == "torch":
            import torch

            module = model.export_module()

            def run(feats):
                with torch.no_grad():
                    return module(torch.from_numpy(np.ascontiguousarray(feats, dtype=np.float32))).numpy()

            self._run = run
        else:
            raise ConfigError(f"backend={backend!r}: choose torch or onnx")

    def __call__(self, feats: np.ndarray) -> np.ndarray:
        return np.asarray(self._run(feats), dtype=np.float64)


class StreamingEstimator:
    """Fixes -> estimates on the model's grid. ``dt``: grid step [s] (None: one estimate per fix).

    ``on_estimate(t, X, Y, N[, X_std, Y_std, N_std])`` is called for every estimate the moment it exists (the
    standard deviations when the model has an uncertainty head); ``check`` compares the model with the stream
    (:class:`ModelCheck`; None: no comparison).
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
        missing = [c for c in model.feature_columns if c not in TIMED_STATE_COLUMNS]
        if missing:
            raise ValueError(
                f"the model needs column(s) {missing} (e.g. the rudder angle), which an NMEA stream of "
                "position, velocity and heading does not carry"
            )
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
        """Consume one fix; return the estimates (t, X, Y, N[, X_std, Y_std, N_std]) it completes (0, 1 or a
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

    def _estimate_at(self, t: float, a: dict | None, b: dict) -> list[tuple]:
        if a is None or b["t"] <= a["t"]:
            row = dict(b, t=t)
        else:
            w = (t - a["t"]) / (b["t"] - a["t"])
            row = {k: a[k] + w * (b[k] - a[k]) for k in TIMED_STATE_COLUMNS}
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
        est = self._finish((float(row["t"]), float(X), float(Y), float(N), *self._std(feats)), t0)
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
        for t_est, feats in self.window_stream.push(row):
            F = self.step(feats[None, :].astype(np.float32))[0]
            est = self._finish((t_est, *(float(v) for v in F), *self._std(feats)), t0)
            if est is not None:
                out.append(est)
            t0 = time.perf_counter()
        return out

    def _finish(self, est: tuple, t0: float) -> tuple | None:
        """Count, time and hand on one estimate (t, X, Y, N[, std]); None for a non-finite force (counted)."""
        self.stats.step.add(time.perf_counter() - t0)
        if not all(math.isfinite(v) for v in est[1:4]):
            self.stats.nonfinite += 1
            return None
        self.stats.estimates += 1
        if self.on_estimate is not None:
            self.on_estimate(*est)
        self.stats.latency.add(time.perf_counter() - self._received)
        return est


def require_causal(model) -> None:
    """A ConfigError for a model whose inputs a stream cannot give it: one trained on zero-phase smoothed states
    (``info["input_states"]``, :func:`pine.model.fit.input_states`), whose every input used the future and an
    RTS pass over the whole run; a stream of raw fixes would feed it other inputs than it was trained on."""
    if (getattr(model, "info", None) or {}).get("input_states") == "smoothed":
        raise ConfigError(
            "the model was trained on zero-phase smoothed u, v, r (an offline estimator: its inputs use the "
            "future), which a stream cannot give it; for streaming train a causal or fixed-lag window model: "
            "experiment=sim_realtime (model.lag_s=<s>), or voyage_realtime on a voyage"
        )


def window_stream(spec, dt: float | None):
    """A WindowStream for a window model's ``spec`` (None for a pointwise model); the grid step must be the
    sample time the model was trained at."""
    from pine.model.window import WindowStream, is_window

    if not is_window(spec):
        return None
    if dt is None or abs(dt - spec.dt) > 1e-6 * spec.dt:
        raise ConfigError(
            f"dt={dt}: a window model estimates on the grid it was trained on, dt = {spec.dt:g} s (resample=true, dt=null)"
        )
    return WindowStream(spec)
