"""Voyage log readers: every format becomes one table, the *voyage log*.

Voyage log columns (one row per fix, in file order):

========  ======================  ==========================================
time      datetime64[ns, UTC]     time of the fix
lat, lon  float [deg]             WGS84 latitude (+N), longitude (+E)
sog       float [kn]              speed over ground
cog       float [deg]             course over ground, true, 0-360
hdg       float [deg]             heading, true, 0-360
rot       float [deg/min]         rate of turn (+ to starboard), NaN if absent
stw       float [kn]              speed through water (optional column)
rudder    float [deg]             rudder angle, + turns the bow to starboard (optional)
rpm       float [rev/min]         propeller / shaft speed, - astern (optional)
========  ======================  ==========================================

Missing values are NaN, never numbers: the AIS "not available" codes (heading 511, SOG 102.3,
COG 360, ROT -128 and +-127 "turning, no sensor", lat 91, lon 181) become NaN in every reader.

Readers (``data.reader``; ``auto``, the default, detects it from the file: :mod:`pine.voyage.detect`):

* ``table``: any CSV or Parquet, with a column map and units in the config, or (no ``data.columns``) the
  header map of :func:`pine.voyage.detect.header_map` (``Latitude``, ``sog_kn``, ``heading [rad]`` ...);
* ``dma_ais``: Danish Maritime Authority AIS CSV (``# Timestamp``, ``MMSI``, ``Latitude`` ...), MMSI filter;
* ``nmea``: NMEA 0183 (RMC, GGA, GLL, VTG, HDT/THS/HDG, ROT, VHW, RSA, RPM, ZDA) through
  :mod:`pine.voyage.nmea`, the one parser of batch and stream (its docstring has the clock, HDG and source
  rules), checksums verified; one talker per quantity, chosen by a survey of the file;
* ``ais_nmea``: raw AIS ``!AIVDM``/``!AIVDO`` position reports (types 1/2/3 and class B 18/19) of one MMSI and
  its static data (types 5 and 24); the time is the stream's clock as :class:`pine.voyage.nmea.NmeaAssembler`
  keeps it (logger stamp, tag block ``c:``, else the RMC/ZDA sentences of the same stream), since the AIS
  sentence carries only the second;
* ``n2k``: NMEA 2000 text logs through the ``nmea2000`` package (:mod:`pine.voyage.n2k`).

Files with several vessels (AIS) need ``data.mmsi``; without it the error lists the vessels and their report
counts. The static data of the chosen vessel (AIS types 5/24, the DMA columns) is kept in
:attr:`ReadReport.vessel` for a ship derived from the log (:mod:`pine.voyage.vessel`).

Each reader returns ``(log, report)``; :class:`ReadReport` counts what was read, kept and dropped, per reason.
Bad input raises :class:`VoyageInputError`, whose message names the file and the cause.
"""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from pine.config import typed
from pine.config.voyage import VoyageLog
from pine.errors import VoyageInputError
from pine.paths import resolve_path
from pine.schema import (
    DEG,
    DEG_PER_MIN,
    KNOT,
    LOG_COLUMNS,
    LOG_OPTIONAL,
    LOG_REQUIRED,
    LOG_UNITS,
    RPS_PER_RPM,
)
from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.parse import split_line
from pine.voyage.nmea.records import BAD_REASONS, BadSentence
from pine.voyage.nmea.survey import survey_lines
from pine.voyage.vessel import VesselInfo, from_ais_message, ship_type_code, vessel_list

log = logging.getLogger("pine.voyage")


# AIS "not available" codes (ITU-R M.1371): become NaN.
AIS_SENTINELS = {
    "hdg": (511.0,),
    "sog": (102.3,),
    "cog": (360.0,),
    "rot": (-128.0, 127.0, -127.0),
    "lat": (91.0,),
    "lon": (181.0,),
}

DMA_COLUMNS = {
    "time": "# Timestamp",
    "lat": "Latitude",
    "lon": "Longitude",
    "sog": "SOG",
    "cog": "COG",
    "hdg": "Heading",
    "rot": "ROT",
}
DMA_TIME_FORMAT = "%d/%m/%Y %H:%M:%S"
NMEA_OPTIONS = ("max_age_s", "time_source", "require_checksum", "max_sog_kn", "max_rot_deg_min", "sources")
READERS = ("auto", "table", "dma_ais", "nmea", "ais_nmea", "n2k")


