"""Real-time PINE: a causal input window over the past ``window_s`` seconds, estimates for ``lag_s`` seconds ago.

A window model (``model.lag_s`` set; 0 = causal) estimates the forces at t - lag from the measurements up to t.
Its input channels (``model.window_inputs``) are

- ``ekf``: the state of a causal EKF run inside the model (``pine.ekf``, the configuration the training run's
  labels were made with, its R resolved and stored): the forces X, Y, N and their Gauss-Markov derivatives at
  each sample, filtered from the measured t, u, v, r, x, y, psi only, so eq. 1-3 are inside the input;
- ``ekf_rates``: the rates of that filter's u, v, r and of the products v r, u r of eq. 1-2 over each window
  step (a rate, not the value: the maneuver's amplitude is then no extrapolation of a level);
- ``delta_rate``: the rudder's rate over each window step (the steering gear's rate limit bounds it on every
  maneuver, where the rudder angle itself doubles from the 10/10 to the 20/20 zigzag);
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

The residual form (``model.residual``): the estimate is the in-model filter's own force estimate at t - lag
(the ``ekf`` channel's X, Y, N at window sample lag, the forward filter's x_{t-lag|t-lag}) plus the network's
output, a correction whose output layer starts at zero and whose weights carry an L2 penalty toward zero
(``model.residual_l2``, Adam's coupled weight decay): untrained, or where the data give it nothing to learn, the
model is the filter it runs on (:func:`residual_index`, ``pine.model.network.ForceExport``).
"""

from __future__ import annotations

import copy
import logging
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from torch import nn

from pine.ekf import run_ekf
from pine.ekf.filter import filter_table, measured
from pine.ekf.hull import CONTROLS
from pine.ekf.model import PrimeScale, resolve, state_names
from pine.ekf.online import OnlineEKF
from pine.errors import ConfigError, InputError
from pine.model.features import FeatureError
from pine.model.network import ACTIVATIONS, SkipMLP, build_network
from pine.schema import FORCES, STATE_COLUMNS, TIME

