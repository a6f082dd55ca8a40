"""The one input validation of a deployed PINE: the pyfunc (``mlflow models serve``, ``mlflow.pyfunc`` batch
predict) and ``pine estimate`` (each fix of the stream) check their inputs here, before any model call.

Each rule is either a documented repair (the value becomes missing and is replaced by a documented rule) or
makes a row *invalid*. An invalid row gets no estimate: with ``on_invalid="refuse"`` (the served model's
default) the whole request is refused with :class:`InvalidInput` naming the row, the column and the rule (an
HTTP 400 at the server); with ``on_invalid="skip"`` (the stream; ``params={"on_invalid": "skip"}`` at the
server) the row is left out and counted by rule. A problem of the request as a whole (no rows, a missing
column, unequal time steps for a model with a history window) is always refused. The rules (:data:`RULES`):

==================  =========================================================================================
``missing``         an empty value (JSON ``null``, ``NaN``) in a column the model needs
``not_a_number``    a value that is not a number (text)
``not_finite``      ``Infinity`` / ``-Infinity``
``sentinel``        an AIS "not available" code (HDG 511, SOG 102.3, COG 360, lat 91, lon 181; ROT -128, +-127):
                    missing. A missing or out-of-range ``rot`` is a repair: the yaw rate comes from the heading
``out_of_range``    lat outside +-90, lon outside +-180, SOG < 0, COG or HDG outside 0-360 deg
``time_unreadable`` a ``time`` that is neither POSIX seconds nor an ISO 8601 time (no zone = UTC)
``time_range``      a POSIX ``time`` outside 1980-2100 (milliseconds, or seconds since a start, are refused)
``time_duplicate``  a time equal to the latest earlier valid row's
``time_decreasing`` a time before the latest earlier valid row's (rows are never re-sorted)
``time_step``       (history models) steps that differ from the median step by more than 2 %: refused
``psi_wrapped``     (models with psi as input) a heading jump > pi between rows: psi must be unwrapped rad
``warmup``          (history models) the first history x stride rows, and as many after a left-out row: their
                    backward rates would need rows before them; no estimate, counted (always, not refused)
==================  =========================================================================================

Two input schemas, told apart by the columns present (values may be missing; that is a row rule, not a
schema error): ``states`` (the model's feature columns, e.g. ``u, v, r`` [+ ``t``] or ``u, v, r, x, y,
psi``) and ``voyage`` (``time, lat, lon, sog, cog, hdg`` [+ ``rot``], :data:`pine.schema.LOG_COLUMNS`). A
voyage row at SOG < 0.05 kn without COG gets COG = HDG (v = 0), as the voyage readers do.

The model call is not here (:func:`pine.deploy.pyfunc.predict_frame`); :class:`Checked` is what it gets:
the kept rows, their positions in the input, and their segments (a left-out row ends a segment).
"""

from __future__ import annotations

import math
from collections import Counter
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from pine.deploy.frame import STREAM_CHANNELS
from pine.errors import InputError
from pine.schema import LOG_COLUMNS, LOG_REQUIRED, TIME
from pine.voyage.readers.finish import AIS_SENTINELS

ON_INVALID = ("refuse", "skip")
RULES = (
    "missing",
    "not_a_number",
    "not_finite",
    "sentinel",
    "out_of_range",
    "time_unreadable",
    "time_range",
    "time_duplicate",
    "time_decreasing",
    "time_step",
    "psi_wrapped",
    "warmup",
)
STILL_KN = 0.05  # below this SOG a missing COG is the heading (the voyage readers' rule)
MAX_ROT_DEG_MIN = (
    720.0  # a larger |ROT| is corrupt (the NMEA stream's default limit): the heading rate is used
)
TIME_MIN, TIME_MAX = 315532800.0, 4102444800.0  # 1980-01-01 .. 2100-01-01 UTC [POSIX s]
STEP_RTOL = 0.02  # history models: allowed deviation of a time step from the median step


