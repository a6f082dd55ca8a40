"""Input representations and normalization of PINE (config ``model.inputs``, ``model.outputs``).

Input representations (``model.inputs``), each optionally followed by the rudder angle (``model.rudder``)
and a short history window (``model.history`` > 0):

- ``paper``: [u, v, r, x, y, psi] (paper sec. 2.4), the reproduction default.
- ``no_positions``: [u, v, r]; positions and heading are not causes of the forces.
- ``nondim``: [v/U, r L/U, U] with U = sqrt(u^2 + v^2), the MMG prime system's motion variables.
- ``rudder: true`` appends ``delta`` [rad] (the dataset must carry it).
- ``history: h`` appends, for j = 1..h, the backward rates (q_k - q_{k-j s}) / (j s dt) of u, v, r (and
  delta with the rudder), s = ``history_stride`` samples; with ``nondim`` inputs they are made
  non-dimensional like the MMG accelerations: du L/U^2, dv L/U^2, dr L^2/U^2 (delta rate: d delta L/U).
  A rate rather than the raw lagged value keeps the information (it is a linear map of the window) while
  making it O(1) after standardization; dividing by dt keeps a model usable at another sample time.
  The first j s rows of a table, which have no past, repeat the first row (rate 0).
  ``history_frame: body`` turns the u, v rates into the body-frame accelerations of the centre of gravity
  du - v r - x_G r^2, dv + u r (what an accelerometer at G measures, less the x_G dr of the sway, which is
  linear in the dr rate); with them eq. 1-3 are linear in the features (the network then learns the mass
  matrix: this is close to eq. 1-3 by backward differences, not a static state->force map). Without the
  x_G r^2 term a linear model misses that part of eq. 1 on a ship with x_G != 0 (KVLCC2 L7 20/20: X R^2 0.961
  by least squares on the exact states, 0.9985 with it).

Normalization, statistics of the training split only, stored with the model:

- inputs: standardization (mean, std per feature).
- outputs (``model.outputs``): ``prime`` (default) divides X, Y by 0.5 rho L d U^2 and N by
  0.5 rho L^2 d U^2 (MMG prime system, U floored at ``U_floor``) and then standardizes the prime forces, so
  a faster or harder maneuver is not an extrapolation in magnitude alone and X, Y, N weigh alike in the
  loss; ``standard`` standardizes the SI forces directly.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pine import physics
from pine.errors import ConfigError, UserError
from pine.schema import RUDDER, STATE_COLUMNS, TIME, VELOCITIES

# model.inputs -> (feature names, the dataset columns they are computed from)
REPRESENTATIONS = {
    "paper": (STATE_COLUMNS, STATE_COLUMNS),
    "no_positions": (VELOCITIES, VELOCITIES),
    "nondim": (("v_U", "rL_U", "U"), VELOCITIES),
}
INPUTS = tuple(REPRESENTATIONS)
OUTPUTS = ("prime", "standard")


class FeatureError(UserError):
    """The table lacks a column the model's input representation needs."""