@dataclass
class ReadReport:
    """What one reader read, kept and dropped (counts per reason) and the notes it wants the user to see."""

    source: str
    reader: str
    read: int = 0  # rows (CSV/Parquet) or lines (NMEA) read
    kept: int = 0  # fixes in the voyage log
    dropped: Counter = field(default_factory=Counter)
    repaired: Counter = field(default_factory=Counter)  # rows kept after a documented repair, per reason
    notes: list[str] = field(default_factory=list)
    vessel: VesselInfo | None = None  # AIS static data of the vessel read (a ship derived from the log)
    sources: dict = field(default_factory=dict)  # quantity -> the talker / device used (NMEA 0183, NMEA 2000)

    def drop(self, reason: str, count: int = 1) -> None:
        if count:
            self.dropped[reason] += int(count)

    def note(self, message: str, level: int = logging.INFO) -> None:
        self.notes.append(message)
        log.log(level, "%s: %s", self.source, message)

    def metrics(self, prefix: str = "ingest") -> dict[str, float]:
        out = {f"{prefix}/read": float(self.read), f"{prefix}/kept": float(self.kept)}
        out.update({f"{prefix}/dropped/{k}": float(v) for k, v in sorted(self.dropped.items())})
        out.update({f"{prefix}/repaired/{k}": float(v) for k, v in sorted(self.repaired.items())})
        return out

    def summary(self) -> str:
        drops = ", ".join(f"{k}={v}" for k, v in sorted(self.dropped.items())) or "none"
        return f"{self.reader} reader: read {self.read}, kept {self.kept} fixes; dropped: {drops}"


# --- shared helpers -------------------------------------------------------------------------------
def _missing_sentinels(df: pd.DataFrame) -> pd.DataFrame:
    for col, codes in AIS_SENTINELS.items():
        if col in df:
            df.loc[df[col].isin(codes), col] = np.nan
    if "sog" in df:
        df.loc[df["sog"] > 102.25, "sog"] = np.nan  # 102.3 kn (and float variants of it) = n/a
    return df


def _finish(
    df: pd.DataFrame, report: ReadReport, ais_sentinels: bool = True
) -> tuple[pd.DataFrame, ReadReport]:
    """Sentinels to NaN, drop fixes that lack a required value or are out of range (counted), check non-empty.

    ``ais_sentinels=False`` for NMEA 0183, whose assembler has its own limits (ROT 127 deg/min is a rate there).
    """
    src = report.source
    for col in LOG_COLUMNS:
        if col not in df:
            df[col] = np.nan
    optional = [c for c in LOG_OPTIONAL if c in df and df[c].notna().any()]
    df = df[[*LOG_COLUMNS, *optional]].copy()
    if ais_sentinels:
        df = _missing_sentinels(df)
    bad_lat = df["lat"].notna() & (df["lat"].abs() > 90)
    bad_lon = df["lon"].notna() & (df["lon"].abs() > 180)
    for name, bad, rng in (
        ("lat_out_of_range", bad_lat, "-90..90"),
        ("lon_out_of_range", bad_lon, "-180..180"),
    ):
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            col = name[:3]
            report.note(
                f"{int(bad.sum())} fixes with {col} outside {rng} deg dropped (first at row {row}: {df[col].iloc[row]!r})",
                logging.WARNING,
            )
    keep = ~(bad_lat | bad_lon)
    report.drop("lat_out_of_range", int(bad_lat.sum()))
    report.drop("lon_out_of_range", int((bad_lon & ~bad_lat).sum()))
    df = df[keep]
    for col in ("time", "lat", "lon", "hdg", "sog"):
        miss = df[col].isna()
        report.drop(f"missing_{col}", int(miss.sum()))
        df = df[~miss]
    # COG is undefined when the ship does not move: keep such fixes (u = SOG, v = 0 later), drop the others.
    miss_cog = df["cog"].isna()
    still = miss_cog & (df["sog"] < 0.05)
    df.loc[still, "cog"] = df.loc[still, "hdg"]
    report.drop("missing_cog", int((miss_cog & ~still).sum()))
    if still.any():
        report.repaired["cog_from_heading"] += int(still.sum())
    if still.any():
        report.note(f"{int(still.sum())} fixes at SOG 0 without COG: COG set to the heading (v = 0)")
    df = df[~(miss_cog & ~still)].reset_index(drop=True)
    for col in ("cog", "hdg"):
        df[col] = np.mod(df[col].to_numpy(dtype=float), 360.0)
    report.kept = len(df)
    if report.kept == 0:
        raise VoyageInputError(src, f"no usable fix after reading ({report.summary()})")
    report.note(report.summary())
    return df, report