EKF_CHANNEL = "ekf"  # the in-model EKF's force chain: X, Y, N and their Gauss-Markov derivatives
EKF_RATES = "ekf_rates"  # rates of its kinematics: u, v, r and the products v r, u r of eq. 1-2
DELTA_RATE = "delta_rate"  # the rudder's rate (differences of delta over the window step)
DATA_CHANNELS = ("u", "v", "r", "delta", "n")
CHANNELS = (EKF_CHANNEL, EKF_RATES, DELTA_RATE, *DATA_CHANNELS)
KINEMATICS = ("u", "v", "r", "vr", "ur")
NETS = ("mlp", "conv", "gru")
KIND = "window"
log = logging.getLogger("pine.model")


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
    # the ship's model inside the in-model filter (ekf.ship_model; pine.ekf.hull.HullModel.to_dict) or None
    hull: dict | None = None
    residual: bool = (
        False  # the estimate = the in-model filter's forces at t - lag + the network's correction
    )
    residual_l2: float = 0.0  # the correction's L2 penalty toward zero in training (model.residual_l2)
    channels: list = field(default_factory=list)  # expanded channel names (filled in __post_init__)
    kind: str = KIND

    def __post_init__(self):
        self.inputs = [str(c) for c in self.inputs]
        bad = [c for c in self.inputs if c not in CHANNELS]
        if bad or not self.inputs or len(set(self.inputs)) < len(self.inputs):
            raise ConfigError(
                f"model.window_inputs={self.inputs}: choose from {list(CHANNELS)} (at least one, each once)"
            )
        if self.uses_ekf and (self.ekf is None or self.mass is None):
            raise ConfigError(
                "model.window_inputs uses the EKF: the window model needs the EKF settings and mass"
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
                chans += [f"{EKF_CHANNEL}:{s}" for s in state_names(int(self.ekf["order"]))[6:]]
            elif c == EKF_RATES:
                chans += [f"{EKF_CHANNEL}:d({q})" for q in KINEMATICS]
            elif c == DELTA_RATE:
                chans.append("d(delta)")
            else:
                chans.append(c)
        self.channels = chans
        if self.residual and (EKF_CHANNEL not in self.inputs or self.k_lag % self.k_step):
            raise ConfigError(
                f"model.residual=true corrects the in-model filter's forces at t - lag: model.window_inputs "
                f"must hold {EKF_CHANNEL!r} (have {self.inputs}) and model.lag_s={self.lag_s:g} must be a "
                f"multiple of model.window_step_s={self.step_s:g}"
            )
        # the base values each sample contributes (the filter's whole state, the data columns) before the rates
        self.base = [*(("ekf",) if self.uses_ekf else ()), *self.data_columns]
        self._filter = None  # the in-model filter's settings, resolved from ekf and mass on first use

    @property
    def filter_settings(self):
        """The in-model filter's :class:`pine.ekf.model.EKFSettings`: ``ekf`` and ``mass`` resolved once per
        spec (a spec read from a model file resolves its stored settings here)."""
        if self._filter is None:
            self._filter = resolve(self.ekf, self.mass, hull_model=self.hull)
        return self._filter

    @property
    def uses_ekf(self) -> bool:
        return EKF_CHANNEL in self.inputs or EKF_RATES in self.inputs

    @property
    def data_columns(self) -> list[str]:
        """Dataset columns read as they are (the data channels, and delta for its rate)."""
        cols = [c for c in self.inputs if c in DATA_CHANNELS]
        return cols + (["delta"] if DELTA_RATE in self.inputs and "delta" not in cols else [])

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
            "hull": self.hull,
            "residual": bool(self.residual),
            "residual_l2": float(self.residual_l2),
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
        """Dataset columns needed: the timed states for the in-model EKF (and the rudder and revolutions for
        its ship model), plus the data channels."""
        need = list(self.filter_columns) if self.uses_ekf else [TIME]
        return list(dict.fromkeys([*need, *self.data_columns]))

    @property
    def filter_columns(self) -> tuple[str, ...]:
        """What the in-model EKF reads (:attr:`pine.ekf.model.EKFSettings.filter_columns`)."""
        return self.filter_settings.filter_columns

    @property
    def base_index(self) -> list[int]:
        """Feature columns of the in-model filter's X, Y, N at t - lag (the window sample ``lag``)."""
        names = self.names
        return [names.index(f"{EKF_CHANNEL}:{f}[{self.k_lag}]") for f in FORCES]

    @property
    def history_samples(self) -> int:
        """Samples a stream must keep: the window (the lag is inside it when lag <= window)."""
        return self.reach_samples + 1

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
                raise InputError(
                    f"{source}: column 't' steps {dt:g} s, the window model was trained at {self.dt:g} s "
                    "(its window and lag are counted in samples): resample the data to the model's dt"
                )

    def base_values(self, table: pd.DataFrame, source: str = "<table>", run=None) -> np.ndarray:
        """(T, B) what each sample contributes: the in-model EKF's whole state (causal), then the data columns.
        ``run``: the in-model EKF's result on ``table`` when the caller has it (:meth:`filter_run`)."""
        missing = [c for c in self.columns if c not in table.columns]
        if missing:
            raise FeatureError(
                f"{source}: column {missing[0]!r} is needed by the window model (inputs {self.inputs}; have {list(table.columns)})"
            )
        self.check_dt(table, source)
        if self.uses_ekf and run is None:
            run = self.filter_run(table, source)
        cols = [run.x] if self.uses_ekf else []
        cols += [measured(table, c)[:, None] for c in self.data_columns]
        return np.concatenate(cols, axis=1)

    def filter_states(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """(T, n) the in-model EKF's state x_k|k at each sample (causal)."""
        return self.filter_run(table, source).x

    def filter_run(self, table: pd.DataFrame, source: str = "<table>"):
        """The in-model EKF over ``table`` (a :class:`pine.ekf.EKFResult`: states, covariance, warm-up flags)."""
        return run_ekf(filter_table(table, self.filter_settings), self.filter_settings, source=source)

    @property
    def reach_samples(self) -> int:
        """How many samples before its newest one a window reaches back (the oldest sample it reads)."""
        return (self.n_points - 1) * self.k_step

    def warm_rows(self, table: pd.DataFrame, source: str = "<table>", run=None) -> np.ndarray:
        """(T,) bool: the rows whose features read only in-model EKF states past the filter's warm-up
        (:mod:`pine.ekf.warmup`: the oldest sample of the row's window, lag included, is valid) and whose lag
        is in ``table``; every row without an in-model filter. Training drops the others; a stream and the
        served model flag them (``valid``). ``run``: the in-model EKF's result on ``table``, when the caller has it."""
        T = len(table)
        rows = np.arange(T)
        if not self.uses_ekf:
            return np.ones(T, bool)
        valid = (run if run is not None else self.filter_run(table, source)).valid
        oldest = np.clip(rows + self.k_lag - self.reach_samples, 0, max(T - 1, 0))
        return valid[oldest] & (rows + self.k_lag < T)

    def derive(self, now: np.ndarray, back: np.ndarray) -> np.ndarray:
        """(m, C) channel values from the base values (m, B) of samples i (``now``) and i - step (``back``)."""
        n_ekf = len(STATE_COLUMNS) + 3 * int(self.ekf["order"]) if self.uses_ekf else 0
        col = {c: n_ekf + i for i, c in enumerate(self.data_columns)}
        h = self.k_step * self.dt
        out = []
        for c in self.inputs:
            if c == EKF_CHANNEL:
                out.append(now[:, len(STATE_COLUMNS) : n_ekf])
            elif c == EKF_RATES:
                kin = []
                for x in (now, back):
                    u, v, r = x[:, 0], x[:, 1], x[:, 2]
                    kin.append(np.column_stack([u, v, r, v * r, u * r]))
                out.append((kin[0] - kin[1]) / h)
            elif c == DELTA_RATE:
                out.append(((now[:, col["delta"]] - back[:, col["delta"]]) / h)[:, None])
            else:
                out.append(now[:, [col[c]]])
        return np.concatenate(out, axis=1)

    def channel_values(self, table: pd.DataFrame, source: str = "<table>", run=None) -> np.ndarray:
        """(T, C) the channels at each sample; the first rates look back to the first sample."""
        base = self.base_values(table, source, run)
        back = base[np.maximum(np.arange(len(base)) - self.k_step, 0)]
        return self.derive(base, back)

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

    def features(self, table: pd.DataFrame, source: str = "<table>", run=None) -> np.ndarray:
        """Feature matrix (n, k) float64 aligned with ``table``: row j estimates t_j from data up to t_j + lag."""
        return self.align(self.windows(self.channel_values(table, source, run)))

    def features_and_warm(
        self, table: pd.DataFrame, source: str = "<table>"
    ) -> tuple[np.ndarray, np.ndarray]:
        """(:meth:`features`, :meth:`warm_rows`) of ``table`` from one run of the in-model EKF."""
        run = self.filter_run(table, source) if self.uses_ekf else None
        return self.features(table, source, run), self.warm_rows(table, source, run)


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


def residual_index(spec) -> list[int] | None:
    """The feature columns a residual window model adds its correction to (:attr:`WindowSpec.base_index`);
    None for any other model, whose network's output is the estimate."""
    return spec.base_index if is_window(spec) and spec.residual else None


def output_layers(net: nn.Module) -> list[nn.Linear]:
    """The linear layers whose outputs sum to the network's output (a window network's head and skip, an MLP's
    last layer and its skip path): zeroed, they make the network's output zero."""
    if isinstance(net, nn.Sequential):
        return [net[-1]]
    if isinstance(net, SkipMLP):
        return [net.mlp[-1], net.linear]
    return [m for m in (net.head, net.skip) if m is not None]  # WindowConv, WindowGRU


def zero_correction(net: nn.Module) -> nn.Module:
    """``net`` with its output layers (:func:`output_layers`) set to zero: a residual model's correction
    before training."""
    for layer in output_layers(net):
        nn.init.zeros_(layer.weight)
        nn.init.zeros_(layer.bias)
    return net


def window_inputs(mc, table: pd.DataFrame) -> list[str]:
    """The window channels of a ``model`` config for the training ``table``: ``model.window_inputs``, then each
    of ``model.window_inputs_if_data`` whose dataset column (``delta`` for the rudder's rate) the table has;
    the choice is logged (a model's spec keeps its inputs: model.json ``features.inputs``)."""
    inputs = list(mc.window_inputs)
    taken, lacking = [], []
    for c in mc.window_inputs_if_data:
        if c not in CHANNELS:
            raise ConfigError(f"model.window_inputs_if_data: {c!r} is no window channel ({list(CHANNELS)})")
        column = "delta" if c == DELTA_RATE else c
        if c in inputs:
            continue
        (taken if column in table.columns else lacking).append(c)
    if mc.window_inputs_if_data:
        log.info(
            "real-time recipe: window inputs %s (from the training data: %s; not in it: %s)",
            inputs + taken,
            taken or "none",
            lacking or "none",
        )
    return inputs + taken


def window_spec(mc, mass: Mapping, dt: float, ekf=None, train: pd.DataFrame | None = None) -> WindowSpec:
    """The WindowSpec of a ``model`` config with ``lag_s`` set, for data sampled every ``dt`` s; ``mass``: the
    ship as the in-model filter needs it (:func:`filter_ship`); ``ekf``: the EKF settings of the training
    run (:class:`pine.ekf.model.EKFSettings`; None: no in-model filter), kept with R resolved on the
    ``train`` table (:func:`ekf_settings`)."""
    if mc.outputs != "standard":
        raise ConfigError(
            "model.lag_s is set (a window model): model.outputs must be standard (the prime system needs the "
            "speed at t - lag, which the causal window does not carry)"
        )
    stored = ekf_settings(ekf, train) if ekf is not None else None
    spec = WindowSpec(
        lag_s=float(mc.lag_s),
        window_s=float(mc.window_s),
        step_s=float(mc.window_step_s),
        inputs=window_inputs(mc, train) if train is not None else list(mc.window_inputs),
        dt=float(dt),
        ekf=stored,
        mass={k: float(v) for k, v in mass.items()},
        hull=None if ekf is None or ekf.hull is None else ekf.hull.to_dict(),
        residual=bool(mc.residual),
        residual_l2=float(mc.residual_l2),
    )
    if ekf is not None:
        spec._filter = ekf.with_values(stored)  # what resolving the stored settings would give, without it
    return spec


def filter_ship(ship, units: str) -> dict:
    """m, I_zz, x_G of ``ship`` (a :class:`pine.ship.Ship`), and L, d, rho, U0 [m/s] for ``ekf.units=prime``
    (the filter's noise is written in the prime system of the ship at U0): what the in-model filter keeps."""
    out = {k: float(ship.mass_properties()[k]) for k in ("m", "I_zz", "x_G")}
    if units == "prime":
        out.update(vars(PrimeScale.of(ship)))
    return out


def ekf_settings(ekf, table: pd.DataFrame) -> dict:
    """The EKF settings ``ekf`` (:class:`pine.ekf.model.EKFSettings`, the training run's sensors) as the in-model
    filter keeps them: the plain config, forward filter only, R resolved from the sensors (or the data) of the
    training ``table`` and stored as ``R.source=config`` (SI sigmas), so the deployed model filters every
    stream with the noise it was trained with."""
    c = copy.deepcopy(dict(ekf.values))
    z = np.column_stack([measured(table, ch) for ch in STATE_COLUMNS])
    rs, _ = ekf.r_for(z)
    c["R"] = {**c["R"], "source": "config", "sigma": dict(zip(STATE_COLUMNS, (float(v) for v in rs)))}
    c["smoother"] = "none"
    c["engine"] = "fast"
    return c


class WindowStream:
    """A window model's features one sample at a time: :meth:`push_flagged` (a state row t, u, v, r, x, y, psi, plus
    the data channels) -> [(t_j, feature row (k,))] for each estimate the sample completes, t_j = t - lag.

    Equal to ``spec.features`` over the record (tested): the in-model EKF runs online
    (:class:`pine.ekf.online.OnlineEKF`, which returns the states of its start's samples at once), the
    last window of channel rows is kept, and the first rows repeat the first sample as the batch pads them."""

    def __init__(self, spec: WindowSpec):
        self.spec = spec
        self.ekf = None
        if spec.uses_ekf:
            self.ekf = OnlineEKF(spec.filter_settings)
        self.size = max(spec.history_samples, spec.k_lag + 1)
        self.reset()

    def reset(self) -> None:
        """Start again (after a gap): no past, a fresh filter."""
        self._pending: deque = deque()  # rows waiting for the filter's initial samples
        self._base: deque = deque(maxlen=self.spec.k_step + 1)  # base values of the latest step
        self._first_base: np.ndarray | None = None
        self._rows: deque = deque(maxlen=self.size)  # channel values of the latest samples
        self._times: deque = deque(maxlen=self.size)
        self._valid: deque = deque(maxlen=self.size)  # the in-model filter past its warm-up, per sample
        self._seen = 0
        if self.ekf is not None:
            self.ekf.reset()

    def _channels(self, row: Mapping, state: np.ndarray | None) -> np.ndarray:
        base = np.concatenate(
            [state if state is not None else [], [float(row[c]) for c in self.spec.data_columns]]
        )
        self._base.append(base)
        if self._first_base is None:
            self._first_base = base
        back = self._base[0] if len(self._base) > self.spec.k_step else self._first_base
        return self.spec.derive(base[None, :], back[None, :])[0]

    def _window(self) -> np.ndarray:
        spec, rows, P = self.spec, self._rows, self.spec.n_points
        out = np.empty(len(spec.channels) * P)
        newest = len(rows) - 1
        for j in range(P):
            out[j::P] = rows[max(newest - j * spec.k_step, 0)]
        return out

    def push_flagged(self, row: Mapping) -> list[tuple[float, np.ndarray, bool]]:
        """The (time, feature window, valid) of each estimate the row completes; ``valid``: its window reads no in-model filter state of the
        filter's warm-up (:meth:`WindowSpec.warm_rows` of the batch)."""
        if self.ekf is None:
            done = [(row, None, True)]
        else:
            self._pending.append(row)
            controls = [row[c] for c in CONTROLS] if self.spec.hull is not None else None
            states, valid = self.ekf.push_flagged(row[TIME], [row[c] for c in STATE_COLUMNS], controls)
            done = [(self._pending.popleft(), s, bool(v)) for s, v in zip(states, valid)]
        out = []
        for r, state, ok in done:
            self._rows.append(self._channels(r, state))
            self._times.append(float(r[TIME]))
            self._valid.append(ok)
            self._seen += 1
            if self._seen > self.spec.k_lag:
                oldest = max(len(self._valid) - 1 - self.spec.reach_samples, 0)
                out.append((self._times[-1 - self.spec.k_lag], self._window(), self._valid[oldest]))
        return out
