"""EKF configuration -> the numbers of the filter: state layout, Q, R, P0, initial state.

Config node ``ekf`` (``conf/ekf/default.yaml``, schema :class:`pine.config.ekf.EKFConfig`)::

    units: prime | si  (Q, P0 and R.floor in the MMG prime system of the ship at U0, or in SI)
    Q:  process-noise densities q per state, Q = diag(q^2) dt
        u, v, r, x, y, psi: scalars; X, Y, N: lists of ``order`` values, one per level
        (the force, its 1st, ..., (order-1)-th time derivative).
    R:  source: auto | sensors | data | config; sigma: per channel (u, v, r, x, y, psi) [SI];
        floor: per channel, the smallest sigma used (ideal sensors have sigma 0).
    P0: sigma of the prior: X, Y, N lists like Q; the kinematic states take their R sigma.

Every default is the schema's: :func:`settings` reads a config node or a mapping through it, and the other
functions here take what it returns (a plain dict with every key). :class:`PrimeScale` converts prime values
to SI for one ship; the filter itself works in SI.

:func:`resolve` does all of that once, where a stage or a data preparation first has the config: the
:class:`EKFSettings` it returns (the checked config, the ship's mass properties and prime scale, the SI Q and,
when the data need not be seen, the SI R) is what the filter, the online filter, the tuner, the window model's
in-model filter and the lag study's classical estimators take (the fixed-lag smoother works on the filter's
result), so none of them reads the raw config again.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace
from typing import Any

import numpy as np

from pine.config import plain, typed
from pine.config.ekf import EKFConfig
from pine.ekf import hull
from pine.ekf.hull import HullModel
from pine.ekf.kernel import NO_HULL
from pine.errors import UserError
from pine.physics import forces_from_motion, physics_targets
from pine.schema import FORCES, KNOT, STATE_COLUMNS, TIMED_STATE_COLUMNS
from pine.ship import ShipConfigError

UNITS = ("prime", "si")
R_SOURCES = ("auto", "sensors", "data", "config")


class EKFConfigError(UserError):
    """An ``ekf`` config entry is missing or impossible (the message names the entry)."""


def state_names(order: int) -> list[str]:
    """Names of the n = 6 + 3 order states: u ... psi, X, Y, N, dX, dY, dN, ddX, ..."""
    names = list(STATE_COLUMNS)
    for j in range(order):
        names += [("d" * j) + f for f in FORCES]
    return names


def n_states(order: int) -> int:
    return 6 + 3 * order


def get_order(cfg: Mapping) -> int:
    order = cfg["order"]
    if not isinstance(order, int) or isinstance(order, bool) or not 1 <= order <= 4:
        raise EKFConfigError(
            f"ekf.order must be an integer 1-4 (RK4 is exact for the force chain up to 4), got {order!r}"
        )
    return order


@dataclass(frozen=True)
class PrimeScale:
    """The MMG prime system of one ship at speed U0 (Yasukawa & Yoshimura 2015): L [m], d [m], rho [kg/m^3],
    U0 [m/s]. One prime unit of a force is 1/2 rho L d U0^2 [N], of the moment 1/2 rho L^2 d U0^2 [N m], of
    time L/U0 [s], of u, v U0 [m/s], of r U0/L [rad/s], of x, y L [m]; psi is in rad."""

    L: float
    d: float
    rho: float
    U0: float

    @property
    def force(self) -> float:
        return 0.5 * self.rho * self.L * self.d * self.U0**2

    @property
    def moment(self) -> float:
        return self.force * self.L

    @property
    def time(self) -> float:
        return self.L / self.U0

    def measured(self) -> np.ndarray:
        """(6,) SI size of one prime unit of u, v, r, x, y, psi."""
        return np.array([self.U0, self.U0, self.U0 / self.L, self.L, self.L, 1.0])

    def states(self, order: int) -> np.ndarray:
        """(n,) SI size of one prime unit of each state: the measured ones, then force level j of X, Y, N as
        force (moment) / time^j."""
        s = np.empty(n_states(order))
        s[:6] = self.measured()
        for j in range(order):
            s[6 + 3 * j : 9 + 3 * j] = np.array([self.force, self.force, self.moment]) / self.time**j
        return s

    @classmethod
    def of(cls, ship: Any) -> PrimeScale:
        """From a :class:`pine.ship.Ship` (U0 from ``U0_kn``) or a mapping with L, d, rho and U0 [m/s]; a
        missing or non-positive value is a ShipConfigError naming the key."""
        if isinstance(ship, Mapping):
            name, get = ship.get("name", "<mapping>"), ship.get
            values = {"L": get("L"), "d": get("d"), "rho": get("rho"), "U0": get("U0")}
            keys = {"U0": "U0"}
        else:
            name = getattr(ship, "name", "<ship>")
            kn = getattr(ship, "U0_kn", None)

            values = {
                "L": getattr(ship, "L", None),
                "d": getattr(ship, "d", None),
                "rho": getattr(ship, "rho", None),
                "U0": None if kn is None else float(kn) * KNOT,
            }
            keys = {"U0": "U0_kn"}
        for k, v in values.items():
            key = keys.get(k, k)
            try:
                ok = v is not None and float(v) > 0 and math.isfinite(float(v))
            except (TypeError, ValueError):
                ok = False
            if not ok:
                raise ShipConfigError(
                    f"ship config {name!r}: '{key}' must be a positive number, got {v!r} (ekf.units=prime "
                    "scales the EKF noise by the ship's L, d, rho and U0; or set ekf.units=si)"
                )
        return cls(**{k: float(v) for k, v in values.items()})


def ship_numbers(ship: Any, units: str) -> tuple[tuple[float, float, float], PrimeScale | None]:
    """((m, I_zz, x_G), prime scale or None for units=si) of a :class:`pine.ship.Ship` or of a mapping with
    m, I_zz, x_G (and L, d, rho, U0 [m/s] for units=prime)."""
    mass = ship if isinstance(ship, Mapping) else ship.mass_properties()
    numbers = check_mass(mass)
    return numbers, (PrimeScale.of(ship) if units == "prime" else None)


def unit_scales(c: Mapping, scale: PrimeScale | None) -> np.ndarray:
    """(n,) SI value of one config unit of each state: ones for units=si."""
    order = get_order(c)
    return np.ones(n_states(order)) if scale is None else scale.states(order)


def _positive(value, name: str) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise EKFConfigError(f"{name} must be a positive number, got {value!r}") from None
    if not (v > 0.0 and math.isfinite(v)):
        raise EKFConfigError(f"{name} must be positive and finite, got {value!r}")
    return v


def _levels(node: Mapping, group: str, f: str, order: int) -> list[float]:
    vals = node[f]
    if not isinstance(vals, (list, tuple)):
        vals = [vals]
    if len(vals) < order:
        raise EKFConfigError(
            f"{group}.{f} has {len(vals)} value(s); ekf.order={order} needs {order} (force, then each derivative)"
        )
    return [_positive(v, f"{group}.{f}[{j}]") for j, v in enumerate(vals[:order])]


def q_density(cfg: Mapping, scale: PrimeScale | None = None) -> np.ndarray:
    """(n,) SI process-noise densities from ``ekf.Q``; Q_k = diag(q^2) dt_k. With a prime ``scale`` the config
    values are prime densities per sqrt(L/U0): q_SI = q' s / sqrt(L/U0) for a state of SI size s per unit."""
    q = config_q(cfg)
    sm = cfg["ship_model"]
    if sm["source"] != "none":  # those force states are the model's residual (pine.ekf.hull)
        for c, f in enumerate(FORCES):
            if f in sm["forces"]:
                q[6 + c :: 3] *= float(sm["q_scale"])
    if scale is None:
        return q
    return q * unit_scales(cfg, scale) / math.sqrt(scale.time)


