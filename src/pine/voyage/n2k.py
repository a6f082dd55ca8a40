"""NMEA 2000 logs: PGNs decoded by the maintained ``nmea2000`` package (canboat's PGN database), assembled into
fixes by the one assembler of NMEA 0183 (:class:`pine.voyage.nmea.NmeaAssembler`).

Formats: every text format the ``nmea2000`` package detects (:func:`nmea2000.input_formats.detect_format`):
canboat plain / fast (``2026-08-03T05:05:27.983Z,2,129026,52,255,8,...``, which Actisense's and canboat's
tools write), YDRAW / CAN frame ASCII (``05:05:27.983 R 09F80234 ...``), Actisense N2K ASCII, candump, PCDIN,
MXPGN, PDGY. No PGN is decoded here: the package turns each record into named fields with units (rad, rad/s,
m/s, deg, rpm), and :data:`PGN_READINGS` maps the fields to the assembler's readings:

======  ========================  =========================================================================
PGN     name                      readings
======  ========================  =========================================================================
129025  Position, Rapid Update    ``pos`` (lat, lon)
129029  GNSS Position Data        ``date``, ``tod``, ``pos``
129026  COG & SOG, Rapid Update   ``vel`` (COG reference True only; magnetic COG is ignored)
127250  Vessel Heading            ``hdg`` (true; magnetic + deviation + variation, zeros included; magnetic
                                  without variation: ``hdg_mag``, made true by data.declination)
127257  Attitude                  ``hdg`` from the yaw (talker ``<source>/yaw``: a satellite compass sends its
                                  true heading there, e.g. the Furuno SCX-20)
127251  Rate of Turn              ``rot`` [deg/min]
128259  Speed                     ``stw`` [kn] (speed water referenced)
127245  Rudder                    ``rudder`` [deg] (position; NMEA 2000 counts starboard positive)
127488  Engine Parameters, Rapid  ``rpm`` [rev/min] (talker ``<source>/<instance>``: one engine is chosen)
126992  System Time               ``date``, ``tod``
130306  Wind Data                 ``awa`` [deg], ``aws`` [kn] (apparent wind only; true wind is not read)
129038  AIS Class A Position      with ``data.mmsi``: the target's fixes (:func:`ais_row`; else noted only)
129039  AIS Class B Position      the same, class B
129794  AIS Class A Static        the target's static data (name, type, length, beam, draught)
129809  AIS Class B Static A/B    the same, class B (part A: name; 129810 part B: type, length, beam)
======  ========================  =========================================================================

The talker of a reading is its NMEA 2000 source address, so the assembler's source selection chooses one
device per quantity (the batch reader surveys the file first: the device with the most readings).

**Clock.** A format whose lines carry an absolute time (canboat plain / fast, candump with unix times) dates
each record by it (the line clock). YDRAW carries only the time of day: the date comes from the stream
(126992 System Time or 129029 GNSS date), so records before the first date have no time (``no_time``). A
format without line times takes the clock from those PGNs alone (the assembler's sentence clock).

**High-rate data.** Positions arrive at 4-7 Hz, heading and rate of turn at 10-20 Hz: a fix is emitted when
position, velocity and heading have each been refreshed, dated by its position; the rate of turn (and STW,
rudder, rpm) of a fix is the mean of the readings since the previous fix (the assembler's boxcar), and
``voyage.dt=auto`` then resamples at the median fix interval.
"""

from __future__ import annotations

import logging
import math
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from datetime import datetime, timezone
from pathlib import Path

from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.decode import apparent_wind
from pine.voyage.nmea.records import MAGNETIC, BadSentence, Ignored, Reading
from pine.voyage.nmea.survey import survey
from pine.voyage.vessel import VesselInfo, positive_or_none, ship_type_code

log = logging.getLogger("pine.voyage")

RAD_TO_DEG = 180.0 / math.pi
MPS_TO_KN = 3600.0 / 1852.0
# formats whose line time stamp is absolute (date and time); YDRAW's is a time of day
ABSOLUTE_TIME_FORMATS = ("basic_string", "candump3")
TIME_OF_DAY_FORMATS = ("can_frame_ascii",)


def _fields(msg) -> dict:
    return {f.id: f.value for f in msg.fields}


def _need(f: dict, key: str, pgn: int) -> float:
    value = f.get(key)
    if value is None:
        raise BadSentence("missing", f"PGN {pgn}: no {key}")
    value = float(value)
    if not math.isfinite(value):
        raise BadSentence("sentinel", f"PGN {pgn}: {key} {value}")
    return value


def _position(f: dict, pgn: int):
    lat, lon = _need(f, "latitude", pgn), _need(f, "longitude", pgn)
    if abs(lat) > 90.0 or abs(lon) > 180.0:
        raise BadSentence("sentinel", f"PGN {pgn}: position {lat}, {lon}")
    return [("pos", (lat, lon))]