@dataclass
class FeatureSpec:
    """How a table becomes the network input. Plain data (JSON round trip via ``to_dict``)."""

    inputs: str = "paper"
    rudder: bool = False
    history: int = 0
    history_stride: int = 1
    L: float = 1.0  # ship length [m], for r L / U
    history_frame: str = "rates"  # rates | body
    x_G: float = 0.0  # [m] centre of gravity forward of midship, for the body-frame surge acceleration of G

    def __post_init__(self):
        if self.inputs not in INPUTS:
            raise ConfigError(f"model.inputs={self.inputs!r}: choose one of {list(INPUTS)}")
        self.history, self.history_stride = int(self.history), int(self.history_stride)
        if self.history_frame not in ("rates", "body"):
            raise ConfigError(f"model.history_frame={self.history_frame!r}: choose 'rates' or 'body'")
        if self.history < 0 or self.history_stride < 1:
            raise ConfigError(
                f"model.history must be >= 0 and model.history_stride >= 1, got {self.history}, {self.history_stride}"
            )

    def to_dict(self) -> dict:
        return {
            "inputs": self.inputs,
            "rudder": bool(self.rudder),
            "history": self.history,
            "history_stride": self.history_stride,
            "L": float(self.L),
            "history_frame": self.history_frame,
            "x_G": float(self.x_G),
        }

    @property
    def _rudder(self) -> list[str]:
        return [RUDDER] if self.rudder else []

    @property
    def base_names(self) -> list[str]:
        return [*REPRESENTATIONS[self.inputs][0], *self._rudder]

    @property
    def lagged_names(self) -> list[str]:
        return [*VELOCITIES, *self._rudder]

    @property
    def names(self) -> list[str]:
        """Names of the k feature columns, in order."""
        out = list(self.base_names)
        for j in range(1, self.history + 1):
            out += [f"d{c}[{j}]" for c in self.lagged_names]
        return out

    @property
    def columns(self) -> list[str]:
        """Dataset columns needed (plus ``t`` when a history window is used)."""
        return [*REPRESENTATIONS[self.inputs][1], *self._rudder, *([TIME] if self.history else [])]

    def speed_index(self) -> tuple[str, tuple[int, ...]]:
        """Where the export module finds U in the raw features: ("U", (i,)) or ("uv", (i_u, i_v))."""
        names = self.names
        if "U" in names:
            return "U", (names.index("U"),)
        return "uv", (names.index("u"), names.index("v"))

    def features(self, table: pd.DataFrame, source: str = "<table>") -> np.ndarray:
        """Feature matrix (n, k) float64 of ``table``."""
        missing = [c for c in self.columns if c not in table.columns]
        if missing:
            raise FeatureError(
                f"{source}: column {missing[0]!r} is needed by model.inputs={self.inputs!r}"
                f"{' with rudder' if self.rudder else ''}{' with history' if self.history else ''} (have {list(table.columns)})"
            )
        u, v, r = (table[c].to_numpy(dtype=float) for c in VELOCITIES)
        base: dict[str, np.ndarray] = {}
        if self.inputs == "nondim":
            U = np.sqrt(u * u + v * v)
            Us = np.maximum(U, 1e-6)
            base.update(v_U=v / Us, rL_U=r * self.L / Us, U=U)
        else:
            base.update(u=u, v=v, r=r)
            if self.inputs == "paper":
                base.update({c: table[c].to_numpy(dtype=float) for c in STATE_COLUMNS[3:]})
        if self.rudder:
            base[RUDDER] = table[RUDDER].to_numpy(dtype=float)
        cols = [base[c] for c in self.base_names]
        if self.history:
            t = table[TIME].to_numpy(dtype=float)
            dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
            raw = {"u": u, "v": v, "r": r}
            if self.rudder:
                raw[RUDDER] = base[RUDDER]
            if self.inputs == "nondim":  # rates as MMG non-dimensional accelerations
                U2 = np.maximum(u * u + v * v, 1e-12)
                L = self.L
                rate_scale = {"u": L / U2, "v": L / U2, "r": L * L / U2, "delta": L / np.sqrt(U2)}
            else:
                rate_scale = {c: 1.0 for c in raw}
            for j in range(1, self.history + 1):
                lag = j * self.history_stride
                for c in self.lagged_names:
                    q = raw[c]
                    past = np.concatenate([np.full(min(lag, len(q)), q[0]), q[: max(len(q) - lag, 0)]])
                    rate = (q - past) / (lag * dt)
                    if self.history_frame == "body" and c in ("u", "v"):  # eq. 1-2 brackets, pine.physics
                        a_u, a_v = physics.body_accelerations(u, v, r, rate, rate, self.x_G)
                        rate = a_u if c == "u" else a_v
                    cols.append(rate * rate_scale[c])
        return np.column_stack(cols)


def force_scale(spec_outputs: str, ship: Mapping, U: np.ndarray, U_floor: float) -> np.ndarray:
    """(n, 3) divisors SI force -> normalized-before-standardization units: prime dynamic pressure or 1."""
    if spec_outputs == "standard":
        return np.ones((len(U), 3))
    U2 = np.maximum(np.asarray(U, dtype=float), U_floor) ** 2
    q = 0.5 * ship["rho"] * ship["L"] * ship["d"] * U2
    return np.column_stack([q, q, q * ship["L"]])


@dataclass
class Normalization:
    """Training-split statistics: input mean/std (k,), output mean/std (3,) in (prime or SI) units."""

    in_mean: np.ndarray
    in_std: np.ndarray
    out_mean: np.ndarray
    out_std: np.ndarray
    outputs: str = "prime"
    U_floor: float = 0.5
    extra: dict = field(default_factory=dict)

    @classmethod
    def fit(cls, feats: np.ndarray, forces_scaled: np.ndarray, outputs: str, U_floor: float) -> Normalization:
        in_std = feats.std(0)
        in_std = np.where(
            in_std > 1e-12 * np.maximum(1.0, np.abs(feats.mean(0))), in_std, 1.0
        )  # constant inputs stay unscaled
        out_std = forces_scaled.std(0)
        out_std = np.where(out_std > 0, out_std, 1.0)
        return cls(feats.mean(0), in_std, forces_scaled.mean(0), out_std, outputs, float(U_floor))

    def to_dict(self) -> dict:
        return {
            "in_mean": self.in_mean.tolist(),
            "in_std": self.in_std.tolist(),
            "out_mean": self.out_mean.tolist(),
            "out_std": self.out_std.tolist(),
            "outputs": self.outputs,
            "U_floor": self.U_floor,
        }

    @classmethod
    def from_dict(cls, d: Mapping) -> Normalization:
        return cls(
            np.asarray(d["in_mean"]),
            np.asarray(d["in_std"]),
            np.asarray(d["out_mean"]),
            np.asarray(d["out_std"]),
            d["outputs"],
            float(d["U_floor"]),
        )


def speed(table: pd.DataFrame) -> np.ndarray:
    """U = sqrt(u^2 + v^2) [m/s], shape (n,)."""
    u, v = table["u"].to_numpy(dtype=float), table["v"].to_numpy(dtype=float)
    return np.sqrt(u * u + v * v)


def stack_forces(table: pd.DataFrame, names: Sequence[str]) -> np.ndarray:
    return np.column_stack([table[c].to_numpy(dtype=float) for c in names])