def config_q(cfg: Mapping) -> np.ndarray:
    """(n,) process-noise densities as written in ``ekf.Q`` (in ``ekf.units``)."""
    order = get_order(cfg)
    Q = cfg["Q"]
    q = np.empty(n_states(order))
    for i, ch in enumerate(STATE_COLUMNS):
        q[i] = _positive(Q[ch], f"ekf.Q.{ch}")
    for c, f in enumerate(FORCES):
        for j, v in enumerate(_levels(Q, "ekf.Q", f, order)):
            q[6 + 3 * j + c] = v
    return q


NOISE_ORDERS = (3, 4, 5, 6)  # difference orders of estimate_sigmas


def estimate_sigmas(z: np.ndarray) -> dict[str, float]:
    """Measurement noise per channel estimated from the data (no model needed): (6,) columns of ``z``
    [u, v, r, x, y, psi] -> sigma per channel [SI].

    The k-th difference of a smooth signal sampled fast is ~0, while of white noise of variance sigma^2 it has
    variance C(2k, k) sigma^2, so each order gives sigma_k = 1.4826 MAD(diff_k) / sqrt(C(2k, k)) (robust to
    manoeuvres and outliers). On white noise every order estimates the same sigma; where the signal itself
    leaks into a difference (a slow sample rate for the ship's time scale L/U0, e.g. a 7 m model at 0.5 Hz) the
    low orders overestimate, so the smallest of orders 3-6 is taken (measured on 10 Hz, 1 Hz and 0.5 Hz
    zigzags of four ships: within 8 % of the true sigma where order 3 alone was up to 3.6 times too high).
    Noise correlated between samples (fixes interpolated onto a finer grid) is underestimated: give R then.
    """
    out = {}
    for i, ch in enumerate(STATE_COLUMNS):
        col = z[:, i]
        col = col[np.isfinite(col)]
        if len(col) <= 2 * max(NOISE_ORDERS):  # too short to tell noise from signal: the floor
            out[ch] = 0.0
            continue
        sig = []
        for k in NOISE_ORDERS:
            dk = np.diff(col, k)
            sig.append(1.4826 * np.median(np.abs(dk - np.median(dk))) / math.sqrt(math.comb(2 * k, k)))
        out[ch] = float(min(sig))
    return out


