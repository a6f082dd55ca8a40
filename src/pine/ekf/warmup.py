"""The filter's warm-up from its own covariance: which estimates to trust, the same rule in batch and in a stream.

An estimate is flagged (``valid`` false) until the filter's force covariance has settled: the rule of
``ekf.warmup`` (:class:`pine.config.ekf.WarmUpRule`) holds at sample k when, for each of X, Y, N, the largest
force std over the last ``window_s`` seconds is within ``ratio`` times the smallest, and at least ``window_s``
seconds have passed since the filter started; or, at the latest, ``max_s`` seconds after the start (the
model-based filter's force std follows the state through the model's Jacobian and may never stop swinging
within ``ratio``). The std starts at the P0 of the start-up (larger or smaller than
its settled value) and swings on its way there; when it stops changing, the gain has settled and the start's
error has been worked off at the settled rate. The flag latches: once valid, the run stays valid (a skipped
update grows P; it is not a new start). A stream that restarts (:meth:`WarmUp.reset`) warms up again.

It needs nothing beyond the samples seen so far (causal): :func:`pine.ekf.run_ekf` and
:class:`pine.ekf.online.OnlineEKF` call the same :meth:`WarmUp.update`, so batch and stream flag the same rows.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping

import numpy as np


class WarmUp:
    """Per-sample validity of one filter run. ``rule``: the ``ekf.warmup`` node (``window_s`` [s], ``ratio``)."""

    def __init__(self, rule: Mapping):
        self.window_s = float(rule["window_s"])
        self.ratio = float(rule["ratio"])
        self.max_s = float(rule["max_s"])
        self.reset()

    def reset(self) -> None:
        """Start again: the next sample is the first of a new run."""
        self._hist: deque[tuple[float, np.ndarray]] = deque()
        self.t_start: float | None = None
        self.t_valid: float | None = None

    @property
    def settled(self) -> bool:
        return self.t_valid is not None

    @property
    def warmup_s(self) -> float:
        """Seconds from the first sample to the first valid one; NaN while (or if never) settled."""
        return math.nan if self.t_valid is None else self.t_valid - self.t_start

    def update(self, t: np.ndarray, force_var: np.ndarray) -> np.ndarray:
        """(m,) bool validity of the samples at times ``t`` (m,) [s] with force variances ``force_var`` (m, 3)
        [N^2, N^2, (N m)^2] (the X, Y, N diagonal of P_k|k), continuing the samples given before."""
        t = np.asarray(t, dtype=float)
        valid = np.ones(len(t), dtype=bool)
        if self.settled:
            return valid
        std = np.sqrt(np.maximum(np.asarray(force_var, dtype=float), 0.0))
        for k in range(len(t)):
            if self.t_start is None:
                self.t_start = float(t[k])
            self._hist.append((float(t[k]), std[k]))
            while self._hist[0][0] < t[k] - self.window_s:
                self._hist.popleft()
            if t[k] - self.t_start >= self.window_s:
                window = np.array([s for _, s in self._hist])
                late = t[k] - self.t_start >= self.max_s
                if late or np.all(window.max(axis=0) <= self.ratio * window.min(axis=0)):
                    self.t_valid = float(t[k])
                    self._hist.clear()
                    return valid
            valid[k] = False
        return valid
