"""From a voyage log (lat, lon, SOG, COG, HDG, ROT) to body-frame ship states (paper sec. 2.2).

The one home of the paper's eq. (4)-(5). Frames as in the paper (Fig. 1): Earth-fixed x North, y East
(UTM northing, easting), heading psi clockwise from North; body x_b to the bow, y_b to starboard.

Public API (also used by the real-time deployment):

* :func:`utm_crs` - the UTM zone of one fix as ``EPSG:326zz`` (north) / ``EPSG:327zz`` (south);
* :func:`project` - lat/lon [deg] to (x_north, y_east) [m] in ONE projected CRS;
* :func:`body_velocities` - eq. (4)-(5): (u, v) from SOG, COG, HDG;
* :func:`heading_to_psi` - HDG [deg] to unwrapped psi [rad];
* :func:`log_to_states` - the whole transform of a voyage log into a states table;
* :class:`LogToStates` - the same with the CRS and time origin frozen, for streaming use.
"""

from __future__ import annotations

import dataclasses
import logging
import math
from collections.abc import Mapping
from functools import lru_cache

import numpy as np
import pandas as pd

from pine.config import typed
from pine.config.voyage import HeadingRate, VoyageConfig
from pine.errors import ConfigError, VoyageInputError
from pine.physics import time_derivative
from pine.schema import AWA, AWS, DEG, DEG_PER_MIN, KNOT, PROPELLER, RPS_PER_RPM, RUDDER, STW
from pine.voyage import segments as seg

log = logging.getLogger("pine.voyage")


def utm_crs(lat_deg: float, lon_deg: float) -> str:
    """The UTM zone (WGS84) of one fix: ``EPSG:326zz`` north of the equator, ``EPSG:327zz`` south of it.

    Plain 6-degree zones (the Norway/Svalbard exceptions are not applied: one zone is used per voyage anyway).
    """
    if not (-90.0 <= lat_deg <= 90.0 and -180.0 <= lon_deg <= 180.0):
        raise ValueError(f"fix ({lat_deg}, {lon_deg}) is outside the lat/lon range")
    zone = int(math.floor((lon_deg + 180.0) / 6.0)) % 60 + 1
    return f"EPSG:{32600 + zone if lat_deg >= 0 else 32700 + zone}"


@lru_cache(maxsize=16)
def _transformer(crs: str, inverse: bool = False):
    from pyproj import Transformer

    # always_xy: pyproj then takes (lon, lat) and returns (easting, northing), whatever the CRS axis order says.
    return (
        Transformer.from_crs(crs, "EPSG:4326", always_xy=True)
        if inverse
        else Transformer.from_crs("EPSG:4326", crs, always_xy=True)
    )


def project(lat_deg, lon_deg, crs: str | None = None) -> tuple[np.ndarray, np.ndarray, str]:
    """Project WGS84 lat/lon to the Earth-fixed frame of the paper.

    Args:
        lat_deg, lon_deg: arrays (n,) [deg] (or scalars).
        crs: projected CRS (e.g. ``"EPSG:32652"``); None = the UTM zone of the first fix. The same zone is used
            for every fix, also across a zone boundary (a voyage must have one flat frame).

    Returns:
        (x_north, y_east, crs): northing and easting [m], arrays (n,), and the CRS used.
    """
    lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
    lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
    if crs is None:
        crs = utm_crs(float(lat[0]), float(lon[0]))
    easting, northing = _transformer(str(crs)).transform(lon, lat)  # lon first (always_xy)
    return np.asarray(northing, float), np.asarray(easting, float), str(crs)