def r_sigma(
    cfg: Mapping,
    sensor_sigmas: Mapping | None,
    z: np.ndarray | None = None,
    scale: PrimeScale | None = None,
) -> tuple[np.ndarray, str]:
    """(6,) measurement sigmas [SI] and the source they came from (``auto`` resolves to ``sensors``, ``data``
    or ``sensors+data``; ``sensors`` without dataset sigmas to ``config (no sensor sigmas in the dataset)``).

    ``R.source``: ``auto`` = the dataset's sensor sigmas for the channels it gives, the others estimated from
    ``z``; ``sensors`` = the dataset's sigmas, ``R.sigma`` for the channels it lacks; ``data`` = estimated from
    ``z``; ``config`` = ``R.sigma``. Every channel is then floored at ``R.floor`` (in ``ekf.units``; ideal
    sensors give 0, and a zero R makes the filter a differentiator of round-off).
    """
    R = cfg["R"]
    source, sigma_cfg = R["source"], R["sigma"]
    if source not in R_SOURCES:
        raise EKFConfigError(f"ekf.R.source must be one of {', '.join(R_SOURCES)}, got {source!r}")
    given = _given_sigmas(sensor_sigmas)
    base: dict = dict(sigma_cfg)
    origin = dict.fromkeys(STATE_COLUMNS, "ekf.R.sigma")
    if _needs_measurements(source, given):
        if z is None:
            raise EKFConfigError(f"ekf.R.source={source} needs the measurements")
        base = estimate_sigmas(z)
        origin = dict.fromkeys(STATE_COLUMNS, "estimated sigma")
    if source in ("auto", "sensors") and given:
        base.update(given)
        origin.update(dict.fromkeys(given, "dataset sensor_sigmas"))
    if source == "auto":
        source = "sensors" if len(given) == 6 else ("sensors+data" if given else "data")
    elif source == "sensors" and not given:
        source = "config (no sensor sigmas in the dataset)"
    scales = np.ones(6) if scale is None else scale.measured()
    out = np.empty(6)
    for i, ch in enumerate(STATE_COLUMNS):
        fl = _positive(R["floor"][ch], f"ekf.R.floor.{ch}") * scales[i]
        try:
            b = float(base[ch])
        except (TypeError, ValueError):
            raise EKFConfigError(f"{origin[ch]}.{ch} must be a number, got {base[ch]!r}") from None
        if b < 0 or not math.isfinite(b):
            raise EKFConfigError(
                f"{origin[ch]}.{ch} must be non-negative (it is floored at ekf.R.floor.{ch}), got {base[ch]!r}"
            )
        out[i] = max(b, fl)
    return out, source