# The units a table log may give (data.units), as SI per unit; a value read in ``unit`` is multiplied by
# _UNIT_FACTORS[column][unit] into the log's own unit (pine.schema.LOG_UNITS).
_SI_PER_UNIT = {
    "kn": KNOT,
    "m/s": 1.0,
    "km/h": 1000.0 / 3600.0,
    "deg": DEG,
    "rad": 1.0,
    "deg/min": DEG_PER_MIN,
    "deg/s": DEG,
    "rad/s": 1.0,
    "rev/min": RPS_PER_RPM,
    "rev/s": 1.0,
}
_UNITS = {
    "sog": ("kn", "m/s", "km/h"),
    "cog": ("deg", "rad"),
    "hdg": ("deg", "rad"),
    "rot": ("deg/min", "deg/s", "rad/s"),
    "lat": ("deg",),
    "lon": ("deg",),
    "stw": ("kn", "m/s", "km/h"),
    "rudder": ("deg", "rad"),
    "rpm": ("rev/min", "rev/s"),
}
_UNIT_FACTORS = {
    col: {u: _SI_PER_UNIT[u] / _SI_PER_UNIT[LOG_UNITS[col]] for u in units} for col, units in _UNITS.items()
}


def _parse_time(
    values: pd.Series, source: str, column: str, time_format: str | None, time_zone: str = "UTC"
) -> pd.Series:
    """Times to datetime64[ns, UTC]; ``time_format`` a strftime pattern, 'unix' (seconds), or None (ISO 8601)."""
    try:
        if time_format == "unix":
            t = pd.to_datetime(pd.to_numeric(values, errors="raise"), unit="s", utc=True)
        else:
            t = pd.to_datetime(values, format=time_format, errors="coerce")
    except (ValueError, TypeError) as exc:
        raise VoyageInputError(source, f"time cannot be parsed ({exc})", column=column) from None
    bad = t.isna() & values.notna()
    if bad.any():
        row = int(np.flatnonzero(bad.to_numpy())[0])
        raise VoyageInputError(
            source,
            f"unparseable time {values.iloc[row]!r} ({int(bad.sum())} such rows; expected format {time_format or 'ISO 8601'})",
            column=column,
            row=row,
        )
    if getattr(t.dt, "tz", None) is None:
        t = t.dt.tz_localize(time_zone)
    return t.dt.tz_convert("UTC").astype("datetime64[ns, UTC]")


def _read_frame(path: Path, source: str, **csv_kwargs) -> pd.DataFrame:
    if not path.exists():
        raise VoyageInputError(source, "no such file")
    if path.stat().st_size == 0:
        raise VoyageInputError(source, "the file is empty")
    try:
        if path.suffix.lower() == ".parquet":
            return pd.read_parquet(path)
        return pd.read_csv(path, **csv_kwargs)
    except pd.errors.EmptyDataError:
        raise VoyageInputError(source, "the file is empty (no header, no rows)") from None
    except Exception as exc:
        raise VoyageInputError(
            source, f"cannot be read as {path.suffix.lstrip('.') or 'csv'}: {exc}"
        ) from None


# --- table (CSV / Parquet with a column map) -------------------------------------------------------
def _static_vessel(raw: pd.DataFrame, static: Mapping[str, str], mmsi, source: str) -> VesselInfo | None:
    """AIS static columns of a table (DMA, MarineCadastre: Length, Width, Draught, Ship type, Name) -> VesselInfo."""
    if not static:
        return None

    def first(key):
        col = static.get(key)
        if col is None or col not in raw:
            return None
        values = raw[col].dropna()
        values = values[values.astype(str).str.strip() != ""]
        return values.iloc[0] if len(values) else None

    def number(key):
        v = pd.to_numeric(pd.Series([first(key)]), errors="coerce").iloc[0]
        return float(v) if pd.notna(v) and v > 0 else None

    name = first("name")
    return VesselInfo(
        mmsi=int(mmsi) if mmsi is not None else None,
        name=str(name).strip() if name is not None else None,
        ship_type=ship_type_code(first("ship_type")),
        length=number("length"),
        beam=number("beam"),
        draught=number("draught"),
        source=f"static columns of {Path(source).name}",
    )


