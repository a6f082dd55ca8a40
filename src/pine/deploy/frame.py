"""Raw voyage fields -> body-frame states for a deployed model, batch (pyfunc) or one fix at a time (stream).

The transform itself is the voyage stage's (``pine.voyage.frames``: UTM projection, paper eq. 4-5); this
module only holds the little state a stream needs around it: the projection (CRS) fixed at the first fix,
the heading unwrapped across fixes, the previous fix for the yaw rate when no ROT sentence arrives (a backward difference:
a stream cannot look ahead as the voyage stage's centred/Savitzky-Golay heading rate does), and the position
origin.

``origin``: ``absolute`` keeps the projected coordinates (a model trained on a voyage log: its x, y are
UTM metres); ``first`` subtracts the first fix's position (a model trained on simulations, whose x, y start
at 0). ``crs``: the projection of the training log (so x, y mean the same metres), None = the UTM zone of the
first fix.
"""

from __future__ import annotations

import dataclasses
import math
from collections import deque
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import pandas as pd

from pine.errors import ConfigError
from pine.physics import time_derivative
from pine.schema import KNOT, LOG_COLUMNS, LOG_REQUIRED
from pine.voyage import frames

STREAM_CHANNELS = ("rudder", "rpm")  # the optional fix readings a model may read as its delta and n


def _posix_seconds(time: pd.Series) -> np.ndarray:
    """POSIX seconds from numbers (already seconds), datetimes or ISO strings."""
    if pd.api.types.is_numeric_dtype(time):
        return time.to_numpy(dtype=float)
    stamps = pd.to_datetime(time, utc=True)
    return (stamps - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds().to_numpy(dtype=float)


@dataclass
class FrameSpec:
    """How raw fields become states for one deployed model (JSON round trip via to_dict)."""

    origin: str = "absolute"  # absolute | first
    crs: str | None = None
    psi0_deg: float | None = (
        None  # reference heading [deg]: the first fix is unwrapped onto the training branch
    )
    heading: str = (
        "true_north"  # true_north: psi = HDG | grid: psi = HDG + meridian convergence (voyage.heading)
    )
    rot: str = "field"  # field: r from ROT (heading rate where absent) | heading: r from the heading always (voyage r_source)
    rate_window: int = 2  # stream heading rate: least-squares polynomial over the last rate_window fixes, slope at the newest
    rate_order: int = 1  # (2, 1) = backward difference; the voyage stage's savgol uses (window, order)
    rate_at: str = (
        "newest"  # newest: slope at the newest fix (no delay) | center: at the window centre, as the voyage
    )
    # stage's Savitzky-Golay heading rate: with rot=heading every state then leaves (rate_window - 1) / 2 fixes late

    def __post_init__(self):
        if self.origin not in ("absolute", "first"):
            raise ConfigError(f"frame.origin={self.origin!r}: choose absolute or first")
        if self.heading not in ("true_north", "grid"):
            raise ConfigError(f"frame.heading={self.heading!r}: choose true_north or grid")
        if self.rot not in ("field", "heading"):
            raise ConfigError(f"frame.rot={self.rot!r}: choose field or heading")
        self.rate_window, self.rate_order = int(self.rate_window), int(self.rate_order)
        if self.rate_at not in ("newest", "center"):
            raise ConfigError(f"frame.rate_at={self.rate_at!r}: choose newest or center")
        if self.rate_window < 2 or not 1 <= self.rate_order < self.rate_window:
            raise ConfigError(
                f"frame.rate_window={self.rate_window}, rate_order={self.rate_order}: need window >= 2 and 1 <= order < window"
            )

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, d: Mapping | None) -> FrameSpec:
        """The spec of a ``to_dict`` mapping (deploy.json); a field it lacks or gives as None takes the default above."""
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in dict(d or {}).items() if k in names and v is not None})


def _unwrap_start(psi0: float, ref_deg: float | None) -> float:
    """The first heading [rad] moved by whole turns to lie within half a turn of the reference heading."""
    if ref_deg is None:
        return psi0
    ref = math.radians(ref_deg)
    return psi0 - 2 * math.pi * round((psi0 - ref) / (2 * math.pi))