def _clock(f: dict, pgn: int):
    out = []
    if f.get("date") is not None:
        out.append(("date", f["date"]))
    t = f.get("time")
    if t is not None:
        out.append(("tod", round(t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6, 4)))
    return out


def _p129029(f, pgn):
    return _clock(f, pgn) + _position(f, pgn)


def _p129026(f, pgn):
    if str(f.get("cogReference")) != "True":
        raise Ignored("cog_magnetic")
    sog = _need(f, "sog", pgn) * MPS_TO_KN
    cog = f.get("cog")
    if cog is None and sog < 0.05:
        return [("vel", (sog, None))]
    return [("vel", (sog, (_need(f, "cog", pgn) * RAD_TO_DEG) % 360.0))]


def _p127250(f, pgn):
    heading = _need(f, "heading", pgn) * RAD_TO_DEG
    if str(f.get("reference")) == "True":
        return [("hdg", heading % 360.0)]
    variation = f.get("variation")
    deviation = f.get("deviation")
    compass = heading + (float(deviation) if deviation is not None else 0.0) * RAD_TO_DEG
    if variation is None:  # magnetic without variation: the assembler adds one (its declination)
        return [(MAGNETIC, compass % 360.0)]
    return [("hdg", (compass + float(variation) * RAD_TO_DEG) % 360.0)]


def _p127257(f, pgn):
    return [("hdg", (_need(f, "yaw", pgn) * RAD_TO_DEG) % 360.0, "yaw")]


def _p127251(f, pgn):
    return [("rot", _need(f, "rate", pgn) * RAD_TO_DEG * 60.0)]


def _p128259(f, pgn):
    return [("stw", _need(f, "speedWaterReferenced", pgn) * MPS_TO_KN)]


def _instance(f: dict) -> str | None:
    """The instance of a rudder or engine (the talker suffix), None when the device sends none."""
    value = f.get("instance")
    return str(value) if value is not None else None


def _p127245(f, pgn):
    return [("rudder", _need(f, "position", pgn) * RAD_TO_DEG, _instance(f))]


def _p130306(f, pgn):
    if str(f.get("reference")) != "Apparent":
        raise Ignored("wind_not_apparent")  # true / ground-referenced wind needs a model: not read
    return apparent_wind(_need(f, "windAngle", pgn) * RAD_TO_DEG, _need(f, "windSpeed", pgn) * MPS_TO_KN)


def _p127488(f, pgn):
    return [("rpm", _need(f, "speed", pgn), _instance(f))]


# PGN -> fields -> [(quantity, value[, talker suffix])]
PGN_READINGS: dict[int, Callable] = {
    129025: _position,
    129029: _p129029,
    129026: _p129026,
    127250: _p127250,
    127257: _p127257,
    127251: _p127251,
    128259: _p128259,
    127245: _p127245,
    127488: _p127488,
    130306: _p130306,
    126992: _clock,
}


def readings_of(msg) -> list[Reading]:
    """The assembler readings of one decoded ``nmea2000`` message; :class:`BadSentence` or :class:`Ignored`."""
    decoder = PGN_READINGS.get(msg.PGN)
    if decoder is None:
        raise Ignored(f"pgn{msg.PGN}")
    out = []
    for item in decoder(_fields(msg), msg.PGN):
        quantity, value = item[0], item[1]
        talker = str(msg.source) + (f"/{item[2]}" if len(item) > 2 and item[2] is not None else "")
        out.append(Reading(quantity, value, talker, str(msg.PGN)))
    return out


# AIS over NMEA 2000: position reports (class A, class B) and static data (class A; class B parts A and B)
AIS_POSITION_PGNS = (129038, 129039)
AIS_STATIC_PGNS = (129794, 129809, 129810)


def _finite(value, scale: float = 1.0) -> float:
    try:
        v = float(value) * scale
    except (TypeError, ValueError):
        return math.nan
    return v if math.isfinite(v) else math.nan


def ais_row(t: float, f: dict) -> tuple:
    """(time [s POSIX], lat, lon [deg], sog [kn], cog, hdg [deg], rot [deg/min]) of an AIS position report
    (PGN 129038/129039), dated by the stream clock at its record; a field not available is NaN."""
    return (
        t,
        _finite(f.get("latitude")),
        _finite(f.get("longitude")),
        _finite(f.get("sog"), MPS_TO_KN),
        _finite(f.get("cog"), RAD_TO_DEG),
        _finite(f.get("heading"), RAD_TO_DEG),
        _finite(f.get("rateOfTurn"), RAD_TO_DEG * 60.0),
    )


def _ship_type(value) -> int | None:
    if value is None or isinstance(value, int):
        return value or None
    text = str(value).strip()
    return ship_type_code(text) or (ship_type_code(text.split()[0]) if text else None)