def _one_vessel(ids: pd.Series, names: pd.Series | None, mmsi, source: str, column: str) -> pd.Series:
    """The rows of vessel ``mmsi`` (a mask); with ``mmsi`` None the file must hold one vessel, else the error
    lists the vessels with their report counts."""
    ids = pd.to_numeric(ids, errors="coerce")
    counts = Counter(int(x) for x in ids.dropna())
    label = {}
    if names is not None:
        for i, n in zip(ids, names):
            if pd.notna(i) and isinstance(n, str) and n.strip():
                label.setdefault(int(i), n.strip())
    if mmsi is None:
        if len(counts) > 1:
            raise VoyageInputError(
                source,
                f"holds {len(counts)} vessels: set data.mmsi to one of them ({vessel_list(counts, label)})",
                column=column,
            )
        return ids.notna() | ids.isna()
    mine = ids == int(mmsi)
    if not mine.any():
        raise VoyageInputError(
            source, f"no fix of MMSI {mmsi}; the file holds {vessel_list(counts, label)}", column=column
        )
    return mine


def read_table(
    path: str | Path,
    columns: Mapping[str, str] | None = None,
    units: Mapping[str, str] | None = None,
    time_format: str | None = None,
    time_zone: str = "UTC",
    mmsi: int | None = None,
    mmsi_column: str | None = None,
    reader_name: str = "table",
) -> tuple[pd.DataFrame, ReadReport]:
    """Read a CSV/Parquet log with a column map ``{log column: file column}`` and ``units`` per column; without
    ``columns``, the header map of :func:`pine.voyage.detect.header_map` names them (and their units).

    ``rot`` and the optional ``stw``, ``rudder``, ``rpm`` may be absent (map them to null). Units: sog/stw
    kn|m/s|km/h, cog/hdg/rudder deg|rad, rot deg/min|deg/s|rad/s, rpm rev/min|rev/s. With an MMSI column only
    the rows of ``mmsi`` are kept (others counted as ``other_mmsi``); a file of several vessels needs ``mmsi``.
    """
    from pine.voyage.detect import header_map

    path = Path(path)
    source = str(path)
    report = ReadReport(source, reader_name)
    raw = _read_frame(path, source, dtype=str, keep_default_na=True)
    report.read = len(raw)
    if len(raw) == 0:
        raise VoyageInputError(source, "the file has a header but no rows")
    found = header_map(raw.columns)
    if columns is None:
        columns = dict(found.columns)
        units = {**found.units, **(units or {})}
        mmsi_column = mmsi_column or found.mmsi
        report.note(
            f"columns by the header map: {columns}" + (f", units {found.units}" if found.units else "")
        )
    columns = {k: v for k, v in columns.items() if v}
    units = {**LOG_UNITS, **(units or {})}  # a column without a unit is in the log's own
    need = [c for c in LOG_REQUIRED if c not in columns]
    if need:
        raise VoyageInputError(
            source, f"no file column for {need} (data.columns; file has {list(raw.columns)[:12]})"
        )
    for key, col in [
        *columns.items(),
        *([("mmsi", mmsi_column)] if mmsi is not None and mmsi_column else []),
    ]:
        if col not in raw.columns:
            raise VoyageInputError(
                source, f"required column is missing for {key!r} (file has {list(raw.columns)})", column=col
            )
    name_col = found.static.get("name")
    if mmsi_column and mmsi_column in raw:
        mine = _one_vessel(raw[mmsi_column], raw[name_col] if name_col else None, mmsi, source, mmsi_column)
        report.drop("other_mmsi", int((~mine).sum()))
        raw = raw[mine.to_numpy()].reset_index(drop=True)
        if mmsi is None:
            ids = pd.to_numeric(raw[mmsi_column], errors="coerce").dropna()
            mmsi = int(ids.iloc[0]) if len(ids) else None
    report.vessel = _static_vessel(raw, found.static, mmsi, source)
    time_text = raw[columns["time"]]
    numeric = (
        not pd.api.types.is_datetime64_any_dtype(time_text)
        and pd.to_numeric(time_text, errors="coerce").notna().all()
    )
    if time_format is None and numeric:
        time_format = "unix"  # seconds since 1970 (a logger's own table)
        report.note(f"column {columns['time']!r} holds numbers: read as unix seconds (UTC)")
    df = pd.DataFrame({"time": _parse_time(time_text, source, columns["time"], time_format, time_zone)})
    for key in ("lat", "lon", "sog", "cog", "hdg", "rot", *LOG_OPTIONAL):
        if key not in columns:
            if key in LOG_COLUMNS:
                df[key] = np.nan
            continue
        col = columns[key]
        text = raw[col]
        values = pd.to_numeric(text, errors="coerce")
        bad = values.isna() & text.notna() & (text.astype(str).str.strip() != "")
        if bad.any():
            row = int(np.flatnonzero(bad.to_numpy())[0])
            report.drop(f"unparseable_{key}", 0)  # counted below as missing_<key> when the value is required
            report.note(
                f"{int(bad.sum())} non-numeric values in column {col!r} (first at row {row}: {text.iloc[row]!r}) read as missing",
                logging.WARNING,
            )
        unit = units[key]
        try:
            factor = _UNIT_FACTORS[key][unit]
        except KeyError:
            raise VoyageInputError(
                source,
                f"unknown unit {unit!r} for {key} (data.units; use one of {list(_UNIT_FACTORS[key])})",
                column=col,
            ) from None
        df[key] = values.to_numpy(dtype=float) * factor
    return _finish(df, report)