def _given_sigmas(sensor_sigmas: Mapping | None) -> dict:
    """The dataset's sensor sigmas [SI] of the measured channels it gives (None values dropped)."""
    return {k: v for k, v in (sensor_sigmas or {}).items() if k in STATE_COLUMNS and v is not None}


def _needs_measurements(source: str, given: Mapping) -> bool:
    """Whether ``R.source`` estimates some sigma from the measurements: ``data``, or ``auto`` without a sigma of
    the dataset for every channel."""
    return source == "data" or (source == "auto" and len(given) < 6)


def check_mass(mass: Mapping) -> tuple[float, float, float]:
    """(m, I_zz, x_G) from a mass-properties mapping, with a ShipConfigError naming a missing key."""
    if mass is None or not isinstance(mass, Mapping):
        raise ShipConfigError(
            f"mass properties must be a mapping with 'm', 'I_zz', 'x_G' (Ship.mass_properties()), got {mass!r}"
        )
    vals = {}
    for key in ("m", "I_zz"):
        if mass.get(key) is None:
            raise ShipConfigError(
                f"mass properties: '{key}' is missing (the EKF's eq. 1-3 need m [kg] and I_zz [kg m^2])"
            )
        try:
            vals[key] = float(mass[key])
        except (TypeError, ValueError):
            raise ShipConfigError(f"mass properties: '{key}' must be a number, got {mass[key]!r}") from None
        if not (vals[key] > 0 and math.isfinite(vals[key])):
            raise ShipConfigError(f"mass properties: '{key}' must be positive, got {mass[key]!r}")
    x_G = float(mass.get("x_G") or 0.0)
    if vals["m"] * vals["I_zz"] - (vals["m"] * x_G) ** 2 <= 0:
        raise ShipConfigError(
            f"mass properties: I_zz={vals['I_zz']:g} is too small for x_G={x_G:g} (I_zz must exceed m x_G^2)"
        )
    return vals["m"], vals["I_zz"], x_G


def p0_sigma(
    cfg: Mapping, rs: np.ndarray, scale: PrimeScale | None = None, force_std: np.ndarray | None = None
) -> np.ndarray:
    """(n,) SI prior sigmas: the R sigmas ``rs`` (SI) for the kinematic states, ``ekf.P0`` (in ``ekf.units``)
    converted for the force levels; with the start's own ``force_std`` (3,) [N, N, N m] (:func:`start_up`), the
    forces' sigma is sqrt(P0^2 + (``ekf.init.std_factor`` force_std)^2): a noisy start is not trusted."""
    order = get_order(cfg)
    P0 = cfg["P0"]
    s = np.empty(n_states(order))
    s[:6] = rs
    for c, f in enumerate(FORCES):
        for j, v in enumerate(_levels(P0, "ekf.P0", f, order)):
            s[6 + 3 * j + c] = v
    s[6:] *= unit_scales(cfg, scale)[6:]
    if force_std is not None:
        s[6:9] = np.hypot(s[6:9], float(cfg["init"]["std_factor"]) * np.asarray(force_std))
    return s


