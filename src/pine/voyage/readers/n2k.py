"""The NMEA 2000 reader: a text log decoded by the nmea2000 package, assembled like NMEA 0183."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from pine.errors import VoyageInputError
from pine.voyage.detect import detect_reader, n2k_format_name
from pine.voyage.nmea.records import BAD_REASONS
from pine.voyage.readers.finish import _finish
from pine.voyage.readers.nmea import _assembler_options, _fixes_frame
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.text import _text_lines


def read_n2k(path: str | Path, n2k_format: str | None = None, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read an NMEA 2000 text log (:mod:`pine.voyage.n2k`: decoded by the ``nmea2000`` package, assembled by the
    NMEA 0183 assembler). ``n2k_format``: the package's format name (None: detected from the file)."""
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
        f"{n2k_format_name(n2k_format)}: {rec.counts['lines']} records, {len(df)} fixes; not decoded or not used: "
        f"{dict(rec.ignored)}; unusable fields: { ({k: rec.counts[k] for k in BAD_REASONS if rec.counts[k]}) }"
    )
    return _finish(df, report, ais_sentinels=False)