def read_dma_ais(path: str | Path, mmsi: int | None = None) -> tuple[pd.DataFrame, ReadReport]:
    """Read a Danish Maritime Authority AIS CSV; ``mmsi`` selects one vessel (required if the file holds several:
    the error lists them with their report counts). The static columns give :attr:`ReadReport.vessel`."""
    return read_table(
        path, DMA_COLUMNS, {}, DMA_TIME_FORMAT, "UTC", mmsi=mmsi, mmsi_column="MMSI", reader_name="dma_ais"
    )


# --- NMEA 0183 -------------------------------------------------------------------------------------
def _utc(posix_s) -> pd.Series:
    """POSIX seconds -> datetime64[ns, UTC], rounded to the microsecond (the float's last bits are not time)."""
    us = np.round(np.asarray(posix_s, dtype=float) * 1e6).astype("int64")
    return pd.Series(pd.to_datetime(us, unit="us", utc=True)).astype("datetime64[ns, UTC]")


def _text_lines(path: Path, source: str) -> list[str]:
    if not path.exists():
        raise VoyageInputError(source, "no such file")
    lines = [ln for ln in path.read_text(errors="replace").splitlines() if ln.strip()]
    if not lines:
        raise VoyageInputError(source, "the file is empty")
    return lines


def _source_notes(report: ReadReport, asm: NmeaAssembler, what: str = "talker") -> None:
    """Which talker (device) gave each quantity, and how many readings of the others were not used."""
    for q, info in asm.source_report().items():
        used = ", ".join(f"{t} ({n} readings)" for t, n in info["used"].items())
        text = f"{q}: {what} {used}"
        if info["unused"]:
            rest = ", ".join(f"{t} ({n})" for t, n in info["unused"].items())
            text += f"; not used: {rest}"
            for t, n in info["unused"].items():
                report.drop(f"unused_source/{q}/{t}", n)
        report.sources[q] = ", ".join(info["used"])
        report.note(text)
    if asm.counts["source_switch"]:
        report.note(
            f"{asm.counts['source_switch']} hand-overs to another {what} after the chosen one fell silent"
        )


def _fixes_frame(fixes, asm: NmeaAssembler, report: ReadReport) -> pd.DataFrame:
    """The voyage log of the assembler's fixes (the counts and notes of read_nmea and read_n2k)."""
    report.read = asm.counts["lines"]
    for reason in BAD_REASONS:
        report.drop(f"bad_{reason}", asm.counts[reason])
    for kind, n in asm.ignored.items():
        report.drop(f"ignored_{kind}", n)
    report.drop("stale_fix", asm.counts["stale"])
    report.drop("repeated_time", asm.counts["repeated_time"])
    if not fixes:
        needs = {
            "pos": "no valid position (RMC, GGA, GLL; PGN 129025/129029)",
            "vel": "no speed and course over ground (RMC, VTG; PGN 129026)",
            "hdg": "no heading (HDT, THS, HDG with variation; PGN 127250/127257): the heading is required",
        }
        missing = [text for q, text in needs.items() if q not in asm.seen]
        cause = "; ".join(missing) or "no fix with a clock time (no logger stamp, tag block or RMC/ZDA date)"
        raise VoyageInputError(report.source, f"no fix: {cause} ({report.summary()})")
    _source_notes(report, asm, "talker" if report.reader == "nmea" else "NMEA 2000 source")
    df = pd.DataFrame([fix.as_dict() for fix in fixes]).reindex(columns=[*LOG_COLUMNS, *LOG_OPTIONAL])
    df["time"] = _utc(df["time"])
    for col in ("rot", *LOG_OPTIONAL):
        df[col] = df[col].astype(float)  # None (not within max_age_s) -> NaN
    present = [c for c in LOG_OPTIONAL if df[c].notna().any()]
    if present:
        report.note(f"optional quantities read: {present} (kept as states stw, delta, n)")
    if df["rot"].isna().all():
        report.note("no rate of turn: the yaw rate will come from the heading (voyage.rot=auto/heading)")
    for name, what in (
        ("cog_from_heading", "fixes at SOG 0 without COG: COG set to the heading (v = 0)"),
        ("clock_back", "times the clock went back: fixes kept in file order"),
    ):
        if asm.counts[name]:
            report.repaired[name] += int(asm.counts[name])
            report.note(f"{asm.counts[name]} {what}")
    return df