class InvalidInput(InputError):
    """An input a deployed model refuses: ``<source>: row R, column 'c': <why> [rule <rule>]``."""

    def __init__(
        self,
        source: str,
        message: str,
        column: str | None = None,
        row: int | None = None,
        rule: str | None = None,
    ):
        where = [source]
        if row is not None:
            where.append(f"row {row}")
        if column is not None:
            where.append(f"column {column!r}")
        ValueError.__init__(self, f"{', '.join(where)}: {message}" + (f" [rule {rule}]" if rule else ""))
        self.source, self.column, self.row, self.rule = source, column, row, rule


@dataclass
class Checked:
    """A request after validation. ``table``: the kept rows (numbers; ``time`` as POSIX s), in input order;
    ``rows``: their 0-based positions in the input (n,); ``segments``: a segment id per kept row (n,), a new
    one after each left-out row; ``dropped`` / ``repaired``: counts per rule; ``warmup``: rows to leave out
    at the start of each segment (history models)."""

    schema: str
    table: pd.DataFrame
    rows: np.ndarray
    segments: np.ndarray
    warmup: int = 0
    dropped: Counter = field(default_factory=Counter)
    repaired: Counter = field(default_factory=Counter)

    def estimable(self) -> np.ndarray:
        """Boolean mask (n,) of the kept rows that get an estimate (not within a segment's warmup)."""
        if not self.warmup or not len(self.rows):
            return np.ones(len(self.rows), dtype=bool)
        starts = np.r_[0, np.flatnonzero(np.diff(self.segments)) + 1]
        position = np.arange(len(self.rows)) - np.repeat(starts, np.diff(np.r_[starts, len(self.rows)]))
        return position >= self.warmup


@dataclass
class _Problems:
    """The first problem of each row: rule, column and a short text, filled column by column."""

    n: int
    rule: np.ndarray = None
    column: np.ndarray = None
    text: np.ndarray = None

    def __post_init__(self):
        self.rule = np.full(self.n, None, dtype=object)
        self.column = np.full(self.n, None, dtype=object)
        self.text = np.full(self.n, None, dtype=object)

    def mark(self, mask: np.ndarray, rule: str, column: str, text) -> None:
        """Rows in ``mask`` without an earlier problem get this one (``text``: str or a per-row callable)."""
        new = np.asarray(mask, dtype=bool) & (self.rule == None)  # noqa: E711 - elementwise on object arrays
        if not new.any():
            return
        self.rule[new], self.column[new] = rule, column
        for i in np.flatnonzero(new):
            self.text[i] = text(i) if callable(text) else text

    @property
    def bad(self) -> np.ndarray:
        return self.rule != None  # noqa: E711


def _show(value, limit: int = 60) -> str:
    """A value as the message shows it: its repr, cut at ``limit`` characters (a request may hold 1 MB strings)."""
    text = repr(value)
    return text if len(text) <= limit else f"{text[:limit]}... ({len(text)} characters)"


