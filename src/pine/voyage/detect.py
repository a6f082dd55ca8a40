"""Which reader a voyage log needs (``data.reader: auto``), told from the file itself.

:func:`detect_reader` looks at the file's first bytes and lines:

* Parquet (magic ``PAR1``) -> ``table`` with the header map below;
* text lines in an NMEA 2000 text format that the ``nmea2000`` package recognises (canboat plain / fast, which
  is what Actisense's tools write; YDRAW; Actisense N2K ASCII; candump; PCDIN ...) -> ``n2k``;
* NMEA 0183 sentences (``$``) and AIS (``!AIVDM``), with or without logger time stamps or tag blocks: ``nmea``
  for the own ship when the lines carry own-ship positions, ``ais_nmea`` when ``data.mmsi`` names a target
  (or when the file holds only AIS);
* CSV with the DMA columns (``# Timestamp``, ``MMSI``, ``Latitude`` ...) -> ``dma_ais``;
* any other CSV whose header the map :data:`HEADER_ALIASES` covers -> ``table``.

Anything else is "no known format": one line naming the file and what was looked for.

**Header map** (:func:`header_map`): a column is recognised by its name, case, spaces and punctuation aside
(``Latitude``, ``lat``, ``LAT`` ...), with a unit taken from a suffix or bracket (``sog_kn``, ``SOG [m/s]``,
``heading_rad``, ``rot (deg/s)``); without one the column is in the voyage log's unit (kn, deg, deg/min).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

from pine.errors import VoyageInputError
from pine.schema import LOG_REQUIRED
from pine.voyage.nmea.parse import split_line
from pine.voyage.nmea.records import BadSentence

SNIFF_LINES = 400

# log column -> recognised header names (normalised: lower case, letters and digits only)
HEADER_ALIASES: dict[str, tuple[str, ...]] = {
    "time": ("time", "timestamp", "datetime", "utc", "timeutc", "utctime", "basedatetime", "date", "t"),
    "lat": ("lat", "latitude"),
    "lon": ("lon", "lng", "long", "longitude"),
    "sog": ("sog", "speedoverground", "speed", "groundspeed"),
    "cog": ("cog", "courseoverground", "course"),
    "hdg": ("hdg", "heading", "trueheading", "headingtrue", "gyro"),
    "rot": ("rot", "rateofturn", "yawrate", "turnrate"),
    "stw": ("stw", "speedthroughwater", "waterspeed", "logspeed"),
    "rudder": ("rudder", "rudderangle", "delta"),
    "rpm": ("rpm", "propellerspeed", "shaftspeed", "enginespeed", "propellerrpm"),
    "awa": ("awa", "apparentwindangle", "windangleapparent"),
    "aws": ("aws", "apparentwindspeed", "windspeedapparent"),
}
MMSI_ALIASES = ("mmsi",)
# static columns of AIS CSV exports (DMA, MarineCadastre): vessel particulars
STATIC_ALIASES = {
    "name": ("name", "vesselname", "shipname"),
    "ship_type": ("shiptype", "vesseltype"),
    "length": ("length", "loa"),
    "beam": ("width", "beam"),
    "draught": ("draught", "draft"),
}
# unit words a header may carry -> the reader's unit names (pine.voyage.readers.table._UNITS)
UNIT_WORDS = {
    "kn": "kn",
    "kt": "kn",
    "kts": "kn",
    "knots": "kn",
    "knot": "kn",
    "ms": "m/s",
    "mps": "m/s",
    "m/s": "m/s",
    "kmh": "km/h",
    "km/h": "km/h",
    "kph": "km/h",
    "deg": "deg",
    "degrees": "deg",
    "rad": "rad",
    "degmin": "deg/min",
    "deg/min": "deg/min",
    "degpermin": "deg/min",
    "degs": "deg/s",
    "deg/s": "deg/s",
    "degpers": "deg/s",
    "rads": "rad/s",
    "rad/s": "rad/s",
    "rpm": "rev/min",
    "rps": "rev/s",
}
_UNIT_TAIL = re.compile(
    r"^(?P<name>.*?)[\s_]*(?:[\[(](?P<bracket>[^\])]+)[\])]|_(?P<suffix>[a-z/]+))\s*$", re.I
)


# the nmea2000 package's format names -> what people call them (notes and messages)
N2K_FORMAT_NAMES = {
    "basic_string": "NMEA 2000, canboat plain text",
    "n2k_ascii": "NMEA 2000, Actisense N2K ASCII",
    "n2k_ascii_raw": "NMEA 2000, Actisense N2K ASCII (raw frames)",
    "can_frame_ascii": "NMEA 2000, Yacht Devices RAW (YDRAW)",
    "can_frame_ascii_raw": "NMEA 2000, Yacht Devices RAW (YDRAW, raw frames)",
    "can_frame_ascii_raw_out": "NMEA 2000, Yacht Devices RAW (YDRAW, sent frames)",
    "pcdin": "NMEA 2000 in $PCDIN sentences",
    "mxpgn": "NMEA 2000 in $MXPGN sentences",
    "pdgy": "NMEA 2000, Digital Yacht PDGY",
    "candump1": "NMEA 2000, Linux candump",
    "candump2": "NMEA 2000, Linux candump",
    "candump3": "NMEA 2000, Linux candump (log file)",
}


def n2k_format_name(fmt: str) -> str:
    """The name people know an NMEA 2000 text format by (:data:`N2K_FORMAT_NAMES`; the package's name else)."""
    return N2K_FORMAT_NAMES.get(fmt, f"NMEA 2000, {fmt.replace('_', ' ')}")


def _norm(text: str) -> str:
    return re.sub(r"[^a-z0-9]", "", str(text).lower())


@dataclass
class HeaderMap:
    """What :func:`header_map` found: ``columns`` {log column: file column}, ``units`` {log column: unit},
    ``mmsi`` (the MMSI column or None), ``static`` {name|ship_type|length|beam|draught: file column}."""

    columns: dict[str, str] = field(default_factory=dict)
    units: dict[str, str] = field(default_factory=dict)
    mmsi: str | None = None
    static: dict[str, str] = field(default_factory=dict)

    @property
    def complete(self) -> bool:
        return all(c in self.columns for c in LOG_REQUIRED)


def header_map(names) -> HeaderMap:
    """Recognise the voyage-log columns of a table header (module docstring)."""
    out = HeaderMap()
    for raw in names:
        name, unit = str(raw), None
        m = _UNIT_TAIL.match(name)
        if m:
            word = (m.group("bracket") or m.group("suffix") or "").strip().lower().replace(" ", "")
            if word in UNIT_WORDS:
                name, unit = m.group("name"), UNIT_WORDS[word]
        key = _norm(name)
        for col, aliases in HEADER_ALIASES.items():
            if key in aliases and col not in out.columns:
                out.columns[col] = str(raw)
                if unit is not None:
                    out.units[col] = unit
                break
        else:
            if key in MMSI_ALIASES and out.mmsi is None:
                out.mmsi = str(raw)
            for what, aliases in STATIC_ALIASES.items():
                if key in aliases and what not in out.static:
                    out.static[what] = str(raw)
    return out


@dataclass(frozen=True)
class Detection:
    """The reader chosen for a file and why (``reason``, for the notes); ``n2k_format`` for the n2k reader."""

    reader: str
    reason: str
    n2k_format: str | None = None
    ais_lines: int = 0


def _lines(path: Path) -> list[str]:
    with open(path, encoding="ascii", errors="replace") as fh:
        out = []
        for line in fh:
            if line.strip():
                out.append(line.strip())
            if len(out) >= SNIFF_LINES:
                break
    return out


def n2k_format(line: str) -> str | None:
    """The NMEA 2000 text format of one line as the ``nmea2000`` package names it, or None."""
    from nmea2000.input_formats import detect_format

    try:
        return detect_format(line).value
    except ValueError:
        return None


def detect_reader(path: str | Path, mmsi: int | None = None) -> Detection:
    """The reader for ``path`` (module docstring); :class:`pine.voyage.readers.VoyageInputError` when none fits."""
    path = Path(path)
    source = str(path)
    if not path.exists():
        raise VoyageInputError(source, "no such file")
    if path.stat().st_size == 0:
        raise VoyageInputError(source, "the file is empty")
    with open(path, "rb") as fh:
        head = fh.read(4096)
    if head.startswith(b"PAR1"):
        return Detection("table", "Parquet file: columns by the header map")
    if b"\x00" in head:
        raise VoyageInputError(
            source,
            "no known format: a binary file (readable: NMEA 0183, AIS, NMEA 2000 text formats, CSV or Parquet)",
        )
    lines = [ln for ln in _lines(path) if not ln.startswith("#")]
    if not lines:
        raise VoyageInputError(source, "the file holds only comments or blank lines")
    kinds = {"n2k": 0, "nmea": 0, "own": 0, "ais": 0}
    n2k_formats: dict[str, int] = {}
    for line in lines:
        fmt = n2k_format(line)
        if fmt is not None and fmt not in ("pdgy_debug",):
            kinds["n2k"] += 1
            n2k_formats[fmt] = n2k_formats.get(fmt, 0) + 1
            continue
        try:
            sentence = split_line(line, require_checksum=False).sentence
        except BadSentence:
            continue
        if sentence.startswith("!") and re.match(r"^!\w{2}VD[MO],", sentence):
            kinds["ais"] += 1
        elif re.match(r"^\$\w{5},", sentence):
            kinds["nmea"] += 1
            if sentence[3:6] in ("RMC", "GGA", "GLL"):
                kinds["own"] += 1
    total = len(lines)
    if kinds["n2k"] > total / 2:
        fmt = max(n2k_formats, key=n2k_formats.get)
        return Detection(
            "n2k", f"{n2k_format_name(fmt)} ({kinds['n2k']} of the first {total} lines)", n2k_format=fmt
        )
    if kinds["nmea"] + kinds["ais"] > total / 2:
        if kinds["ais"] and (mmsi is not None or not kinds["own"]):
            why = f"data.mmsi={mmsi}" if mmsi is not None else "no own-ship position sentence"
            return Detection("ais_nmea", f"AIS NMEA ({why})", ais_lines=kinds["ais"])
        return Detection(
            "nmea",
            f"NMEA 0183 ({kinds['nmea']} sentences, {kinds['ais']} AIS lines in the first {total} lines)",
            ais_lines=kinds["ais"],
        )
    first = lines[0]
    if "," in first or ";" in first or "\t" in first:
        import pandas as pd

        try:
            header = pd.read_csv(path, nrows=0, sep=None, engine="python").columns
        except Exception:
            header = []
        if {"# Timestamp", "MMSI", "Latitude", "Longitude"} <= set(header):
            return Detection("dma_ais", "DMA AIS CSV (# Timestamp, MMSI, Latitude, ...)")
        hm = header_map(header)
        if hm.complete:
            return Detection("table", f"CSV with a header the header map covers ({sorted(hm.columns)})")

        missing = [c for c in LOG_REQUIRED if c not in hm.columns]
        raise VoyageInputError(
            source,
            f"no known format: a table whose header names no column for {missing} (header {list(header)[:12]}); "
            "name them (time, lat, lon, sog, cog, hdg) or write a data config with data.columns",
        )
    raise VoyageInputError(
        source,
        "no known format: neither NMEA 0183 / AIS sentences, NMEA 2000 text (canboat, YDRAW, Actisense), "
        f"DMA AIS CSV, a CSV with a recognised header, nor Parquet (first line {first[:60]!r})",
    )