INIT_METHODS = ("fit", "savgol", "central")


def start_samples(t: np.ndarray, init: Mapping) -> int | None:
    """How many leading samples of the times ``t`` (m,) [s] the start reads (``ekf.init``; a stream buffers
    them): for ``fit`` up to the first sample ``fit_s`` after the first, else ``samples`` + 1 (the last for the
    sample time); None while ``t`` is shorter than that."""
    t = np.asarray(t, dtype=float)
    if init["method"] == "fit":
        far = np.flatnonzero(t - t[0] >= float(init["fit_s"]) * (1.0 - 1e-9)) if len(t) else []
        return int(far[0]) + 1 if len(far) else None
    k = int(init["samples"]) + 1
    return k if len(t) >= k else None


def start_up(
    z: np.ndarray, t: np.ndarray, mass: tuple[float, float, float], cfg: Mapping, rs: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray]:
    """The filter's start from its first samples: (x0 (n,) [SI], force std (3,) [N, N, N m]).

    ``ekf.init.method``:

    - ``fit`` (default): a least-squares line a + b (t - t_0) through each of u, v, r over the first ``fit_s``
      seconds (:func:`start_samples`); x0 takes the intercepts a (the measurement at t_0 without its noise) for
      u, v, r, the first measurement for x, y, psi, and eq. 1-3 at (a, b) for X, Y, N (b are the
      accelerations). The force std propagates the lines' covariance (residual variance, at least the R
      variance ``rs``^2 [SI] when given) through eq. 1-3: what the start itself does not know, which
      :func:`p0_sigma` adds to ``ekf.P0``;
    - ``savgol`` / ``central``: the mean of eq. 1-3 (``physics_targets``, derivative ``window`` and ``order``)
      over the first ``samples`` samples, u ... psi from the first measurement, force std 0 (the P0 of
      ``ekf.P0`` alone: the start before ``fit`` existed).

    The derivative levels start at 0. Too few finite samples (fewer than 3, or than ``window`` for savgol):
    zero forces with std 0.
    """
    order = get_order(cfg)
    init = cfg["init"]
    method = init["method"]
    if method not in INIT_METHODS:
        raise EKFConfigError(f"ekf.init.method must be one of {', '.join(INIT_METHODS)}, got {method!r}")
    k = (start_samples(t, init) or len(t)) if method == "fit" else int(init["samples"])
    x0 = np.zeros(n_states(order))
    x0[:6] = z[0]
    std = np.zeros(3)
    ok = np.isfinite(z[:k]).all(axis=1)
    head, th = z[:k][ok], t[:k][ok]
    if method == "fit" and len(head) >= 3:
        x0[:3], x0[6:9], std = _line_start(head[:, :3], th - t[0], mass, None if rs is None else rs[:3])
    elif method != "fit" and len(head) >= max(3, int(init["window"]) if method == "savgol" else 3):
        dt = float(np.median(np.diff(t[: k + 1]))) if len(t) > 1 else 1.0
        m, I_zz, x_G = mass
        uvr = (head[:, 0], head[:, 1], head[:, 2])
        X, Y, N = physics_targets(
            m, I_zz, x_G, *uvr, dt, method=method, window=int(init["window"]), order=int(init["order"])
        )
        x0[6:9] = [float(np.mean(X)), float(np.mean(Y)), float(np.mean(N))]
    return x0, std