def _assembler_options(options: Mapping[str, Any]) -> dict:
    out = dict(options)
    out["sources"] = dict(out.get("sources") or {})
    return out


def read_nmea(path: str | Path, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read an NMEA 0183 log into a voyage log through :class:`pine.voyage.nmea.NmeaAssembler`, the parser
    ``pine estimate`` streams with: every line is fed to it, each fix it emits is one row (file order).

    ``options`` are the assembler's (``max_age_s``, ``time_source``, ``require_checksum``, ``max_sog_kn``,
    ``max_rot_deg_min``, ``sources``); the clock, HDG and source rules are in :mod:`pine.voyage.nmea`. The file
    is surveyed first (:func:`pine.voyage.nmea.survey_lines`): of several talkers of one quantity, the one
    with the most readings is used (``sources`` overrides per quantity), the others are counted
    (``unused_source/<quantity>/<talker>``). Every unusable line is counted in the report: ``bad_<reason>``,
    ``ignored_<type>`` (sentences without use here, AIS of other vessels), ``stale_fix`` / ``repeated_time``.
    """
    path = Path(path)
    source = str(path)
    text = _text_lines(path, source)
    report = ReadReport(source, "nmea")
    options = _assembler_options(options)
    chosen = survey_lines(text, options.get("require_checksum", True))
    options["sources"] = {**chosen, **options["sources"]}
    asm = NmeaAssembler(**options)
    fixes = list(asm.feed_many(text))
    df = _fixes_frame(fixes, asm, report)
    report.note(f"{len(df)} fixes; {asm.counts['sentences']} sentences, ignored {dict(asm.ignored)}")
    if asm.ignored.get("vdm"):
        counts, names = ais_vessels(text)
        if counts:
            report.note(
                f"the stream also carries AIS reports of other vessels ({vessel_list(counts, names)}): "
                "data.mmsi=<MMSI> reads one of them instead of the own ship"
            )
    return _finish(df, report, ais_sentinels=False)


# --- NMEA 2000 -------------------------------------------------------------------------------------
def read_n2k(path: str | Path, n2k_format: str | None = None, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read an NMEA 2000 text log (:mod:`pine.voyage.n2k`: decoded by the ``nmea2000`` package, assembled by the
    NMEA 0183 assembler). ``n2k_format``: the package's format name (None: detected from the file)."""
    from pine.voyage.detect import detect_reader
    from pine.voyage.n2k import assemble

    path = Path(path)
    source = str(path)
    _text_lines(path, source)
    if n2k_format is None:
        found = detect_reader(path)
        if found.reader != "n2k":
            raise VoyageInputError(source, f"not an NMEA 2000 text log (it reads as {found.reason})")
        n2k_format = found.n2k_format
    report = ReadReport(source, "n2k")
    options = _assembler_options(options)
    options.pop("require_checksum", None)  # NMEA 2000 frames carry no NMEA 0183 checksum
    options.pop("time_source", None)
    fixes, asm, rec, _ = assemble(path, n2k_format, **options)
    df = _fixes_frame(fixes, asm, report)
    report.read = rec.counts["lines"]
    for reason in (*BAD_REASONS, "ignored"):
        if rec.counts[reason]:
            report.drop(f"n2k_{reason}", rec.counts[reason])
    report.note(
        f"NMEA 2000 ({n2k_format}): {rec.counts['lines']} records, {len(df)} fixes; not decoded or not used: "
        f"{dict(rec.ignored)}; unusable fields: { ({k: rec.counts[k] for k in BAD_REASONS if rec.counts[k]}) }"
    )
    return _finish(df, report, ais_sentinels=False)


