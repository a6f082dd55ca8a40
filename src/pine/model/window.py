"""Real-time PINE: a causal input window over the past ``window_s`` seconds, estimates for ``lag_s`` seconds ago.

A window model (``model.lag_s`` set; 0 = causal) estimates the forces at t - lag from the measurements up to t.
Its input channels (``model.window_inputs``) are

- ``ekf``: the state of a causal EKF run inside the model (``pine.ekf``, the configuration the training run's
  labels were made with, its R resolved and stored): the forces X, Y, N and their Gauss-Markov derivatives at
  each sample, filtered from the measured t, u, v, r, x, y, psi only, so eq. 1-3 are inside the input;
- dataset columns: the measured ``u``, ``v``, ``r`` (a smoothed training table keeps the measured values in
  ``u_raw`` ...: those are read), ``delta`` and ``n`` when a dataset has them.

Each channel is sampled at t, t - s, ..., t - J s (s = ``window_step_s``, J s = ``lag_s + window_s``: the lag's
"future" of the estimated time t - lag and ``window_s`` of its past); rows before the first sample repeat the
first value. The feature row of sample j is the window ending at sample j + k
(k = lag_s / dt), so a window model's ``features(table)`` and ``predict(table)`` are aligned with the table:
row j estimates the force at t_j, and the last k rows, whose future has not arrived, are NaN. Training uses
L_d on the (RTS) labels and L_p on eq. 1-3 of the (smoothed) states at t_j: both may look into the future,
the inputs may not.

Networks over the window (``model.window_net``): ``mlp`` (build_network on the flattened window;
``hidden_layers=0`` is a linear FIR filter bank), ``conv`` (1-D convolutions along time) and ``gru`` (a GRU run
from the oldest sample to the newest). Outputs are standardized SI forces (``model.outputs=standard``): the
prime system needs the speed at t - lag, which the window does not carry.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from torch import nn

from pine.errors import ConfigError
from pine.model.network import ACTIVATIONS, build_network
from pine.schema import RAW, STATE_COLUMNS, TIME, TIMED_STATE_COLUMNS, VELOCITIES

EKF_CHANNEL = "ekf"
DATA_CHANNELS = ("u", "v", "r", "delta", "n")
NETS = ("mlp", "conv", "gru")
KIND = "window"


def measured(table: pd.DataFrame, column: str) -> np.ndarray:
    """The measured values of ``column``: ``<column>_raw`` where a smoothed table keeps them, else the column."""
    name = column + RAW if column in VELOCITIES and column + RAW in table.columns else column
    return table[name].to_numpy(dtype=float)


def lag_samples(seconds: float, dt: float, key: str) -> int:
    """``seconds`` as a whole number of samples of ``dt`` (a ConfigError naming ``key`` when it is not one)."""
    k = seconds / dt
    if seconds < 0 or abs(k - round(k)) > 1e-6 * max(1.0, k):
        raise ConfigError(f"{key}={seconds:g} s must be a non-negative multiple of the sample time {dt:g} s")
    return int(round(k))


@dataclass
class WindowSpec:
    """How a table becomes a window model's input. Plain data (JSON round trip via ``to_dict``)."""

    lag_s: float = 0.0
    window_s: float = 2.0
    step_s: float = 0.5
    inputs: list = field(default_factory=lambda: [EKF_CHANNEL])
    dt: float = 0.1  # [s] sample time of the training data: the window and the lag are counted in its samples
    ekf: dict | None = None  # pine.ekf settings (R resolved) of the in-model filter, for the ekf channel
    mass: dict | None = None  # m, I_zz, x_G of the ship, for the in-model filter
    channels: list = field(default_factory=list)  # expanded channel names (filled in __post_init__)
    kind: str = KIND

    def __post_init__(self):
        self.inputs = [str(c) for c in self.inputs]
        bad = [c for c in self.inputs if c != EKF_CHANNEL and c not in DATA_CHANNELS]
        if bad or not self.inputs:
            raise ConfigError(
                f"model.window_inputs={self.inputs}: choose from {[EKF_CHANNEL, *DATA_CHANNELS]} (at least one)"
            )
        if EKF_CHANNEL in self.inputs and (self.ekf is None or self.mass is None):
            raise ConfigError(
                "model.window_inputs has 'ekf': the window model needs the EKF settings and mass"
            )
        self.k_lag = lag_samples(float(self.lag_s), self.dt, "model.lag_s")
        self.k_step = lag_samples(float(self.step_s), self.dt, "model.window_step_s")
        if self.k_step < 1:
            raise ConfigError(
                f"model.window_step_s={self.step_s:g} s must be at least one sample ({self.dt:g} s)"
            )
        # the window reaches window_s before the estimated time t - lag: [t - lag - window_s, t]
        span = float(self.window_s) + float(self.lag_s)
        self.n_points = int(math.floor(span / float(self.step_s) + 1e-9)) + 1
        chans: list[str] = []
        for c in self.inputs:
            if c == EKF_CHANNEL:
                from pine.ekf.model import state_names

                chans += [f"{EKF_CHANNEL}:{s}" for s in state_names(int(self.ekf["order"]))[6:]]
            else:
                chans.append(c)
        self.channels = chans

    # --- the interface FeatureSpec also has -------------------------------------------------------------
    def to_dict(self) -> dict:
        return {
            "kind": KIND,
            "lag_s": float(self.lag_s),
            "window_s": float(self.window_s),
            "step_s": float(self.step_s),
            "inputs": list(self.inputs),
            "dt": float(self.dt),
            "ekf": self.ekf,
            "mass": self.mass,
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> WindowSpec:
        return cls(**{k: v for k, v in d.items() if k not in ("kind", "channels")})

    @property
    def names(self) -> list[str]:
        """Names of the k feature columns: channel-major, newest sample first (``X[0]``, ``X[5]``, ...)."""
        return [f"{c}[{j * self.k_step}]" for c in self.channels for j in range(self.n_points)]

    @property
    def columns(self) -> list[str]:
        """Dataset columns needed: the timed states for the in-model EKF, plus the data channels."""
        need = list(TIMED_STATE_COLUMNS) if EKF_CHANNEL in self.inputs else [TIME]
        return list(dict.fromkeys([*need, *(c for c in self.inputs if c != EKF_CHANNEL)]))

    @property
    def history_samples(self) -> int:
        """Samples a stream must keep: the window (the lag is inside it when lag <= window)."""
        return (self.n_points - 1) * self.k_step + 1

    def speed_index(self):
        raise ConfigError(
            "a window model has standardized SI outputs (model.outputs=standard), no speed input"
        )

    # --- features ---------------------------------------------------------------------------------------
    def check_dt(self, table: pd.DataFrame, source: str) -> None:
        t = table[TIME].to_numpy(dtype=float)
        if len(t) > 1:
            dt = float(np.median(np.diff(t)))
            if abs(dt - self.dt) > 1e-6 * self.dt:
                from pine.errors import InputError

                raise InputError(
                    f"{source}: column 't' steps {dt:g} s, the window model was trained at {self.dt:g} s "
                    "(its window and lag are counted in samples): resample the data to the model's dt"
                )

    def channel_values(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """(T, C) the channels at each sample: the in-model EKF's state and the data columns."""
        from pine.model.features import FeatureError

        missing = [c for c in self.columns if c not in table.columns]
        if missing:
            raise FeatureError(
                f"{source}: column {missing[0]!r} is needed by the window model (inputs {self.inputs}; have {list(table.columns)})"
            )
        self.check_dt(table, source)
        cols = []
        for c in self.inputs:
            if c == EKF_CHANNEL:
                cols.append(self.filter_states(table, source))
            else:
                cols.append(measured(table, c)[:, None])
        return np.concatenate(cols, axis=1)

    def filter_states(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """(T, 3 order) the in-model EKF's forces and their derivatives at each sample (causal)."""
        from pine.ekf import run_ekf

        z = pd.DataFrame({c: measured(table, c) for c in TIMED_STATE_COLUMNS})
        res = run_ekf(z, self.mass, self.ekf, source=source)
        return res.x[:, len(STATE_COLUMNS) :]

    def windows(self, values: np.ndarray) -> np.ndarray:
        """(T, k) the window ending at each row of the channel values (T, C); the first rows repeat row 0."""
        T = len(values)
        out = np.empty((T, len(self.channels) * self.n_points))
        for j in range(self.n_points):
            back = j * self.k_step
            idx = np.maximum(np.arange(T) - back, 0)
            out[:, j :: self.n_points] = values[idx]
        return out

    def align(self, windows: np.ndarray) -> np.ndarray:
        """Row j <- the window ending at row j + k_lag (NaN where that sample has not arrived)."""
        k = self.k_lag
        if k == 0:
            return windows
        out = np.full_like(windows, np.nan)
        if len(windows) > k:
            out[:-k] = windows[k:]
        return out

    def features(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """Feature matrix (n, k) float64 aligned with ``table``: row j estimates t_j from data up to t_j + lag."""
        return self.align(self.windows(self.channel_values(table, source)))


# --- networks over the window --------------------------------------------------------------------------
class WindowConv(nn.Module):
    """1-D convolutions along the window (channels in, ``width`` filters, kernel 3, ``hidden_layers`` deep),
    then a linear head over the flattened maps; ``skip`` adds a linear map of the whole window."""

    def __init__(
        self, n_channels: int, n_points: int, hidden_layers: int, width: int, activation: str, skip: bool
    ):
        super().__init__()
        self.c, self.p = n_channels, n_points
        layers: list[nn.Module] = []
        prev = n_channels
        for _ in range(max(1, int(hidden_layers))):
            layers += [nn.Conv1d(prev, int(width), kernel_size=3, padding=1), ACTIVATIONS[activation]()]
            prev = int(width)
        self.conv = nn.Sequential(*layers)
        self.head = nn.Linear(prev * n_points, 3)
        self.skip = nn.Linear(n_channels * n_points, 3) if skip else None

    def forward(self, x):
        h = self.conv(x.reshape(-1, self.c, self.p)).flatten(1)
        out = self.head(h)
        return out + self.skip(x) if self.skip is not None else out


class WindowGRU(nn.Module):
    """A GRU over the window from its oldest sample to the newest; a linear head on the last hidden state;
    ``skip`` adds a linear map of the whole window."""

    def __init__(self, n_channels: int, n_points: int, hidden_layers: int, width: int, skip: bool):
        super().__init__()
        self.c, self.p = n_channels, n_points
        self.gru = nn.GRU(n_channels, int(width), num_layers=max(1, int(hidden_layers)), batch_first=True)
        self.head = nn.Linear(int(width), 3)
        self.skip = nn.Linear(n_channels * n_points, 3) if skip else None

    def forward(self, x):
        seq = x.reshape(-1, self.c, self.p).flip(-1).transpose(1, 2)  # (n, time oldest -> newest, channels)
        h, _ = self.gru(seq)
        out = self.head(h[:, -1])
        return out + self.skip(x) if self.skip is not None else out


def build_window_network(spec: WindowSpec, net_cfg: Mapping) -> nn.Module:
    """The network of ``net_cfg["arch"]`` (mlp | conv | gru) over the window of ``spec``."""
    arch = net_cfg.get("arch", "mlp")
    act = net_cfg["activation"]
    if act not in ACTIVATIONS:
        raise ConfigError(f"model.activation={act!r}: choose one of {list(ACTIVATIONS)}")
    C, P = len(spec.channels), spec.n_points
    if arch == "mlp":
        return build_network(C * P, net_cfg["hidden_layers"], net_cfg["width"], act, skip=net_cfg["skip"])
    if arch == "conv":
        return WindowConv(C, P, net_cfg["hidden_layers"], net_cfg["width"], act, net_cfg["skip"])
    if arch == "gru":
        return WindowGRU(C, P, net_cfg["hidden_layers"], net_cfg["width"], net_cfg["skip"])
    raise ConfigError(f"model.window_net={arch!r}: choose one of {list(NETS)}")


def is_window(spec) -> bool:
    return isinstance(spec, WindowSpec)


def window_spec(mc, ship_mass: Mapping, dt: float, ekf_settings: Mapping | None) -> WindowSpec:
    """The WindowSpec of a ``model`` config with ``lag_s`` set, for data sampled every ``dt`` s."""
    if mc.outputs != "standard":
        raise ConfigError(
            "model.lag_s is set (a window model): model.outputs must be standard (the prime system needs the "
            "speed at t - lag, which the causal window does not carry)"
        )
    return WindowSpec(
        lag_s=float(mc.lag_s),
        window_s=float(mc.window_s),
        step_s=float(mc.window_step_s),
        inputs=list(mc.window_inputs),
        dt=float(dt),
        ekf=dict(ekf_settings) if ekf_settings is not None else None,
        mass={k: float(ship_mass[k]) for k in ("m", "I_zz", "x_G")},
    )


def ekf_settings(ekf_cfg, sensor_sigmas: Mapping | None, table: pd.DataFrame) -> dict:
    """The ``ekf`` config as the in-model filter keeps it: plain settings, forward filter only, R resolved from
    the sensors (or the data) of the training ``table`` and stored as ``R.source=config``, so the deployed
    model filters every stream with the noise it was trained with."""
    from pine.ekf import model as ekf_model

    c = ekf_model.settings(ekf_cfg)
    z = np.column_stack([measured(table, ch) for ch in STATE_COLUMNS])
    rs, _ = ekf_model.r_sigma(c, sensor_sigmas, z)
    c["R"] = {**c["R"], "source": "config", "sigma": dict(zip(STATE_COLUMNS, (float(v) for v in rs)))}
    c["smoother"] = "none"
    c["engine"] = "fast"
    return c


class WindowStream:
    """A window model's features one sample at a time: :meth:`push` (a state row t, u, v, r, x, y, psi, plus
    the data channels) -> [(t_j, feature row (k,))] for each estimate the sample completes, t_j = t - lag.

    Equal to ``spec.features`` over the record (tested): the in-model EKF runs online
    (:class:`pine.ekf.online.OnlineEKF`, which returns its first ``ekf.init.samples + 1`` states at once), the
    last window of channel rows is kept, and the first rows repeat the first sample as the batch pads them."""

    def __init__(self, spec: WindowSpec):
        self.spec = spec
        self.ekf = None
        if EKF_CHANNEL in spec.inputs:
            from pine.ekf.online import OnlineEKF

            self.ekf = OnlineEKF(spec.ekf, spec.mass)
        self.size = max(spec.history_samples, spec.k_lag + 1)
        self.reset()

    def reset(self) -> None:
        """Start again (after a gap): no past, a fresh filter."""
        self._pending: deque = deque()  # rows waiting for the filter's initial samples
        self._rows: deque = deque(maxlen=self.size)  # channel values of the latest samples
        self._times: deque = deque(maxlen=self.size)
        self._seen = 0
        if self.ekf is not None:
            self.ekf.reset()

    def _channels(self, row: Mapping, state: np.ndarray | None) -> np.ndarray:
        vals = []
        for c in self.spec.inputs:
            vals.extend(state if c == EKF_CHANNEL else [float(row[c])])
        return np.asarray(vals, dtype=float)

    def _window(self) -> np.ndarray:
        spec, rows, P = self.spec, self._rows, self.spec.n_points
        out = np.empty(len(spec.channels) * P)
        newest = len(rows) - 1
        for j in range(P):
            out[j::P] = rows[max(newest - j * spec.k_step, 0)]
        return out

    def push(self, row: Mapping) -> list[tuple[float, np.ndarray]]:
        if self.ekf is None:
            done = [(row, None)]
        else:
            self._pending.append(row)
            states = self.ekf.push(row[TIME], [row[c] for c in STATE_COLUMNS])
            done = [(self._pending.popleft(), s[len(STATE_COLUMNS) :]) for s in states]
        out = []
        for r, state in done:
            self._rows.append(self._channels(r, state))
            self._times.append(float(r[TIME]))
            self._seen += 1
            if self._seen > self.spec.k_lag:
                out.append((self._times[-1 - self.spec.k_lag], self._window()))
        return out
