"""The reader a data config names (or detects): read_log, the one entry to every voyage log format."""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any

import pandas as pd

from pine.config import typed
from pine.config.voyage import NmeaOptions, VoyageLog
from pine.errors import ConfigError, VoyageInputError
from pine.paths import resolve_path
from pine.voyage.detect import detect_reader
from pine.voyage.nmea.assemble import declination_mode
from pine.voyage.readers.ais import read_ais_nmea
from pine.voyage.readers.n2k import read_n2k
from pine.voyage.readers.nmea import read_nmea
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.table import read_dma_ais, read_table

# the parser's options (one home: pine.config.voyage.NmeaOptions) and the voyage log's own max_age_s, sources
NMEA_OPTIONS = (*(f.name for f in fields(NmeaOptions)), "max_age_s", "sources")
READERS = ("auto", "table", "dma_ais", "nmea", "ais_nmea", "n2k")


def read_log(data_cfg: VoyageLog | Mapping[str, Any]) -> tuple[pd.DataFrame, ReadReport]:
    """Read the voyage log a data config describes: the ``data`` node or a mapping with ``reader``, ``path`` and
    the reader's options (the keys it lacks take the schema's defaults, pine.config.voyage.VoyageLog).
    ``reader: auto`` detects the format (:func:`pine.voyage.detect.detect_reader`) and notes what it found."""
    dc = typed(VoyageLog, data_cfg)
    reader, path, mmsi = dc.reader, resolve_path(dc.path), dc.mmsi
    detected = None
    if reader == "auto":
        detected = detect_reader(path, mmsi)
        reader = detected.reader
    nmea_options = {k: getattr(dc, k) for k in NMEA_OPTIONS}
    try:  # checked before reading, its key as the data config names it
        declination_mode(dc.declination)
    except ConfigError as exc:
        raise ConfigError(f"data.{exc}") from None
    if reader == "table":
        out = read_table(path, dc.columns, dc.units, dc.time_format, dc.time_zone, mmsi, dc.mmsi_column)
    elif reader == "dma_ais":
        out = read_dma_ais(path, mmsi)
    elif reader == "nmea" and mmsi is None:  # the assembler's options, as the data config sets them
        out = read_nmea(path, **nmea_options)
    elif reader in ("nmea", "ais_nmea"):  # data.mmsi names an AIS target of the NMEA stream (or none there)
        out = read_ais_nmea(path, mmsi, time_source=dc.time_source, require_checksum=dc.require_checksum)
    elif reader == "n2k":
        # read_n2k drops the options an NMEA 2000 log has no use for (checksum, sentence time)
        out = read_n2k(path, detected.n2k_format if detected else None, mmsi, **nmea_options)
    else:
        raise VoyageInputError(str(path), f"unknown data.reader {reader!r}: use one of {', '.join(READERS)}")
    if detected is not None:
        out[1].notes.insert(0, f"data.reader=auto: {detected.reason} -> reader {reader}")
    return out
