"""Real-time estimation: NMEA lines in, one (time, X, Y, N) per model time step out, as soon as possible.

Pipeline per line: :class:`~pine.voyage.nmea.NmeaAssembler` (fix when position, velocity and heading are
fresh) -> :class:`~pine.deploy.frame.StreamFrame` (body-frame state) -> resampling onto the model's time grid
(linear interpolation between the last two states; a gap longer than ``max_gap_s`` restarts the grid) ->
the model's own ``features`` on the short window it needs (its history) -> forces.

State kept: the assembler's latest fields, the previous state, and the last ``history * stride + 1`` grid
states. The estimate for grid time t_k is written when the first fix at or after t_k arrives.
"""

from __future__ import annotations

import time
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pine.deploy.frame import FrameSpec, StreamFrame
from pine.errors import ConfigError
from pine.schema import TIMED_STATE_COLUMNS
from pine.voyage.nmea import NmeaAssembler


@dataclass
class StreamStats:
    estimates: int = 0
    fixes: int = 0
    gaps: int = 0
    step_s: deque = field(
        default_factory=lambda: deque(maxlen=100_000)
    )  # wall time of the latest model steps [s]

    def summary(self) -> dict:
        out = {"estimates": self.estimates, "fixes": self.fixes, "gaps": self.gaps}
        if self.step_s:
            s = np.asarray(self.step_s) * 1e3
            out.update(
                {
                    "step_ms_median": float(np.median(s)),
                    "step_ms_p99": float(np.percentile(s, 99)),
                    "step_ms_max": float(s.max()),
                }
            )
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
    standard deviations when the model has an uncertainty head).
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
    ):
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
        self._grid: deque = deque(maxlen=self.window)
        self._prev: dict | None = None
        self._t0: float | None = None
        self._k = 0
        self._last_fix_t: float | None = None
        self.on_estimate = on_estimate
        self.stats = StreamStats()

    def _restart(self) -> None:
        self._grid.clear()
        self._t0 = None
        if self.window_stream is not None:
            self.window_stream.reset()

    def estimates(self, lines: Iterable[str | bytes], assembler: NmeaAssembler) -> Iterator[tuple]:
        """(t, X, Y, N) for every estimate the NMEA ``lines`` complete, as each completes (bad lines are counted in
        ``assembler``): what ``pine estimate`` runs on its source."""
        for fix in assembler.feed_many(lines):
            yield from self.push_fix(fix)

    def push_fix(self, fix) -> list[tuple]:
        """Consume one fix; return the estimates (t, X, Y, N[, X_std, Y_std, N_std]) it completes (0, 1 or a
        few; a window model's estimate is for t - lag, and its first ones come together once its filter has its
        initial samples)."""
        self.stats.fixes += 1
        if (
            self._last_fix_t is not None
            and self.max_gap_s is not None
            and fix.time - self._last_fix_t > self.max_gap_s
        ):
            self.stats.gaps += (
                1  # no states invented across a hole: the grid, the history and the heading rate restart
            )
            self._restart()
            self.frame.reset()
            self._prev = None
        self._last_fix_t = fix.time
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
        if self.window_stream is not None:
            return self._window_estimates(row)
        t0 = time.perf_counter()
        self._grid.append([row[k] for k in TIMED_STATE_COLUMNS])
        window = np.asarray(self._grid, dtype=np.float64)
        try:
            feats = self.model.features(_Window(window))[-1:]
        except (AttributeError, TypeError):  # a feature code that needs a real DataFrame
            feats = self.model.features(pd.DataFrame(window, columns=list(TIMED_STATE_COLUMNS)))[-1:]
        X, Y, N = self.step(feats)[0]
        return [self._emit((float(row["t"]), float(X), float(Y), float(N), *self._std(feats)), t0)]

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
            out.append(self._emit((t_est, *(float(v) for v in F), *self._std(feats)), t0))
            t0 = time.perf_counter()
        return out

    def _emit(self, est: tuple, t0: float) -> tuple:
        self.stats.step_s.append(time.perf_counter() - t0)
        self.stats.estimates += 1
        if self.on_estimate is not None:
            self.on_estimate(*est)
        return est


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