def states_from_log(log: pd.DataFrame, spec: FrameSpec, source: str = "<request>") -> pd.DataFrame:
    """Voyage-log rows (time, lat, lon, sog [kn], cog, hdg [deg], rot [deg/min] or NaN) -> states
    t [s], u, v [m/s], r [rad/s], x, y [m], psi [rad, unwrapped], one row per input row (same order); delta
    [rad] and n [rev/s] where the log has ``rudder`` and ``rpm``."""
    missing = [c for c in LOG_REQUIRED if c not in log.columns]
    if missing:
        raise ValueError(f"{source}: column {missing[0]!r} is missing (voyage schema: {list(LOG_COLUMNS)})")
    t = _posix_seconds(log["time"])
    lat, lon = (log[c].to_numpy(dtype=float) for c in ("lat", "lon"))
    for name, arr in (
        ("time", t),
        ("lat", lat),
        ("lon", lon),
        ("sog", log["sog"].to_numpy(float)),
        ("cog", log["cog"].to_numpy(float)),
        ("hdg", log["hdg"].to_numpy(float)),
    ):
        bad = np.flatnonzero(~np.isfinite(arr))
        if bad.size:
            raise ValueError(f"{source}: column {name!r} row {int(bad[0])}: not a finite number")
    x, y, crs = frames.project(lat, lon, crs=spec.crs)
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    if spec.origin == "first":
        x, y = x - x[0], y - y[0]
    hdg = log["hdg"].to_numpy(dtype=float)
    u, v = frames.body_velocities(
        log["sog"].to_numpy(dtype=float) * KNOT, np.radians(log["cog"].to_numpy(dtype=float)), np.radians(hdg)
    )
    psi = frames.heading_to_psi(hdg)
    if spec.heading == "grid":
        psi = psi + frames.grid_convergence(lat, lon, crs)
    psi = psi + (_unwrap_start(psi[0], spec.psi0_deg) - psi[0])
    rot = (
        log["rot"].to_numpy(dtype=float)
        if "rot" in log.columns and spec.rot == "field"
        else np.full(len(log), np.nan)
    )
    r = frames.rot_to_r(rot)
    gap = ~np.isfinite(r)
    if gap.any():  # yaw rate from the heading where no ROT was logged (as the voyage stage fills it)
        if len(t) > 1 and np.all(np.diff(t) > 0):
            dt = float(np.median(np.diff(t)))
            if spec.rate_window > 2 and len(t) >= spec.rate_window and np.allclose(np.diff(t), dt, rtol=1e-3):
                window = spec.rate_window if spec.rate_window % 2 else spec.rate_window + 1
                r_hdg = time_derivative(psi, dt, "savgol", window, spec.rate_order)
            else:
                r_hdg = np.gradient(psi, t, edge_order=2 if len(t) > 2 else 1)
        else:
            raise ValueError(
                f"{source}: column 'rot' is missing and 'time' does not increase: the yaw rate cannot come from the heading"
            )
        r = np.where(gap, r_hdg, r)
    states = pd.DataFrame(
        {"t": t, "u": np.asarray(u, float), "v": np.asarray(v, float), "r": r, "x": x, "y": y, "psi": psi}
    )
    for field in STREAM_CHANNELS:  # the rudder and revolutions a window model reads, as delta and n
        name, factor = frames.OPTIONAL_STATES[field]
        if field in log.columns:
            states[name] = log[field].to_numpy(dtype=float) * factor
    return states


def log_from_states(
    states: pd.DataFrame,
    start: str = "2025-05-17T22:30:00Z",
    origin_xy: tuple[float, float] = (4.13e6, 3.0e5),
    crs: str = "EPSG:32652",
) -> pd.DataFrame:
    """The inverse of :func:`states_from_log`: states t [s], u, v [m/s], r [rad/s], x, y [m], psi [rad] (a
    simulated run) -> voyage-log rows time, lat, lon, sog [kn], cog, hdg [deg], rot [deg/min], with t = 0 at
    ``start`` and x, y = 0 at ``origin_xy`` (northing, easting in ``crs``), to stream a simulation as NMEA; the
    rudder [deg] and rpm [rev/min] where the states carry delta and n (:data:`STREAM_CHANNELS`)."""
    u, v, r, x, y, psi = (states[c].to_numpy(dtype=float) for c in ("u", "v", "r", "x", "y", "psi"))
    lat, lon = frames.unproject(origin_xy[0] + x, origin_xy[1] + y, crs)
    log = pd.DataFrame(
        {
            "time": pd.Timestamp(start) + pd.to_timedelta(states["t"].to_numpy(dtype=float), unit="s"),
            "lat": lat,
            "lon": lon,
            "sog": np.hypot(u, v) / KNOT,
            "cog": np.degrees(psi + np.arctan2(v, u)) % 360.0,
            "hdg": np.degrees(psi) % 360.0,
            "rot": r / frames.DEG_PER_MIN,
        }
    )
    for field in STREAM_CHANNELS:
        name, factor = frames.OPTIONAL_STATES[field]
        if name in states.columns:
            log[field] = states[name].to_numpy(dtype=float) / factor
    return log