# --- raw AIS (!AIVDM) --------------------------------------------------------------------------------
AIS_POSITION_TYPES = (1, 2, 3, 18, 19)  # class A position reports, class B (18) and extended class B (19)
AIS_STATIC_TYPES = (5, 24)


class _Fragments:
    """Multi-sentence AIS messages (type 5 takes two): fragments joined by (talker, sequence id, channel)."""

    def __init__(self):
        self._open: dict[tuple, list[str]] = {}
        self.incomplete = 0

    def add(self, sentence: str) -> list[str] | None:
        parts = sentence.split(",")
        try:
            total, index = int(parts[1]), int(parts[2])
        except (IndexError, ValueError):
            return None
        if total == 1:
            return [sentence]
        key = (parts[0], parts[3], parts[4])
        if index == 1:
            if key in self._open:
                self.incomplete += 1
            self._open[key] = [sentence]
            return None
        frags = self._open.get(key)
        if frags is None or len(frags) != index - 1:
            self.incomplete += 1
            self._open.pop(key, None)
            return None
        frags.append(sentence)
        if index == total:
            return self._open.pop(key)
        return None


def _ais_messages(lines: Iterable[str], asm: NmeaAssembler | None = None):
    """(stream time [s POSIX] or None, decoded pyais message or an error reason) of each AIS message in
    ``lines``; every line also goes through ``asm`` so its clock follows the stream (RMC/ZDA, tag blocks)."""
    from pyais import decode
    from pyais.exceptions import InvalidNMEAChecksum

    frags = _Fragments()
    for line in lines:
        if asm is not None:
            asm.feed(line)
        try:
            sentence = split_line(line, require_checksum=False).sentence
        except BadSentence:
            yield None, "not_ais"
            continue
        if not sentence.startswith("!") or sentence[3:6] not in ("VDM", "VDO"):
            yield None, "not_ais"
            continue
        group = frags.add(sentence)
        if group is None:
            continue
        try:
            msg = decode(*group, error_if_checksum_invalid=True)
        except InvalidNMEAChecksum:
            yield None, "bad_checksum"
            continue
        except Exception:
            yield None, "undecodable"
            continue
        yield (asm.now() if asm is not None else None), msg
    if frags.incomplete:
        yield None, "incomplete_fragments"


def ais_vessels(lines: Iterable[str]) -> tuple[Counter, dict]:
    """(position reports per MMSI, names from static data) of the AIS lines in ``lines``."""
    counts: Counter = Counter()
    names: dict = {}
    for _, msg in _ais_messages(lines):
        if isinstance(msg, str):
            continue
        if msg.msg_type in AIS_POSITION_TYPES:
            counts[int(msg.mmsi)] += 1
        elif msg.msg_type in AIS_STATIC_TYPES:
            name = str(getattr(msg, "shipname", "") or "").strip(" @")
            if name:
                names.setdefault(int(msg.mmsi), name)
    return counts, names


def _report_time(stamp: pd.Timestamp, second: int) -> pd.Timestamp:
    """The report's own UTC second near the stream clock (the clock marks reception, the second the fix)."""
    if second < 60:
        cand = stamp.floor("min") + pd.Timedelta(seconds=second)
        for c in (cand, cand - pd.Timedelta(minutes=1), cand + pd.Timedelta(minutes=1)):
            if abs((c - stamp).total_seconds()) <= 30:
                return c
    return stamp


