"""The table reader: any CSV or Parquet log through a column map and units, and the DMA AIS CSV."""

from __future__ import annotations

import logging
from collections import Counter
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd

from pine.errors import VoyageInputError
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
from pine.voyage.detect import header_map
from pine.voyage.readers.finish import _finish
from pine.voyage.readers.report import ReadReport
from pine.voyage.vessel import VesselInfo, ship_type_code, vessel_list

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
    "awa": ("deg", "rad"),
    "aws": ("kn", "m/s", "km/h"),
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
    if mmsi is not None and not mmsi_column:
        mmsi_column = found.mmsi
        if mmsi_column is None:
            raise VoyageInputError(
                source,
                f"data.mmsi={mmsi}: the table has no MMSI column to select that vessel by (data.mmsi_column); "
                "without data.mmsi it is read as one vessel's log",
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