def _causal_slope(t: np.ndarray, psi: np.ndarray, order: int) -> float:
    """Slope at the newest sample of the least-squares polynomial of ``order`` through (t, psi) (causal)."""
    tau = t - t[-1]
    coef = np.polynomial.polynomial.polyfit(tau, psi - psi[-1], min(order, len(t) - 1))
    return float(coef[1])


def fix_channels(fix) -> dict:
    """The dataset channels a fix's optional readings give, in SI (:data:`pine.voyage.frames.OPTIONAL_STATES`):
    ``delta`` [rad] from the rudder (RSA, PGN 127245), ``n`` [rev/s] from the revolutions (RPM, PGN 127488)."""
    out = {}
    for field in STREAM_CHANNELS:
        value = getattr(fix, field)
        if value is not None and math.isfinite(value):
            name, factor = frames.OPTIONAL_STATES[field]
            out[name] = float(value) * factor
    return out


class StreamFrame:
    """One fix at a time: :meth:`push` (Fix) -> state dict (t, u, v, r, x, y, psi, and delta, n where the fix
    carries its rudder angle and revolutions: :func:`fix_channels`), or None for the first fix when the yaw
    rate must come from the heading (it needs two fixes)."""

    def __init__(self, spec: FrameSpec):
        self.spec = spec
        self._crs = spec.crs
        self._origin: tuple[float, float] | None = None
        self._prev: tuple[float, float] | None = None  # (t, psi) of the previous fix
        self._recent: deque = deque(
            maxlen=spec.rate_window
        )  # (t, psi) of the last fixes, for the heading rate
        self._delayed = spec.rot == "heading" and spec.rate_at == "center" and spec.rate_window > 2
        self._states: deque = deque(
            maxlen=spec.rate_window
        )  # rate_at=center: the states waiting for their centred rate
        self._psi: float | None = None  # last unwrapped heading [rad]

    def reset(self) -> None:
        """Forget the previous fixes (after a gap): the heading unwrap and the origin stay."""
        self._prev = None
        self._recent.clear()
        self._states.clear()

    def push(self, fix) -> dict | None:
        x, y, crs = frames.project(np.array([fix.lat]), np.array([fix.lon]), crs=self._crs)
        self._crs = crs
        x, y = float(np.asarray(x)[0]), float(np.asarray(y)[0])
        if self.spec.origin == "first":
            if self._origin is None:
                self._origin = (x, y)
            x, y = x - self._origin[0], y - self._origin[1]
        hdg = math.radians(fix.hdg)
        if self.spec.heading == "grid":
            hdg_psi = hdg + float(frames.grid_convergence(np.array([fix.lat]), np.array([fix.lon]), crs)[0])
        else:
            hdg_psi = hdg
        u, v = frames.body_velocities(
            np.array([fix.sog * KNOT]), np.array([math.radians(fix.cog)]), np.array([hdg])
        )
        if self._psi is None:
            psi = _unwrap_start(hdg_psi, self.spec.psi0_deg)
        else:  # the shortest turn from the last heading, as np.unwrap does along a log
            psi = self._psi + ((hdg_psi - self._psi + math.pi) % (2 * math.pi) - math.pi)
        self._psi = psi
        if self._recent and fix.time <= self._recent[-1][0]:
            self._recent.clear()  # time went back: start the rate window again
            self._states.clear()
        self._recent.append((fix.time, psi))
        state = {
            "t": float(fix.time),
            "u": float(np.asarray(u)[0]),
            "v": float(np.asarray(v)[0]),
            "x": x,
            "y": y,
            "psi": float(psi),
            **fix_channels(fix),
        }
        if self._delayed:
            self._states.append(state)
            if len(self._states) < self.spec.rate_window:
                return None
            c = len(self._states) // 2
            t_w, psi_w = (np.array(col, dtype=float) for col in zip(*self._recent))
            coef = np.polynomial.polynomial.polyfit(t_w - t_w[c], psi_w - psi_w[c], self.spec.rate_order)
            return {**self._states[c], "r": float(coef[1])}
        if self.spec.rot == "field" and fix.rot is not None and math.isfinite(fix.rot):
            r = float(frames.rot_to_r(fix.rot))
        elif len(self._recent) >= 2:
            r = self._heading_rate()
        else:
            r = None
        self._prev = (fix.time, psi)
        if r is None:
            return None
        return {**state, "r": float(r)}

    def _heading_rate(self) -> float:
        t, psi = (np.array(c, dtype=float) for c in zip(*self._recent))
        if len(t) == 2:
            return float((psi[1] - psi[0]) / (t[1] - t[0]))
        return _causal_slope(t, psi, self.spec.rate_order)