def ais_static(pgn: int, f: dict) -> VesselInfo:
    """The static data of an AIS static PGN (129794 class A, 129809/129810 class B parts A/B)."""
    name = str(f.get("name") or "").strip(" @") or None
    return VesselInfo(
        mmsi=int(f["userId"]) if f.get("userId") is not None else None,
        name=name,
        ship_type=_ship_type(f.get("typeOfShip")),
        length=positive_or_none(f.get("length")),
        beam=positive_or_none(f.get("beam")),
        draught=positive_or_none(f.get("draft")),
        source=f"NMEA 2000 PGN {pgn}",
    )


def _utc_seconds(ts: datetime) -> float:
    return (ts if ts.tzinfo else ts.replace(tzinfo=timezone.utc)).timestamp()


class N2kRecords:
    """Decode the lines of an NMEA 2000 text log: ``records()`` yields (line time [s POSIX] or None, readings)
    and counts what it could not use (``counts``: bad_parse, bad_missing, ..., ``ignored`` per PGN)."""

    def __init__(self, fmt: str, clock: Callable[[], float | None] | None = None):
        from nmea2000.decoder import NMEA2000Decoder
        from nmea2000.input_formats import N2KFormat

        self.fmt = fmt
        # with a clock (the assembler's), the AIS PGNs are decoded too: (time, PGN, fields) into ``ais``
        self.clock = clock
        self.ais: list[tuple[float | None, int, dict]] = []
        pgns = [*PGN_READINGS, *(AIS_POSITION_PGNS + AIS_STATIC_PGNS if clock else ())]
        self.decoder = NMEA2000Decoder(N2KFormat(fmt), include_pgns=sorted(pgns))
        self.counts: Counter = Counter()
        self.ignored: Counter = Counter()
        self._day: float | None = None  # YDRAW: 00:00 UTC of the stream's date
        self._last_tod: float | None = None

    def records(self, lines: Iterable[str]) -> Iterator[tuple[float | None, list[Reading]]]:
        for line in lines:
            line = line.strip()
            if not line or line.startswith("#"):
                continue
            self.counts["lines"] += 1
            try:
                msg = self.decoder.decode(line)
            except Exception:  # the package raises ValueError and friends on a line it cannot parse
                self.counts["parse"] += 1
                continue
            if msg is None:  # a PGN not asked for, or a fast-packet frame waiting for the rest
                self.counts["ignored"] += 1
                self.ignored["other_pgn_or_fragment"] += 1
                continue
            if msg.PGN in AIS_POSITION_PGNS + AIS_STATIC_PGNS:
                t = self._line_time(msg, [])
                self.ais.append((t if t is not None else self.clock(), msg.PGN, _fields(msg)))
                self.counts["ignored"] += 1  # not an own-ship reading
                self.ignored[f"ais_pgn{msg.PGN}"] += 1
                continue
            try:
                readings = readings_of(msg)
            except BadSentence as exc:
                self.counts[exc.reason] += 1
                continue
            except Ignored as exc:
                self.counts["ignored"] += 1
                self.ignored[exc.kind] += 1
                continue
            yield self._line_time(msg, readings), readings

    def _line_time(self, msg, readings: list[Reading]) -> float | None:
        if self.fmt in ABSOLUTE_TIME_FORMATS:
            return _utc_seconds(msg.timestamp)
        if self.fmt in TIME_OF_DAY_FORMATS:
            for r in readings:
                if r.quantity == "date":
                    self._day = datetime(
                        r.value.year, r.value.month, r.value.day, tzinfo=timezone.utc
                    ).timestamp()
            ts = msg.timestamp
            tod = ts.hour * 3600.0 + ts.minute * 60.0 + ts.second + ts.microsecond * 1e-6
            if self._day is not None and self._last_tod is not None and tod < self._last_tod - 43200.0:
                self._day += 86400.0  # midnight
            self._last_tod = tod
            return None if self._day is None else self._day + tod
        return None  # no line time: the 126992 / 129029 clock readings date the records


def assemble(path: Path, fmt: str, **options) -> tuple[list, NmeaAssembler, N2kRecords, dict]:
    """(fixes, assembler, decoder counts, sources) of an NMEA 2000 text log: a survey pass chooses the device with
    the most readings per quantity, the second pass assembles with that choice (``options``: the assembler's)."""
    lines = path.read_text(errors="replace").splitlines()
    sources = survey(r for _, readings in N2kRecords(fmt).records(lines) for r in readings)
    sources.update(options.pop("sources", None) or {})
    asm = NmeaAssembler(sources=sources, **options)
    rec = N2kRecords(fmt, clock=asm.now)  # AIS records (rec.ais) dated by the stream clock
    fixes = []
    for t, readings in rec.records(lines):
        if t is None and rec.fmt in TIME_OF_DAY_FORMATS:
            rec.counts["no_time"] += 1
            continue
        fix = asm.feed_readings(readings, t)
        if fix is not None:
            fixes.append(fix)
    return fixes, asm, rec, sources
