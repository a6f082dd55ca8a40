"""The NMEA 2000 reader: a text log decoded by the nmea2000 package, assembled like NMEA 0183."""

from __future__ import annotations

from collections import Counter
from pathlib import Path

import pandas as pd

from pine.errors import VoyageInputError
from pine.schema import LOG_COLUMNS
from pine.voyage.detect import detect_reader, n2k_format_name
from pine.voyage.n2k import AIS_POSITION_PGNS, AIS_STATIC_PGNS, ais_row, ais_static, assemble
from pine.voyage.nmea.records import BAD_REASONS
from pine.voyage.readers.finish import _finish
from pine.voyage.readers.nmea import _assembler_options, _fixes_frame
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.text import _text_lines, _utc
from pine.voyage.vessel import VesselInfo, vessel_list


def read_n2k(
    path: str | Path, n2k_format: str | None = None, mmsi: int | None = None, **options
) -> tuple[pd.DataFrame, ReadReport]:
    """Read an NMEA 2000 text log (:mod:`pine.voyage.n2k`: decoded by the ``nmea2000`` package, assembled by the
    NMEA 0183 assembler). ``n2k_format``: the package's format name (None: detected from the file).

    ``mmsi``: read that AIS target instead of the own ship, from its position reports (PGN 129038 class A,
    129039 class B; each dated by the stream clock at its record, like ``!AIVDM`` in NMEA 0183) and its static
    data (129794, 129809, 129810); an MMSI without a position report in the log is refused, naming the vessels
    the log holds. Without it the own ship is read and the AIS targets are noted."""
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
    counts, names, static = _ais_vessels(rec.ais)
    if mmsi is not None:
        return _ais_target(rec, report, int(mmsi), counts, names, static, n2k_format)
    df = _fixes_frame(fixes, asm, report)
    _counts_note(rec, report, n2k_format, len(df))
    if counts:
        report.note(
            f"the log also carries AIS position reports of other vessels ({vessel_list(counts, names)}): "
            "data.mmsi=<MMSI> reads one of them instead of the own ship"
        )
    return _finish(df, report, ais_sentinels=False)


def _counts_note(rec, report: ReadReport, n2k_format: str, fixes: int) -> None:
    report.read = rec.counts["lines"]
    for reason in (*BAD_REASONS, "ignored"):
        if rec.counts[reason]:
            report.drop(f"n2k_{reason}", rec.counts[reason])
    report.note(
        f"{n2k_format_name(n2k_format)}: {rec.counts['lines']} records, {fixes} fixes; not decoded or not used: "
        f"{dict(rec.ignored)}; unusable fields: { ({k: rec.counts[k] for k in BAD_REASONS if rec.counts[k]}) }"
    )


def _ais_vessels(ais: list) -> tuple[Counter, dict, dict]:
    """(position reports per MMSI, names, merged static data per MMSI) of the AIS records of an N2K log."""
    counts: Counter = Counter()
    names: dict = {}
    static: dict[int, VesselInfo] = {}
    for _, pgn, f in ais:
        if f.get("userId") is None:
            continue
        vessel = int(f["userId"])
        if pgn in AIS_POSITION_PGNS:
            counts[vessel] += 1
        elif pgn in AIS_STATIC_PGNS:
            info = ais_static(pgn, f)
            static[vessel] = static[vessel].merge(info) if vessel in static else info
            if info.name:
                names.setdefault(vessel, info.name)
    return counts, names, static


def _ais_target(rec, report: ReadReport, mmsi: int, counts, names, static, n2k_format: str):
    """The voyage log of one AIS target of an NMEA 2000 log (:func:`read_n2k` with ``mmsi``)."""
    if counts.get(mmsi, 0) == 0:
        raise VoyageInputError(
            report.source,
            f"no fix of MMSI {mmsi} (data.mmsi; no AIS position report PGN 129038/129039 of it); the log holds "
            f"{vessel_list(counts, names) or 'no AIS position report at all'}",
        )
    rows = []
    for t, pgn, f in rec.ais:
        if pgn not in AIS_POSITION_PGNS or f.get("userId") is None:
            continue
        if int(f["userId"]) != mmsi:
            report.drop("other_mmsi")
        elif t is None:
            report.drop("no_time")
        else:
            rows.append(ais_row(t, f))
    _counts_note(rec, report, n2k_format, len(rows))
    report.read = rec.counts["lines"]
    report.vessel = static.get(mmsi, VesselInfo(mmsi=mmsi))
    report.note(f"AIS target MMSI {mmsi} (data.mmsi) of the vessels {vessel_list(counts, names)}")
    if mmsi in static:
        report.note(f"static data of MMSI {mmsi}: {static[mmsi]}")
    if not rows:
        raise VoyageInputError(report.source, f"no AIS position report of MMSI {mmsi} has a clock time")
    df = pd.DataFrame(rows, columns=list(LOG_COLUMNS))
    df["time"] = _utc(df["time"])
    return _finish(df, report)
