"""The NMEA 0183 parser's vocabulary: the fix, the reading, the two ways a line fails, the count names."""

from __future__ import annotations

from dataclasses import asdict, dataclass

# Reasons a line is unusable (keys of NmeaAssembler.counts; ``bad_<reason>`` in reports).
BAD_REASONS = ("checksum", "no_checksum", "parse", "missing", "sentinel", "invalid", "no_time", "stamp")
IGNORED = "ignored"  # valid lines this parser has no use for (AIS, PSXN, GSV, ...): counted, not bad
# Complete fixes that are not emitted, and repairs made to emitted ones (keys of NmeaAssembler.counts).
FIX_DROPS = ("stale", "repeated_time")
REPAIRS = ("cog_from_heading", "clock_back")
TIME_SOURCES = ("auto", "logger", "sentence")
REQUIRED = ("pos", "vel", "hdg")  # a fix needs each of these refreshed since the previous fix
OPTIONAL = (
    "rot",
    "stw",
    "rudder",
    "rpm",
    "awa",
    "aws",
)  # averaged since the last fix / within max_age_s, else None
LATEST_ONLY = ("awa", "aws")  # not averaged: a mean of wind angles across +-180 deg would point ahead
CLOCK = "clock"  # the source-selection name of the date and time-of-day readings
STILL_KN = 0.05  # below this SOG, COG is undefined


@dataclass(frozen=True)
class Fix:
    """One navigation fix in voyage-log units: time [s POSIX UTC], lat/lon [deg], sog [kn], cog/hdg [deg true],
    rot [deg/min, + to starboard]; optional stw [kn], rudder [deg, + to starboard], rpm [rev/min], apparent wind
    awa [deg off the bow, + from starboard, -180..180] and aws [kn] (None when the quantity did not arrive within
    max_age_s)."""

    time: float
    lat: float
    lon: float
    sog: float
    cog: float
    hdg: float
    rot: float | None = None
    stw: float | None = None
    rudder: float | None = None
    rpm: float | None = None
    awa: float | None = None
    aws: float | None = None

    def as_dict(self) -> dict:
        """The fields, without the optional stw / rudder / rpm that did not arrive (rot is always there)."""
        return {k: v for k, v in asdict(self).items() if v is not None or k not in OPTIONAL[1:]}


@dataclass(frozen=True)
class Reading:
    """One quantity from one sentence: ``quantity`` (pos, vel, hdg, rot, stw, rudder, rpm, date, tod), its
    ``value`` (pos: (lat, lon) [deg]; vel: (sog [kn], cog [deg] or None at rest); hdg [deg]; rot [deg/min];
    stw [kn]; rudder [deg]; rpm [rev/min]; date; tod [s of the UTC day]), the ``talker`` id (``GP``, ``HE``,
    ``IN``...; an NMEA 2000 source address) and the ``sentence`` type (or PGN) it came from."""

    quantity: str
    value: object
    talker: str
    sentence: str


class BadSentence(ValueError):
    """A line that cannot be used; ``reason`` is one of :data:`BAD_REASONS`."""

    def __init__(self, reason: str, detail: str):
        super().__init__(f"{reason}: {detail}")
        self.reason = reason


class Ignored(Exception):
    """A valid sentence without use here; ``kind`` names it in the counts (``psxn``, ``vdm``, ...)."""

    def __init__(self, kind: str):
        super().__init__(kind)
        self.kind = kind


MAGNETIC = "hdg_mag"  # a magnetic heading (+ deviation) without variation: true once the assembler adds one
VARIATION = "variation"  # the magnetic variation an RMC carries [deg, E positive]
DECLINATION_MODES = (
    "auto",
)  # or a number [deg, E positive]; None: a magnetic heading without variation is ignored


def source_of(reading: Reading) -> str:
    """The source-selection name of a reading's quantity (``clock`` for date and time of day; ``hdg`` for a
    magnetic heading, which becomes one)."""
    if reading.quantity == MAGNETIC:
        return "hdg"
    return CLOCK if reading.quantity in ("date", "tod") else reading.quantity