def _numbers(values: pd.Series) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(float64 values (n,), missing mask, not-a-number mask): null/NaN are missing, text is not a number."""
    a = values.to_numpy()
    if a.dtype.kind in "fiu":  # the common case, without pandas' per-call overhead
        out = a.astype(float)
        return out, np.isnan(out), np.zeros(len(a), dtype=bool)
    s = pd.Series(a, dtype=object)
    missing = s.isna().to_numpy()
    numbers = pd.to_numeric(s.map(lambda v: np.nan if isinstance(v, bool) else v), errors="coerce")
    out = numbers.to_numpy(dtype=float, na_value=np.nan)  # true/false are not measurements
    return out, missing, np.isnan(out) & ~missing


def _number_rules(p: _Problems, name: str, raw: pd.Series, values, missing, nan) -> np.ndarray:
    p.mark(missing, "missing", name, "empty value (null or NaN): the row has no valid inputs")
    p.mark(nan, "not_a_number", name, lambda i: f"{_show(raw.iloc[i])} is not a number")
    p.mark(np.isinf(values), "not_finite", name, lambda i: f"{float(values[i])!r} is not a finite number")
    return values


def posix_time(values: pd.Series) -> tuple[np.ndarray, np.ndarray]:
    """``time`` values -> (POSIX seconds (n,) float64, unreadable mask); numbers are POSIX seconds, text is
    a number or an ISO 8601 time (no zone = UTC), datetimes are taken as they are (naive = UTC)."""
    s = values.reset_index(drop=True)
    out = np.full(len(s), np.nan)
    missing = s.isna().to_numpy()
    if pd.api.types.is_datetime64_any_dtype(s):
        stamps = pd.to_datetime(s, utc=True)
        ok = stamps.notna().to_numpy()
        out[ok] = (stamps[ok] - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds().to_numpy()
        return out, np.zeros(len(s), dtype=bool)
    numbers, _, nan = _numbers(s)
    out[~nan] = numbers[~nan]
    text = nan & ~missing
    if text.any():
        stamps = pd.to_datetime(s[text].astype(str), utc=True, errors="coerce", format="ISO8601")
        ok = stamps.notna().to_numpy()
        idx = np.flatnonzero(text)
        out[idx[ok]] = (stamps[ok] - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds().to_numpy()
        unreadable = np.zeros(len(s), dtype=bool)
        unreadable[idx[~ok]] = True
        return out, unreadable
    return out, np.zeros(len(s), dtype=bool)


def _time_rules(p: _Problems, name: str, t: np.ndarray) -> None:
    """Duplicated / decreasing time against the latest earlier row that is valid so far (never re-sorted)."""
    valid = ~p.bad
    tv = np.where(valid, t, -np.inf)
    latest = np.r_[-np.inf, np.maximum.accumulate(tv)[:-1]]
    prev = lambda i: latest[i]  # noqa: E731
    p.mark(
        valid & (t == latest),
        "time_duplicate",
        name,
        lambda i: f"{float(t[i])!r} repeats the time of an earlier row",
    )
    p.mark(
        valid & (t < latest),
        "time_decreasing",
        name,
        lambda i: (
            f"{float(t[i])!r} is before an earlier row's {float(prev(i))!r} (rows must be in time order)"
        ),
    )


def _voyage_rules(df: pd.DataFrame, p: _Problems, repaired: Counter) -> pd.DataFrame:
    """Row rules of the voyage schema; returns the numeric table (time in POSIX s, rot NaN where repaired)."""
    codes = AIS_SENTINELS
    t, unreadable = posix_time(df["time"])
    p.mark(
        df["time"].isna().to_numpy(),
        "missing",
        "time",
        "empty value (null or NaN): the row has no valid inputs",
    )
    p.mark(
        unreadable,
        "time_unreadable",
        "time",
        lambda i: f"{_show(df['time'].iloc[i])} is neither POSIX seconds nor ISO 8601",
    )
    p.mark(np.isinf(t), "not_finite", "time", lambda i: f"{float(t[i])!r} is not a finite number")
    p.mark(
        np.isfinite(t) & ((t < TIME_MIN) | (t > TIME_MAX)),
        "time_range",
        "time",
        lambda i: (
            f"{float(t[i])!r} is not a POSIX time in seconds between 1980 and 2100 (milliseconds? seconds since a start?)"
        ),
    )
    out = {"time": t}
    limits = {
        "lat": (-90.0, 90.0),
        "lon": (-180.0, 180.0),
        "sog": (0.0, math.inf),
        "cog": (0.0, 360.0),
        "hdg": (0.0, 360.0),
    }
    nums = {name: _numbers(df[name]) for name in (*LOG_REQUIRED[1:], *(["rot"] if "rot" in df else []))}
    for name in LOG_REQUIRED[1:]:
        raw = df[name]
        values, missing, nan = nums[name]
        sentinel = np.isin(values, codes.get(name, ())) | ((values > 102.25) if name == "sog" else False)
        if name == "cog":  # at rest COG is undefined: the heading (v = 0)
            hdg, sog = nums["hdg"][0], nums["sog"][0]
            hdg_ok = (hdg >= 0.0) & (hdg <= 360.0) & ~np.isin(hdg, codes.get("hdg", ()))
            still = (missing | sentinel) & (sog >= 0.0) & (sog < STILL_KN) & hdg_ok
            repaired["cog_from_heading"] += int(still.sum())
            values = np.where(still, hdg, values)
            missing, sentinel = missing & ~still, sentinel & ~still
        _number_rules(p, name, raw, values, missing, nan)
        p.mark(
            sentinel,
            "sentinel",
            name,
            lambda i, v=values, n=name: (
                f"{float(v[i])!r} is the AIS 'not available' code of {n}: the row has no valid inputs"
            ),
        )
        lo, hi = limits[name]
        p.mark(
            np.isfinite(values) & ((values < lo) | (values > hi)),
            "out_of_range",
            name,
            lambda i, v=values, lo=lo, hi=hi: f"{float(v[i])!r} is outside {lo:g}..{hi:g}",
        )
        out[name] = values
    if "rot" in df.columns:  # optional: missing, a sentinel or a corrupt value -> the heading rate (a repair)
        rot, missing, nan = nums["rot"]
        useless = (
            nan | ~np.isfinite(rot) | np.isin(rot, codes.get("rot", ())) | (np.abs(rot) > MAX_ROT_DEG_MIN)
        ) & ~missing
        repaired["rot_from_heading"] += int(useless.sum())
        out["rot"] = np.where(useless, np.nan, rot)
    else:
        out["rot"] = np.full(len(df), np.nan)
    for name in STREAM_CHANNELS:  # optional: the rudder and revolutions a window model may read
        if name in df.columns:
            values, missing, nan = _numbers(df[name])
            _number_rules(p, name, df[name], values, missing, nan)
            out[name] = values
    _time_rules(p, "time", np.where(np.isfinite(t), t, np.nan))
    return pd.DataFrame(out)


def _state_rules(df: pd.DataFrame, columns: list[str], p: _Problems) -> pd.DataFrame:
    out = {}
    for name in columns:
        raw = df[name]
        values, missing, nan = _numbers(raw)
        out[name] = _number_rules(p, name, raw, values, missing, nan)
    if TIME in out:
        _time_rules(p, TIME, out[TIME])
    return pd.DataFrame(out)


def schema_of(df: pd.DataFrame, columns: list[str], source: str = "request") -> str:
    """``states`` when every model column is present, ``voyage`` when the voyage fields are; else refused
    naming the first missing column of the schema the input is closer to."""
    present = set(df.columns)
    if set(columns) <= present:
        return "states"
    if set(LOG_REQUIRED) <= present:
        return "voyage"
    miss_states = [c for c in columns if c not in present]
    miss_voyage = [c for c in LOG_REQUIRED if c not in present]
    closer = miss_states if len(miss_states) <= len(miss_voyage) else miss_voyage
    raise InvalidInput(
        source,
        f"is missing (have {sorted(map(str, present))}; give the states {columns} or the voyage fields "
        f"{list(LOG_COLUMNS)} (rot optional))",
        column=closer[0],
        rule="missing_column",
    )


def check_request(df: pd.DataFrame, model, on_invalid: str = "refuse", source: str = "request") -> Checked:
    """Validate a request for ``model`` (a :class:`pine.model.PineModel`) in either schema (module docstring).

    Raises :class:`InvalidInput` for a refused request; returns the kept rows otherwise."""
    if on_invalid not in ON_INVALID:
        raise InvalidInput(
            source, f"on_invalid={on_invalid!r}: choose one of {list(ON_INVALID)}", rule="params"
        )
    if not isinstance(df, pd.DataFrame):
        df = pd.DataFrame(df)
    df = df.reset_index(drop=True)
    columns = list(model.feature_columns)
    spec = getattr(model, "spec", None)
    history = int(getattr(spec, "history", 0) or 0) * int(getattr(spec, "history_stride", 1) or 1)
    if history and TIME not in columns:
        columns.append(TIME)
    schema = schema_of(df, columns, source)
    if schema == "states" and TIME in df.columns and TIME not in columns:
        columns.append(TIME)  # a t given to a model without history is checked too: rows in time order
    if len(df) == 0:
        raise InvalidInput(source, "the request has no rows", rule="no_rows")
    p = _Problems(len(df))
    repaired: Counter = Counter()
    if schema == "voyage":
        table = _voyage_rules(df, p, repaired)
        t_name = "time"
    else:
        table = _state_rules(df, columns, p)
        t_name = TIME if TIME in table.columns else None
    bad = p.bad
    if bad.any() and on_invalid == "refuse":
        i = int(np.flatnonzero(bad)[0])
        more = int(bad.sum()) - 1
        raise InvalidInput(
            source,
            f"{p.text[i]}" + (f" ({more} more invalid rows)" if more else ""),
            column=p.column[i],
            row=i,
            rule=p.rule[i],
        )
    dropped = Counter(p.rule[bad].tolist())
    rows = np.flatnonzero(~bad)
    segments = np.cumsum(bad)[rows]  # a left-out row starts a new segment
    kept = table.iloc[rows].reset_index(drop=True)
    checked = Checked(schema, kept, rows, segments, history, dropped, repaired)
    if len(rows) and t_name is not None and history:
        _check_steps(checked, kept[t_name].to_numpy(dtype=float), t_name, source)
    if len(rows) and schema == "states" and "psi" in model.feature_names:
        _check_wrap(checked, kept["psi"].to_numpy(dtype=float), source)
    estimable = checked.estimable()
    checked.dropped["warmup"] += int((~estimable).sum())
    if not estimable.any():
        if not len(rows):
            first = int(np.flatnonzero(bad)[0])
            raise InvalidInput(
                source,
                f"no row has valid inputs ({dict(dropped)}); first: {p.text[first]}",
                column=p.column[first],
                row=first,
                rule=p.rule[first],
            )
        left_out = f" ({dict(dropped)} left out)" if dropped else ""
        raise InvalidInput(
            source,
            f"the model needs {history} earlier equally spaced row(s) before its first estimate (history "
            f"window); send at least {history + 1} consecutive valid rows{left_out}",
            column=t_name,
            rule="warmup",
        )
    return checked


def _check_steps(checked: Checked, t: np.ndarray, name: str, source: str) -> None:
    same = np.diff(checked.segments) == 0
    steps = np.diff(t)[same]
    if not steps.size:
        return
    median = float(np.median(steps))
    off = np.abs(np.diff(t) - median) > STEP_RTOL * median
    off &= same
    if off.any():
        j = int(np.flatnonzero(off)[0]) + 1
        raise InvalidInput(
            source,
            f"step {t[j] - t[j - 1]:.6g} s differs from the median step {median:.6g} s by more than "
            f"{STEP_RTOL:.0%}: a model with a history window needs equally spaced rows (resample them, or stream "
            "them with pine estimate, which resamples)",
            column=name,
            row=int(checked.rows[j]),
            rule="time_step",
        )


def _check_wrap(checked: Checked, psi: np.ndarray, source: str) -> None:
    same = np.diff(checked.segments) == 0
    jump = (np.abs(np.diff(psi)) > math.pi) & same
    if jump.any():
        j = int(np.flatnonzero(jump)[0]) + 1
        raise InvalidInput(
            source,
            f"heading jumps from {psi[j - 1]:.6g} to {psi[j]:.6g} rad: psi must be in rad and unwrapped",
            column="psi",
            row=int(checked.rows[j]),
            rule="psi_wrapped",
        )


def check_fix(fix) -> tuple[str, str] | None:
    """The row rules for one stream fix (a :class:`pine.voyage.nmea.Fix`): (rule, column) of its first problem,
    or None. The NMEA parser has refused sentinels already (its own limits: an NMEA ROT of 127 deg/min is a
    rate, not the AIS code; its ROT limit is ``nmea.max_rot_deg_min``); time order is the stream's rule (:class:`pine.deploy.streaming.StreamClock`)."""
    for name, lo, hi in (
        ("time", TIME_MIN, TIME_MAX),
        ("lat", -90.0, 90.0),
        ("lon", -180.0, 180.0),
        ("sog", 0.0, 102.25),
        ("cog", 0.0, 360.0),
        ("hdg", 0.0, 360.0),
    ):
        value = getattr(fix, name)
        if value is None or math.isnan(float(value)):
            return "missing", name
        if math.isinf(float(value)):
            return "not_finite", name
        if not lo <= float(value) <= hi:
            return ("time_range" if name == "time" else "out_of_range"), name
    return None