def _line_start(
    uvr: np.ndarray, tau: np.ndarray, mass: tuple[float, float, float], sigma: np.ndarray | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Least-squares lines through u, v, r (k, 3) at times tau (k,) [s] from the start -> (intercepts (3,),
    forces (3,), force std (3,)) [SI]: eq. 1-3 at p = (a_u, a_v, a_r, b_u, b_v, b_r) and sqrt diag(J C J^T),
    C the lines' (independent) parameter covariance from the residual variance (floored at ``sigma``^2),
    J = d(X, Y, N)/dp by central differences (exact: eq. 1-3 are at most quadratic in p)."""
    A = np.column_stack([np.ones_like(tau), tau])
    coef, *_ = np.linalg.lstsq(A, uvr, rcond=None)  # (2, 3): intercepts, slopes
    dof = max(len(tau) - 2, 1)
    var = np.sum((uvr - A @ coef) ** 2, axis=0) / dof
    if sigma is not None:
        var = np.maximum(var, np.asarray(sigma) ** 2)
    AtA_inv = np.linalg.pinv(A.T @ A)
    p = np.concatenate([coef[0], coef[1]])
    C = np.zeros((6, 6))
    for c in range(3):
        idx = [c, 3 + c]
        C[np.ix_(idx, idx)] = var[c] * AtA_inv

    def forces(q: np.ndarray) -> np.ndarray:
        return np.array(forces_from_motion(*mass, *q))

    h = np.sqrt(np.diag(C)) + 1e-12
    J = np.column_stack(
        [(forces(p + h[i] * e) - forces(p - h[i] * e)) / (2 * h[i]) for i, e in enumerate(np.eye(6))]
    )
    return coef[0], forces(p), np.sqrt(np.maximum(np.diag(J @ C @ J.T), 0.0))


TUNE_MODES = ("off", "auto", "em")  # pine.ekf.tune.auto_tune
TUNE_OBJECTIVES = ("innovation", "prediction")  # pine.ekf.tune.objective_of


def check_tune_objective(tc: Mapping) -> None:
    """``ekf.tune.objective`` is one of :data:`TUNE_OBJECTIVES` (an EKFConfigError naming it otherwise)."""
    if tc["objective"] not in TUNE_OBJECTIVES:
        raise EKFConfigError(
            f"ekf.tune.objective must be one of {', '.join(TUNE_OBJECTIVES)}, got {tc['objective']!r}"
        )


def _check_switches(c: Mapping) -> None:
    if c["engine"] not in ("fast", "filterpy"):
        raise EKFConfigError(f"ekf.engine must be 'fast' or 'filterpy', got {c['engine']!r}")
    if c["smoother"] not in ("none", "rts"):
        raise EKFConfigError(f"ekf.smoother must be 'none' or 'rts', got {c['smoother']!r}")


def settings(cfg: Any) -> dict:
    """The ``ekf`` config (a node, a mapping, or an earlier result of this function) as a plain dict with every
    key: the keys it lacks take the schema's defaults (pine.config.ekf.EKFConfig); an unknown key or a value of
    the wrong type raises OmegaConf's error naming it; engine, smoother and order are checked."""
    c = plain(typed(EKFConfig, cfg))
    _check_switches(c)
    if c["units"] not in UNITS:
        raise EKFConfigError(f"ekf.units must be 'prime' or 'si', got {c['units']!r}")
    if c["tune"]["mode"] not in TUNE_MODES:
        raise EKFConfigError(
            f"ekf.tune.mode must be one of {', '.join(TUNE_MODES)}, got {c['tune']['mode']!r}"
        )
    check_tune_objective(c["tune"])  # whatever the mode: a typo is refused, not kept for a later mode=auto
    get_order(c)
    hull.check_source(c["ship_model"])
    if c["ship_model"]["source"] != "none" and c["engine"] != "fast":
        raise EKFConfigError("ekf.ship_model (the model-based filter) runs on ekf.engine=fast only")
    return c


@dataclass(frozen=True, eq=False)
class EKFSettings:
    """The ``ekf`` config resolved once for one ship and one dataset's sensors (made by :func:`resolve`).

    ``values``: the plain config with every key, checked (:func:`settings`): read it (``settings["Q"]`` reads
    ``values["Q"]``), never change it in place (:meth:`with_values` derives new settings); ``mass``: (m [kg],
    I_zz [kg m^2], x_G [m]); ``scale``: the ship's prime system (None for ``units=si``); ``order``: the force
    chains' Gauss-Markov order; ``q``: (n,) SI process-noise densities, Q_k = diag(q^2) dt_k;
    ``sensor_sigmas``: the dataset's sigmas per channel [SI] or None; ``r``: ((6,) SI measurement sigmas, the
    source they came from) when they do not depend on the measurements (or were resolved on a table), else None:
    each run then resolves them on its own measurements (:meth:`r_for`); ``hull``: the ship's model inside the
    filter (``ekf.ship_model``, :mod:`pine.ekf.hull`) or None (the paper's model-free filter).
    """

    values: Mapping
    mass: tuple[float, float, float]
    scale: PrimeScale | None
    order: int
    q: np.ndarray
    sensor_sigmas: Mapping | None = None
    r: tuple[np.ndarray, str] | None = None
    hull: HullModel | None = None

    def __getitem__(self, key: str) -> Any:
        return self.values[key]

    def __eq__(self, other: object) -> bool:
        """Equal settings: the same config, ship numbers, sensors, Q and R (arrays compared by value)."""
        if not isinstance(other, EKFSettings):
            return NotImplemented
        same_r = (self.r is None) == (other.r is None) and (
            self.r is None or (np.array_equal(self.r[0], other.r[0]) and self.r[1] == other.r[1])
        )
        plain_fields = ("values", "mass", "scale", "order", "sensor_sigmas")
        same_hull = (self.hull is None) == (other.hull is None) and (
            self.hull is None
            or (self.hull.params, self.hull.forces_used) == (other.hull.params, other.hull.forces_used)
        )
        return (
            all(getattr(self, f) == getattr(other, f) for f in plain_fields)
            and np.array_equal(self.q, other.q)
            and same_r
            and same_hull
        )

    __hash__ = None  # mutable contents (a dict, arrays): not hashable

    @property
    def n(self) -> int:
        """Number of states, 6 + 3 order."""
        return n_states(self.order)

    @property
    def filter_columns(self) -> tuple[str, ...]:
        """The table columns a run of these settings reads: the timed states, and the controls delta, n of
        the ship's model in the filter (when there is one)."""
        return TIMED_STATE_COLUMNS + (hull.CONTROLS if self.hull is not None else ())

    @property
    def hull_kernel(self):
        """The ship's model as the compiled filter reads it (:data:`pine.ekf.kernel.NO_HULL` without one)."""
        return NO_HULL if self.hull is None else self.hull.kernel

    @property
    def engine(self) -> str:
        return self.values["engine"]

    @property
    def smoother(self) -> str:
        return self.values["smoother"]

    @property
    def units(self) -> str:
        return self.values["units"]

    def r_for(self, z: np.ndarray | None = None) -> tuple[np.ndarray, str]:
        """((6,) SI measurement sigmas, their source) for the measurements ``z`` (T, 6) of a run: the resolved
        ones, or those of ``R.source`` on ``z`` (:func:`r_sigma`)."""
        if self.r is not None:
            return self.r
        return r_sigma(self.values, self.sensor_sigmas, z, self.scale)

    def start(
        self, z: np.ndarray, t: np.ndarray, rs: np.ndarray, controls: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """The filter's start on the measurements z (T, 6) at times t (T,) [s] with R sigmas ``rs`` (6,) [SI]:
        (x0 (n,), prior sigmas (n,)) [SI], P0 = diag(sigma^2), the start's own force std in the forces'
        sigma (:func:`start_up`, :func:`p0_sigma`). With the ship's model (:attr:`hull`) and the first
        ``controls`` (>= 1, 2), the force states start at the start's forces less the model's: its residual."""
        x0, force_std = start_up(z, t, self.mass, self.values, rs)
        if self.hull is not None:
            x0[6:9] -= self.hull.forces(self.mass, x0[None, :3], controls[:1])[0]
        return x0, p0_sigma(self.values, rs, self.scale, force_std)

    def on_table(self, table) -> EKFSettings:
        """These settings with R resolved on the measured states of ``table`` (the contract columns u ... psi):
        for repeated runs on that table (a tuning study), which would each resolve the same R."""
        z = table[list(STATE_COLUMNS)].to_numpy(dtype=float)
        return replace(self, r=r_sigma(self.values, self.sensor_sigmas, z, self.scale))

    def for_sensors(self, sensor_sigmas: Mapping | None) -> EKFSettings:
        """These settings for a dataset with other ``sensor_sigmas`` [SI] (another run of the same ship)."""
        return replace(
            self, sensor_sigmas=sensor_sigmas, r=_r_without_data(self.values, sensor_sigmas, self.scale)
        )

    def with_options(self, **options: Any) -> EKFSettings:
        """These settings with top-level switches changed that Q and R do not depend on: ``smoother``,
        ``engine``, ``check_pd`` (a tuning pass runs without the smoother, the lag study with it)."""
        unknown = set(options) - {"smoother", "engine", "check_pd"}
        if unknown:
            raise TypeError(f"with_options: {sorted(unknown)} change Q or R: use with_values")
        values = {**self.values, **options}
        _check_switches(values)
        return replace(self, values=values)

    def with_values(self, values: Mapping) -> EKFSettings:
        """Settings of the same ship and sensors for another complete, plain config ``values`` (a tuned copy of
        :attr:`values`): Q re-derived, R kept unless ``values["R"]`` differs, the ship's model kept (with the
        forces of ``values["ship_model"]``)."""
        order = get_order(values)
        same_r = values["R"] == self.values["R"]
        r = self.r if same_r else _r_without_data(values, self.sensor_sigmas, self.scale)
        hull_model = self.hull
        if hull_model is not None:  # the model stays; which forces it gives follows the values
            hull_model = replace(hull_model, forces_used=tuple(values["ship_model"]["forces"]))
        return EKFSettings(
            values,
            self.mass,
            self.scale,
            order,
            q_density(values, self.scale),
            self.sensor_sigmas,
            r,
            hull_model,
        )


def _r_without_data(values: Mapping, sensor_sigmas: Mapping | None, scale: PrimeScale | None):
    """(rs, source) of ``R.source`` when it needs no measurements, else None."""
    if _needs_measurements(values["R"]["source"], _given_sigmas(sensor_sigmas)):
        return None
    return r_sigma(values, sensor_sigmas, None, scale)


def resolve(
    ekf_cfg: Any,
    ship: Any,
    sensor_sigmas: Mapping | None = None,
    table=None,
    hull_model: Mapping | None = None,
) -> EKFSettings:
    """The ``ekf`` config (a node or a mapping: the keys it lacks take the schema's defaults) resolved once for
    ``ship`` (a :class:`pine.ship.Ship`, or a mapping with m, I_zz, x_G and, for ``units=prime``, L, d, rho,
    U0 [m/s]) and a dataset's ``sensor_sigmas`` [SI]: checked (:func:`settings`), mass properties and prime
    scale, SI Q, the SI R where it needs no measurements (or on ``table``'s measured states when given), and the
    ship's model inside the filter (``ekf.ship_model``: ``source=ship`` takes ``ship``'s MMG coefficients;
    ``hull_model``: the model as a model file stored it, :meth:`pine.ekf.hull.HullModel.to_dict`)."""
    values = settings(ekf_cfg)
    mass, scale = ship_numbers(ship, values["units"])
    out = EKFSettings(
        values,
        mass,
        scale,
        get_order(values),
        q_density(values, scale),
        sensor_sigmas,
        _r_without_data(values, sensor_sigmas, scale),
        hull.load(values["ship_model"], ship, hull_model),
    )
    return out if table is None else out.on_table(table)