def read_ais_nmea(path: str | Path, mmsi: int | None = None, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read raw AIS NMEA (``!AIVDM``/``!AIVDO``) position reports (types 1, 2, 3, 18, 19) of one vessel via pyais,
    with its static data (types 5 and 24, multi-sentence messages joined).

    The AIS message carries only the UTC second; each report is dated by the stream's clock at its line, as
    :class:`pine.voyage.nmea.NmeaAssembler` keeps it (``options``: its ``time_source``, ``require_checksum``):
    a leading logger time stamp, an NMEA 4 tag block ``c:``, else the RMC/ZDA date and time of the NMEA 0183
    sentences of the same stream. The report's own second then corrects the clock when within 30 s of it.
    Reports before any clock are dropped (``no_time``). ``mmsi`` selects the vessel; a file of several vessels
    without it is an error that lists them with their report counts.
    """
    path = Path(path)
    source = str(path)
    lines = _text_lines(path, source)
    report = ReadReport(source, "ais_nmea")
    clock_options = {k: options[k] for k in ("time_source", "require_checksum") if k in options}
    asm = NmeaAssembler(**clock_options)
    rows = []
    seen: Counter = Counter()
    names: dict = {}
    static: dict[int, VesselInfo] = {}
    for t, msg in _ais_messages(lines, asm):
        report.read += 1
        if isinstance(msg, str):
            report.drop(msg)
            continue
        vessel = int(msg.mmsi)
        if msg.msg_type in AIS_STATIC_TYPES:
            info = from_ais_message(msg.asdict(), f"AIS type {msg.msg_type}")
            static[vessel] = static[vessel].merge(info) if vessel in static else info
            if info.name:
                names.setdefault(vessel, info.name)
            report.drop("static_data")  # not a position: used for the vessel's particulars
            continue
        if msg.msg_type not in AIS_POSITION_TYPES:
            report.drop("not_position_report")
            continue
        seen[vessel] += 1
        if mmsi is not None and vessel != int(mmsi):
            report.drop("other_mmsi")
            continue
        if t is None:
            report.drop("no_time")
            continue
        stamp = _report_time(_utc([t]).iloc[0], int(msg.second))
        turn = getattr(msg, "turn", None)
        rot = float(turn) if type(turn) is float else np.nan  # TurnRate enums: n/a or turning without sensor
        heading = getattr(msg, "heading", None)
        rows.append(
            (
                stamp,
                float(msg.lat),
                float(msg.lon),
                float(msg.speed),
                float(msg.course),
                float(heading) if heading is not None else np.nan,
                rot,
            )
        )
    report.read = len(lines)
    if mmsi is None and len(seen) > 1:
        raise VoyageInputError(
            source, f"holds {len(seen)} vessels: set data.mmsi to one of them ({vessel_list(seen, names)})"
        )
    if mmsi is not None and seen.get(int(mmsi), 0) == 0:
        raise VoyageInputError(
            source,
            f"no fix of MMSI {mmsi} (no position report); the file holds {vessel_list(seen, names) or 'none'}",
        )
    if not rows:
        raise VoyageInputError(source, f"no usable AIS position report ({dict(report.dropped)})")
    target = int(mmsi) if mmsi is not None else next(iter(seen))
    report.vessel = static.get(target, VesselInfo(mmsi=target))
    if target in static:
        report.note(f"static data of MMSI {target}: {static[target]}")
    if "other_mmsi" in report.dropped:
        report.note(f"MMSI {target} of the vessels {vessel_list(seen, names)}")
    df = pd.DataFrame(rows, columns=list(LOG_COLUMNS))
    df["time"] = pd.to_datetime(df["time"], utc=True).astype("datetime64[ns, UTC]")
    return _finish(df, report)


# --- dispatch ----------------------------------------------------------------------------------------
def read_log(data_cfg: VoyageLog | Mapping[str, Any]) -> tuple[pd.DataFrame, ReadReport]:
    """Read the voyage log a data config describes: the ``data`` node or a mapping with ``reader``, ``path`` and
    the reader's options (the keys it lacks take the schema's defaults, pine.config.voyage.VoyageLog).
    ``reader: auto`` detects the format (:func:`pine.voyage.detect.detect_reader`) and notes what it found."""
    dc = typed(VoyageLog, data_cfg)
    reader, path, mmsi = dc.reader, resolve_path(dc.path), dc.mmsi
    detected = None
    if reader == "auto":
        from pine.voyage.detect import detect_reader

        detected = detect_reader(path, mmsi)
        reader = detected.reader
    nmea_options = {k: getattr(dc, k) for k in NMEA_OPTIONS}
    if reader == "table":
        out = read_table(path, dc.columns, dc.units, dc.time_format, dc.time_zone, mmsi, dc.mmsi_column)
    elif reader == "dma_ais":
        out = read_dma_ais(path, mmsi)
    elif reader == "nmea":  # the assembler's options, as the data config sets them
        out = read_nmea(path, **nmea_options)
    elif reader == "ais_nmea":
        out = read_ais_nmea(path, mmsi, time_source=dc.time_source, require_checksum=dc.require_checksum)
    elif reader == "n2k":
        options = {k: nmea_options[k] for k in ("max_age_s", "max_sog_kn", "max_rot_deg_min", "sources")}
        out = read_n2k(path, detected.n2k_format if detected else None, **options)
    else:
        raise VoyageInputError(str(path), f"unknown data.reader {reader!r}: use one of {', '.join(READERS)}")
    if detected is not None:
        out[1].notes.insert(0, f"data.reader=auto: {detected.reason} -> reader {reader}")
    return out