def unproject(x_north, y_east, crs: str) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`project`: (lat_deg, lon_deg) arrays (n,) from northing/easting [m] in ``crs``."""
    lon, lat = _transformer(str(crs), inverse=True).transform(
        np.asarray(y_east, float), np.asarray(x_north, float)
    )
    return np.asarray(lat, float), np.asarray(lon, float)


def grid_convergence(lat_deg, lon_deg, crs: str) -> np.ndarray:
    """Angle gamma [rad] from true north to grid north of ``crs`` at each fix, arrays (n,): a grid angle is the
    true angle + gamma (gamma ~ (lon - lon_0) sin(lat) in UTM: 0 on the central meridian, ~2 deg 3.5 deg away at 34 N)."""
    lat = np.atleast_1d(np.asarray(lat_deg, float))
    lon = np.atleast_1d(np.asarray(lon_deg, float))
    x0, y0, _ = project(lat, lon, crs)
    x1, y1, _ = project(np.minimum(lat + 1e-4, 90.0), lon, crs)
    return np.arctan2(y1 - y0, x1 - x0)  # grid bearing of true north


def earth_to_body(north, east, psi) -> tuple[np.ndarray, np.ndarray]:
    """An earth-frame vector (north, east) [m/s] in body axes at heading psi [rad]: (along the bow, to
    starboard), arrays like the inputs; the rotation of eq. (4)-(5) in components (a current, a velocity)."""
    cp, sp = np.cos(psi), np.sin(psi)
    return north * cp + east * sp, -north * sp + east * cp


def body_to_earth(along, starboard, psi) -> tuple[np.ndarray, np.ndarray]:
    """A body-axes vector (along the bow, to starboard) in the earth frame at heading psi [rad]: (north, east),
    the inverse of :func:`earth_to_body`."""
    cp, sp = np.cos(psi), np.sin(psi)
    return along * cp - starboard * sp, along * sp + starboard * cp


def body_velocities(sog_m_s, cog_rad, hdg_rad) -> tuple[np.ndarray, np.ndarray]:
    """Surge and sway over ground, paper eq. (4)-(5).

    Args:
        sog_m_s: speed over ground [m/s], array (n,); cog_rad: course over ground [rad]; hdg_rad: heading [rad].

    Returns:
        (u, v) [m/s], arrays (n,): u = SOG cos(COG - HDG), v = SOG sin(COG - HDG), v > 0 when the ship
        moves to starboard of its bow. The drift angle COG - HDG is wrapped to (-pi, pi].
    """
    sog = np.asarray(sog_m_s, dtype=float)
    beta = np.angle(
        np.exp(1j * (np.asarray(cog_rad, float) - np.asarray(hdg_rad, float)))
    )  # wrapped COG - HDG
    u = sog * np.cos(beta)  # eq. (4)
    v = sog * np.sin(beta)  # eq. (5)
    return u, v


def heading_to_psi(hdg_deg) -> np.ndarray:
    """Heading [deg true, any wrap] to psi [rad], unwrapped along the array (n,) (so 359 -> 1 deg is +2 deg)."""
    return np.unwrap(np.radians(np.asarray(hdg_deg, dtype=float)))


def rot_to_r(rot_deg_min) -> np.ndarray:
    """Rate of turn [deg/min] to yaw rate r [rad/s] (NaN stays NaN)."""
    return np.asarray(rot_deg_min, dtype=float) * DEG_PER_MIN


def _heading_rate(
    psi: np.ndarray, t: np.ndarray, deriv: HeadingRate, counts: dict | None = None
) -> np.ndarray:
    """d psi / dt of one segment; a Savitzky-Golay window longer than the segment is shortened to it (counted
    ``heading_rate_window_shortened``), a segment too short for any window gets central differences."""
    counts = {} if counts is None else counts
    dt = float(np.median(np.diff(t))) if len(t) > 1 else 1.0
    uniform = len(t) > 2 and np.allclose(np.diff(t), dt, rtol=1e-6, atol=1e-9)
    if len(t) < 3:
        return np.zeros_like(psi)
    if deriv.method == "savgol" and uniform:
        window = deriv.window if len(t) >= deriv.window else len(t) - (1 - len(t) % 2)
        if window > deriv.order:
            if window < deriv.window:
                counts["heading_rate_window_shortened"] = counts.get("heading_rate_window_shortened", 0) + 1
            return time_derivative(psi, dt, "savgol", window, deriv.order)
        counts["heading_rate_central"] = counts.get("heading_rate_central", 0) + 1
    return np.gradient(psi, t, edge_order=2 if len(t) > 2 else 1)


def _moving_average(a: np.ndarray, w: int) -> np.ndarray:
    """Centred moving average over ``w`` samples (NaN-aware: NaN where the window has no finite value)."""
    if w <= 1:
        return a
    ok = np.isfinite(a)
    k = np.ones(w)
    num = np.convolve(np.where(ok, a, 0.0), k, mode="same")
    den = np.convolve(ok.astype(float), k, mode="same")
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(den > 0, num / np.maximum(den, 1), np.nan)


# optional log columns -> (states column, factor to the dataset contract's unit: m/s, rad, rps)
OPTIONAL_STATES = {
    "stw": (STW, KNOT),
    "rudder": (RUDDER, DEG),
    "rpm": (PROPELLER, RPS_PER_RPM),
    "awa": (AWA, DEG),
    "aws": (AWS, KNOT),
}
_NICE_STEPS = (1.0, 2.0, 2.5, 5.0, 10.0)


def sample_time_of(times: pd.Series) -> float:
    """``voyage.dt=auto``: the median interval [s] of the fixes, rounded to the nearest 1, 2, 2.5 or 5 x 10^k
    (10 s AIS -> 10, a 1 Hz gyro log -> 1, a 4 Hz NMEA 2000 fix rate -> 0.25)."""
    t = (
        (pd.to_datetime(times, utc=True) - pd.to_datetime(times, utc=True).iloc[0])
        .dt.total_seconds()
        .to_numpy()
    )
    steps = np.diff(t)
    steps = steps[steps > 0]
    if not len(steps):
        return 1.0
    raw = float(np.median(steps))
    decade = 10.0 ** math.floor(math.log10(raw))
    return min((step * decade for step in _NICE_STEPS), key=lambda c: abs(math.log(c / raw)))


def resolve_dt(dt, log_df: pd.DataFrame) -> float | None:
    """The sample time of ``voyage.dt``: a number [s], None (the log's own times) or ``auto`` (from the fixes)."""
    if isinstance(dt, str):
        if dt.strip().lower() != "auto":
            raise ConfigError(f"voyage.dt={dt!r}: a sample time in seconds, auto or null")
        return sample_time_of(log_df["time"])
    if dt is None:
        return None
    if not float(dt) > 0:
        raise ConfigError(f"voyage.dt={dt!r}: must be > 0 s")
    return float(dt)


def rot_field_is_informative(r_field: np.ndarray, r_heading: np.ndarray) -> tuple[bool, str]:
    """Whether the ROT field carries information about the yaw: (verdict, reason in words). Arrays (n,) [rad/s].

    Uninformative: under half the samples present; constant (e.g. always 0 when the transponder has no ROT
    input) while the heading turns at another rate; or, when the heading rate varies, uncorrelated with it
    (correlation <= 0.3) or off by more than half its rms on average.
    """
    ok = np.isfinite(r_field) & np.isfinite(r_heading)
    if ok.mean() < 0.5:
        return False, f"ROT present in only {ok.mean():.0%} of the samples"
    rf, rh = r_field[ok], r_heading[ok]
    small = 0.5 * DEG_PER_MIN
    rms_h = float(np.sqrt(np.mean(rh**2)))
    if rms_h < small:
        return True, "ROT present, heading steady"
    bias = abs(float(np.mean(rf) - np.mean(rh)))
    if np.std(rf) < 1e-9:
        if float(np.sqrt(np.mean((rf - rh) ** 2))) > 0.5 * rms_h:
            return (
                False,
                f"ROT is constant ({rf[0] / DEG_PER_MIN:.3g} deg/min) while the heading turns ({rms_h / DEG_PER_MIN:.2g} deg/min rms)",
            )
        return True, "ROT constant and equal to the heading rate"
    if np.std(rh) > small:
        corr = float(np.corrcoef(rf, rh)[0, 1])
        if not corr > 0.3:
            return False, f"ROT does not follow the heading rate (correlation {corr:.2f})"
        return True, f"ROT follows the heading rate (correlation {corr:.2f})"
    if bias > 0.5 * rms_h:
        return False, f"ROT is off the heading rate by {bias / DEG_PER_MIN:.2g} deg/min on average"
    return True, "ROT agrees with the heading rate"


def log_to_states(
    log_df: pd.DataFrame, voyage_cfg: Mapping | None = None, source: str = seg.IN_MEMORY
) -> pd.DataFrame:
    """Transform a voyage log into body-frame states, per segment, on a fixed time step.

    Args:
        log_df: voyage log (see :mod:`pine.voyage.readers`): time (UTC), lat, lon [deg], sog [kn], cog, hdg [deg],
            rot [deg/min] (optional, NaN = missing).
        voyage_cfg: the ``voyage`` config node or a mapping; a key it lacks takes the default of
            :class:`pine.config.voyage.VoyageConfig`: ``crs`` (None: zone of the first fix), ``dt`` [s] (1.0; None =
            keep the log's own times; ``auto``: :func:`sample_time_of`), ``max_gap`` [s] (60), ``min_segment`` [s] (300), ``min_speed_kn`` (2.0),
            ``rot`` (``auto`` | ``field`` | ``heading``), ``heading_rate`` ({method: central|savgol (savgol), window
            (11), order (2)}), ``heading`` (``grid`` (default): psi = HDG + meridian convergence of the CRS |
            ``true_north``: psi = HDG as in the paper).
        source: file name for messages.

    Returns:
        DataFrame, one row per sample: ``t`` [s since the first fix], ``time`` (UTC), ``u``, ``v`` [m/s] (eq. 4-5),
        ``r`` [rad/s], ``x`` [m North], ``y`` [m East], ``psi`` [rad, unwrapped over the voyage], ``sog`` [m/s],
        ``low_speed`` (bool: SOG < min_speed_kn, COG meaningless, kept out of training), ``segment`` (int);
        when the log has them, ``stw`` [m/s], ``delta`` [rad] (rudder), ``n`` [rps] (propeller) and the apparent
        wind ``awa`` [rad, + from starboard] and ``aws`` [m/s] (carried for a later wind model).
        ``attrs`` holds ``crs``, ``dt`` (the sample time used), ``epoch`` (UTC of t = 0), ``r_source`` and ``report`` (counts, notes).
    """
    counts: dict[str, float] = {}
    notes: list[str] = []
    if len(log_df) == 0:
        raise VoyageInputError(source, "the voyage log has no fix")
    log_df = seg.clean_times(log_df, counts, notes, source)
    vc = typed(VoyageConfig, voyage_cfg)
    dt = _sample_time(vc, log_df, notes)

    epoch = log_df["time"].iloc[0]
    t_raw = (log_df["time"] - epoch).dt.total_seconds().to_numpy()
    columns, crs = _fixes_in_frame(log_df, vc, notes)
    optional = [name for name in columns if name in _OPTIONAL_NAMES]
    pieces = _segments(t_raw, columns, vc, dt, counts, notes, source)
    r_head = [_heading_rate(p["psi"].to_numpy(), p["t"].to_numpy(), vc.heading_rate, counts) for p in pieces]
    r_source, why = _yaw_rate_source(pieces, r_head, vc.rot, notes, source)
    states = _with_yaw_rate(pieces, r_head, r_source, counts)
    _flag_low_speed(states, vc.min_speed_kn, counts, notes, source)
    states["time"] = epoch + pd.to_timedelta(states["t"].to_numpy(), unit="s")
    if r_source == "field" and counts.get("r_filled_from_heading"):
        notes.append(f"{counts['r_filled_from_heading']} samples without ROT: r from the heading rate there")
    states = states[
        ["t", "time", "u", "v", "r", "x", "y", "psi", "sog", "r_field", *optional, "low_speed", "segment"]
    ]
    report = _report(states, counts, notes)
    states.attrs.update(crs=crs, dt=dt, epoch=str(epoch), r_source=r_source, r_reason=why, report=report)
    return states


def _report(states: pd.DataFrame, counts: dict, notes: list[str]) -> dict:
    """The transform's report: counts, notes, the length of each segment [s] and their number."""
    lengths = states.groupby("segment")["t"].agg(lambda s: float(s.iloc[-1] - s.iloc[0]))
    return {
        "counts": counts,
        "notes": notes,
        "segment_seconds": [float(s) for s in lengths],
        "segments": int(len(lengths)),
    }


_OPTIONAL_NAMES = {name for name, _ in OPTIONAL_STATES.values()}


def _sample_time(vc: VoyageConfig, log_df: pd.DataFrame, notes: list[str]) -> float | None:
    """The sample time [s] of ``vc.dt`` (:func:`resolve_dt`; ``auto`` noted); an unknown ``vc.rot`` raises here,
    before any work."""
    dt = resolve_dt(vc.dt, log_df)
    if isinstance(vc.dt, str):
        notes.append(f"voyage.dt=auto: resampled at {dt:g} s (the median interval of the fixes, rounded)")
    if vc.rot not in ("auto", "field", "heading"):
        raise ValueError(f"voyage.rot must be auto, field or heading, got {vc.rot!r}")
    return dt


def _fixes_in_frame(
    log_df: pd.DataFrame, vc: VoyageConfig, notes: list[str]
) -> tuple[dict[str, np.ndarray], str]:
    """The fixes of the log in the voyage's one flat frame: (columns, crs).

    ``columns``, arrays (n,) per fix: u, v [m/s] (eq. 4-5), x [m North], y [m East] in ``vc.crs`` (None: the
    zone of the first fix), psi [rad, unwrapped; from grid north or true north per ``vc.heading``], sog [m/s],
    r_field [rad/s, NaN where the log has no ROT], then the optional states the log has (:data:`OPTIONAL_STATES`).
    """
    lat, lon = log_df["lat"].to_numpy(float), log_df["lon"].to_numpy(float)
    x, y, crs = project(lat, lon, vc.crs)
    sog = log_df["sog"].to_numpy(float) * KNOT
    u, v = body_velocities(
        sog, np.radians(log_df["cog"].to_numpy(float)), np.radians(log_df["hdg"].to_numpy(float))
    )
    psi = heading_to_psi(log_df["hdg"].to_numpy(float))
    if vc.heading == "grid":
        # psi from grid north, so that dx/dt = u cos psi - v sin psi holds in the projected frame (eq. 4-5 unchanged:
        # COG and HDG are both true angles)
        gamma = grid_convergence(lat, lon, crs)
        psi = psi + gamma
        notes.append(
            f"voyage.heading=grid: psi = HDG + meridian convergence ({np.degrees(gamma.min()):.2f} .. {np.degrees(gamma.max()):.2f} deg)"
        )
    elif vc.heading != "true_north":
        raise ValueError(f"voyage.heading must be true_north or grid, got {vc.heading!r}")
    r_field = rot_to_r(log_df["rot"].to_numpy(float)) if "rot" in log_df else np.full(len(log_df), np.nan)
    _note_zone_crossing(lat, lon, crs, notes)
    optional = {
        name: log_df[col].to_numpy(float) * factor
        for col, (name, factor) in OPTIONAL_STATES.items()
        if col in log_df and log_df[col].notna().any()
    }
    columns = {"u": u, "v": v, "x": x, "y": y, "psi": psi, "sog": sog, "r_field": r_field}
    return columns | optional, crs


def _note_zone_crossing(lat: np.ndarray, lon: np.ndarray, crs: str, notes: list[str]) -> None:
    """A note when the track (lat, lon (n,) [deg], about 200 fixes checked) leaves the UTM zone ``crs``."""
    step = max(1, len(lat) // 200)
    zone_of = {utm_crs(float(a), float(b)) for a, b in zip(lat[::step], lon[::step])}
    if len(zone_of - {crs}) > 0:
        notes.append(
            f"the track crosses into {sorted(zone_of - {crs})}; all fixes are projected in {crs} (one frame)"
        )


def _segments(
    t_raw: np.ndarray,
    columns: Mapping[str, np.ndarray],
    vc: VoyageConfig,
    dt: float | None,
    counts: dict,
    notes: list[str],
    source: str,
) -> list[pd.DataFrame]:
    """The runs between gaps > ``vc.max_gap`` [s] of the fix times ``t_raw`` (n,) [s], each at least
    ``vc.min_segment`` [s] and 3 fixes long, resampled at ``dt`` [s] (None: the fixes' own times): one
    DataFrame per segment with ``columns`` and ``t`` [s]. Shorter runs are dropped and counted; none left raises."""
    pieces = []
    dropped_short = 0
    for a, b in seg.split_segments(t_raw, vc.max_gap):
        tk = t_raw[a:b]
        if tk[-1] - tk[0] < max(vc.min_segment, 0.0) or b - a < 3:
            dropped_short += b - a
            counts["short_segments"] = counts.get("short_segments", 0) + 1
            continue
        cols = {name: values[a:b] for name, values in columns.items()}
        if dt:
            tk, cols = seg.resample(tk, cols, float(dt))
        cols["t"] = tk
        pieces.append(pd.DataFrame(cols))
    if dropped_short:
        msg = f"{source}: {counts['short_segments']:.0f} segments shorter than voyage.min_segment={vc.min_segment:g} s dropped ({dropped_short} fixes)"
        notes.append(msg)
        log.warning(msg)
    counts["short_segment_fixes"] = dropped_short
    if not pieces:
        raise VoyageInputError(
            source,
            f"no segment is long enough: every run between gaps > voyage.max_gap={vc.max_gap:g} s is shorter than voyage.min_segment={vc.min_segment:g} s: the log is too short for the model",
        )
    return pieces


def _yaw_rate_source(
    pieces: list[pd.DataFrame], r_head: list[np.ndarray], rot_mode: str, notes: list[str], source: str
) -> tuple[str, str]:
    """Where r comes from, decided on the whole voyage: (``field`` | ``heading``, the reason in words).

    ``rot_mode`` ``field`` / ``heading`` is obeyed (``field`` without any ROT value raises); ``auto`` takes the
    ROT field [rad/s] when :func:`rot_field_is_informative` finds it follows the heading rates ``r_head``
    (per segment, (n_k,) [rad/s]), both averaged over 60 s.
    """
    rf_all = np.concatenate([p["r_field"].to_numpy() for p in pieces])
    rh_all = np.concatenate(r_head)
    # decide on 60 s averages: a heading rate differentiated from a noisy gyro at 1 Hz is mostly noise, and
    # would make even a good ROT sensor look uncorrelated
    w = max(1, int(round(60.0 / float(np.median(np.diff(pieces[0]["t"])) if len(pieces[0]) > 1 else 1.0))))
    informative, why = rot_field_is_informative(_moving_average(rf_all, w), _moving_average(rh_all, w))
    if rot_mode == "field":
        if not np.isfinite(rf_all).any():
            raise VoyageInputError(
                source,
                "voyage.rot=field but the log has no ROT value; use voyage.rot=heading or auto",
                column="rot",
            )
        return "field", why
    if rot_mode == "heading":
        return "heading", why
    notes.append(f"voyage.rot=auto: r from the {'ROT field' if informative else 'heading rate'} ({why})")
    log.info(
        "%s: voyage.rot=auto: r from the %s (%s)",
        source,
        "ROT field" if informative else "heading rate",
        why,
    )
    return ("field" if informative else "heading"), why


def _with_yaw_rate(
    pieces: list[pd.DataFrame], r_head: list[np.ndarray], r_source: str, counts: dict
) -> pd.DataFrame:
    """The segments concatenated with ``r`` [rad/s] (the ROT field, its gaps filled from the heading rate, or the
    heading rate ``r_head``) and ``segment`` (0, 1, ...)."""
    out = []
    for k, (p, rh) in enumerate(zip(pieces, r_head)):
        p = p.copy()
        if r_source == "field":
            rf = p["r_field"].to_numpy()
            miss = ~np.isfinite(rf)
            counts["r_filled_from_heading"] = counts.get("r_filled_from_heading", 0) + int(miss.sum())
            p["r"] = np.where(miss, rh, rf)
        else:
            p["r"] = rh
        p["segment"] = k
        out.append(p)
    return pd.concat(out, ignore_index=True)


def _flag_low_speed(
    states: pd.DataFrame, min_speed_kn: float, counts: dict, notes: list[str], source: str
) -> None:
    """Add ``low_speed`` (bool: SOG < ``min_speed_kn`` [kn]) to ``states``, count and note those samples; raise
    when every sample is one."""
    states["low_speed"] = states["sog"].to_numpy() < min_speed_kn * KNOT
    counts["low_speed_samples"] = int(states["low_speed"].sum())
    if counts["low_speed_samples"]:
        notes.append(
            f"{counts['low_speed_samples']} samples below voyage.min_speed_kn={min_speed_kn:g} kn flagged low_speed (COG undefined): kept out of training"
        )
    if states["low_speed"].all():
        raise VoyageInputError(
            source,
            f"every sample is below the speed threshold voyage.min_speed_kn={min_speed_kn:g} kn (max SOG {states['sog'].max() / KNOT:.2f} kn): nothing to learn from",
        )


class LogToStates:
    """:func:`log_to_states` with the frame frozen, for logs that arrive piece by piece (real-time use).

    The CRS is fixed at the first call (``voyage_cfg.crs`` or the zone of the first fix) and psi continues
    unwrapped from the previous call, so consecutive chunks share one Earth frame and one heading branch.
    ``__call__(log_df)`` returns the states of the chunk (same columns as :func:`log_to_states`, ``t`` in
    seconds since the first fix of the first chunk).
    """

    def __init__(self, voyage_cfg: Mapping | VoyageConfig | None = None):
        self.cfg = typed(VoyageConfig, voyage_cfg)
        self.crs: str | None = self.cfg.crs
        self.epoch: pd.Timestamp | None = None
        self._psi_last: float | None = None

    def __call__(self, log_df: pd.DataFrame, source: str = "<stream>") -> pd.DataFrame:
        if self.epoch is None:
            self.epoch = log_df["time"].iloc[0]
        if self.crs is None:
            self.crs = utm_crs(float(log_df["lat"].iloc[0]), float(log_df["lon"].iloc[0]))
        states = log_to_states(log_df, dataclasses.replace(self.cfg, crs=self.crs), source)
        shift = (pd.Timestamp(states.attrs["epoch"]) - self.epoch).total_seconds()
        states["t"] = states["t"] + shift
        if self._psi_last is not None:
            two_pi = 2.0 * math.pi
            states["psi"] = states["psi"] + two_pi * np.round(
                (self._psi_last - states["psi"].iloc[0]) / two_pi
            )
        self._psi_last = float(states["psi"].iloc[-1])
        return states
