"""NMEA 0183: the one parser and the one assembler of PINE, for batch, stream and replay.

``pine voyage`` (:func:`pine.voyage.readers.read_nmea`), ``pine estimate`` (:mod:`pine.deploy.streaming`,
:mod:`pine.deploy.sources`) and the replay tool (:mod:`pine.deploy.replay`) all read NMEA through
:class:`NmeaAssembler`: one line in, zero or one :class:`Fix` out. The batch reader feeds every line of a file
and collects the fixes, so a model trained by ``pine voyage`` sees, fix for fix, the inputs ``pine estimate``
streams to it.

Layers (each usable alone):

1. :func:`split_line`: a log line -> its logger time stamp (an ISO 8601 time before the sentence, e.g.
   ``2014-08-01T00:00:00.285Z $INZDA,...``), its NMEA 4 tag-block time (``\\s:...,c:<unix time>*hh\\``, read with
   pyais' ``TagBlock``; milliseconds are recognised) and the sentence (``$...`` or ``!...``).
2. :func:`parse_sentence` (pynmea2, checksum verified) and :func:`decode`: a sentence -> :class:`Reading` s,
   each one quantity with the talker id that sent it. Sentences and quantities:

   - position ``pos`` (lat, lon): RMC (status A), GGA (fix quality > 0), GLL (status A);
   - velocity over ground ``vel`` (SOG [kn], COG [deg]): RMC, VTG (mode not N);
   - true heading ``hdg`` [deg]: HDT, THS (mode not V), HDG (magnetic, see below);
   - rate of turn ``rot`` [deg/min, + to starboard]: ROT (status A, or none given);
   - optional, carried into the voyage log when present: speed through water ``stw`` [kn]: VHW; rudder angle
     ``rudder`` [deg, + turns the bow to starboard]: RSA (starboard sensor, status A); propeller / shaft speed
     ``rpm`` [rev/min, - astern]: RPM (status A; the talker of an RPM reading is ``<talker>/<S|E><number>``, so
     one shaft is chosen like one sensor);
   - clock: ``date`` from RMC, ZDA; ``tod`` (UTC time of day) from RMC, GGA, GLL, ZDA.

3. :class:`NmeaAssembler`: keeps the latest reading of each quantity and emits a fix as soon as position,
   velocity and heading have each been refreshed since the previous fix (a Seapath burst ``ZDA GGA VTG RMC
   HDT`` gives its fix on the HDT line, without waiting for the next second).

**Clock** (``time_source``, the same in batch and stream). ``auto`` (default): the logger time stamp when the
lines carry one, else the NMEA 4 tag-block time, else the UTC carried in the sentences (the latest RMC/ZDA
date + the latest RMC/GGA/GLL/ZDA time of day; a time of day that steps back by more than 12 h without a new
date is the next day). A line clock, once seen, holds for the following lines until the next one of its kind
(so a tag block on the first sentence of a group dates the whole group); once any line has carried a logger
stamp, tag blocks no longer set the clock. ``logger``: the line clock only (logger stamp, else tag block), never the sentences.
``sentence``: the sentences' UTC only (the date from the line clock when no RMC/ZDA date came). A fix is
dated by the clock at the line that delivered its position; one fix per clock time (a complete fix at the
same time as the previous one is dropped and counted, ``repeated_time``).

**HDG** (magnetic heading, deviation, variation): true heading = heading + deviation + variation, E positive,
W negative; a zero deviation or variation is a value like any other (pynmea2 returns ``Decimal('0.0')``,
which is falsy: presence is tested with ``is not None`` everywhere in this module); an empty deviation counts
as 0; without a variation the true heading is unknown and the sentence is ignored (``hdg_without_variation``).

**Ages.** A fix is emitted only when its velocity and heading are within ``max_age_s`` of its position time
(else ``stale``); the optional rate of turn is attached only within ``max_age_s``, else ``rot`` is None. A
fix at SOG < 0.05 kn without COG (a ship at rest) gets COG = heading (v = 0), counted ``cog_from_heading``.

**Counting.** No line is fatal. Each unusable line is counted under one reason of :data:`BAD_REASONS`
(``checksum``, ``no_checksum``, ``parse``, ``missing`` field, ``sentinel`` value such as SOG 102.3 or HDG 511,
``invalid`` status, ``no_time``, ``stamp``: a logger time stamp or tag-block time that cannot be read, or, in
a log whose lines carry logger stamps, a line whose prefix is not one: its time is unknown); valid sentences
without use here (AIS ``!AIVDM``, proprietary ``$PSXN``, GSV, ...) are counted as ``ignored`` per sentence type
in :attr:`NmeaAssembler.ignored`. A sentence is used whole or not at all. Every line read is exactly one of
``blank``, ``used``, ``ignored`` or bad (:meth:`NmeaAssembler.report`: the counts add up to ``lines``).

**Sources** (:meth:`NmeaAssembler.accept`). When several talkers report one quantity (a GPRMC and an IIRMC
repeater, two gyros, several NMEA 2000 sources), one of them is used and the readings of the others are
counted, not mixed (:meth:`NmeaAssembler.source_report`). ``sources`` names the talker per quantity (``pos``,
``vel``, ``hdg``, ``rot``, ``stw``, ``rudder``, ``rpm``, and ``clock`` for the date and time of day); a
quantity it does not name takes the first talker that reports it. The clock's talker is the first one whose
sentence carries the date (RMC with a date, ZDA), so an RMC repeater without a date never moves the clock. A
chosen talker silent for more than ``source_timeout_s`` of stream time hands over to the next one that reports
(counted ``source_switch``). The batch reader surveys the file first (:func:`survey`) and names the talker
with the most readings of each quantity; ``pine estimate`` streams with the first-come rule.

**Optional quantities** (ROT, STW, rudder, rpm) arriving faster than the fixes are averaged since the previous
fix (a boxcar that brings a 10-20 Hz gyro ROT to a 4-5 Hz fix rate without aliasing); a single reading is
attached when it is within ``max_age_s``, else the field is None.

**NMEA 2000** and other decoded streams enter through :meth:`NmeaAssembler.feed_readings` (readings of one
record plus its time stamp, which acts as the line clock), so fixes, ages, sources and counts follow the rules
of this module (:mod:`pine.voyage.n2k`). AIS lines reach :meth:`NmeaAssembler.feed` intact, set the line
clock of tag blocks and are counted there; :func:`pine.voyage.readers.read_ais_nmea` dates them with
:meth:`NmeaAssembler.now`, the clock of the same stream (RMC/ZDA or tag blocks).

**Writing.** :func:`log_to_nmea` turns a voyage log into RMC, ROT and HDT sentences (rendered by pynmea2)
that this parser reads back to the same fixes (the replay tool, tests, benchmarks); :func:`log_to_multiplexed`
writes the stream a VDR or chart plotter records: no line time stamps, the clock only in the RMC sentences, two
talkers (GPRMC and a delayed IIRMC repeater without a date, IIHDG, IIVHW, IIRSA, IIRPM) and the ``!AIVDM``
reports of another vessel (encoded by pyais) interleaved.
"""

from __future__ import annotations

import math
import re
from collections import Counter
from collections.abc import Callable, Iterable, Iterator
from dataclasses import asdict, dataclass
from datetime import date, datetime, timezone
from decimal import Decimal

import pynmea2
from pyais.messages import TagBlock

# Reasons a line is unusable (keys of NmeaAssembler.counts; ``bad_<reason>`` in reports).
BAD_REASONS = ("checksum", "no_checksum", "parse", "missing", "sentinel", "invalid", "no_time", "stamp")
IGNORED = "ignored"  # valid lines this parser has no use for (AIS, PSXN, GSV, ...): counted, not bad
# Complete fixes that are not emitted, and repairs made to emitted ones (keys of NmeaAssembler.counts).
FIX_DROPS = ("stale", "repeated_time")
REPAIRS = ("cog_from_heading", "clock_back")
TIME_SOURCES = ("auto", "logger", "sentence")
REQUIRED = ("pos", "vel", "hdg")  # a fix needs each of these refreshed since the previous fix
OPTIONAL = ("rot", "stw", "rudder", "rpm")  # averaged since the last fix / within max_age_s of it, else None
CLOCK = "clock"  # the source-selection name of the date and time-of-day readings
STILL_KN = 0.05  # below this SOG, COG is undefined


@dataclass(frozen=True)
class Fix:
    """One navigation fix in voyage-log units: time [s POSIX UTC], lat/lon [deg], sog [kn], cog/hdg [deg true],
    rot [deg/min, + to starboard]; optional stw [kn], rudder [deg, + to starboard], rpm [rev/min] (None when the
    quantity did not arrive within max_age_s)."""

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


class THS(pynmea2.TalkerSentence):
    """True heading and status (IEC 61162-1), which pynmea2 1.19 does not define; registered with its parser."""

    fields = (("Heading", "heading", Decimal), ("Mode indicator", "mode"))


def checksum(body: str) -> str:
    """NMEA checksum (2 upper-case hex digits) of the characters between ``$``/``!`` and ``*``."""
    return f"{pynmea2.NMEASentence.checksum(body):02X}"


def with_checksum(body: str, start: str = "$") -> str:
    """``$<body>*hh`` for a sentence body without ``$`` and checksum (test streams, simulators)."""
    return f"{start}{body}*{checksum(body)}"


# -- 1. lines -------------------------------------------------------------------------------------------------
_LOGGER_TIME = re.compile(
    r"^\s*(\d{4}-\d{2}-\d{2}[T ]\d{2}:\d{2}:\d{2}(?:\.\d+)?(?:Z|[+-]\d{2}:?\d{2})?)(?:[\s,;]+|(?=[\\$!]))"
)
_ENCAPSULATED = re.compile(r"^!\w{5},")  # AIS and other encapsulation sentences (!AIVDM, !AIVDO, !BSVDM)


@dataclass(frozen=True)
class LogLine:
    """A log line taken apart: ``logger_time`` and ``tag_time`` [s POSIX UTC] or None, the ``sentence``, and
    the ``prefix`` text before the sentence that is neither a readable time stamp nor a tag block."""

    logger_time: float | None
    tag_time: float | None
    sentence: str
    prefix: str = ""


def _iso_seconds(text: str) -> float:
    stamp = datetime.fromisoformat(text.replace("Z", "+00:00"))
    if stamp.tzinfo is None:
        stamp = stamp.replace(tzinfo=timezone.utc)
    return stamp.timestamp()


def _tag_time(block: str, require_checksum: bool) -> float | None:
    tb = TagBlock(block.encode("ascii", errors="replace"))
    tb.init()
    if not tb.is_valid:
        if "*" not in block:
            if require_checksum:
                raise BadSentence("no_checksum", f"tag block \\{block}\\ has no checksum")
            return None  # pyais reads no field of a tag block without checksum
        if require_checksum:
            raise BadSentence("checksum", f"tag block \\{block}\\: checksum does not match")
    c = tb.receiver_timestamp
    if c is None:
        return None
    try:
        value = float(c)
    except ValueError:
        raise BadSentence("stamp", f"tag block c:{c!r} is not a unix time") from None
    if not math.isfinite(value):
        raise BadSentence("stamp", f"tag block c:{c!r} is not a unix time")
    return value / 1000.0 if value > 1e11 else value  # some loggers write milliseconds


def split_line(line: str, require_checksum: bool = True) -> LogLine:
    """Take a log line apart: [logger ISO time stamp] [NMEA 4 tag block] [any other prefix] sentence.

    Raises :class:`BadSentence` (``parse``: no ``$``/``!`` sentence; ``checksum``/``no_checksum``: a corrupt
    tag block when ``require_checksum``; ``stamp``: a logger stamp or tag-block time that is not a time).
    """
    rest = line.strip()
    logger_time = None
    m = _LOGGER_TIME.match(rest)
    if m:
        try:
            logger_time = _iso_seconds(m.group(1))
        except ValueError:
            raise BadSentence("stamp", f"logger time stamp {m.group(1)!r} is not a time") from None
        rest = rest[m.end() :].lstrip()
    tag_time = None
    if rest.startswith("\\"):
        end = rest.find("\\", 1)
        if end < 0:
            raise BadSentence("parse", "tag block without its closing backslash")
        tag_time = _tag_time(rest[1:end], require_checksum)
        rest = rest[end + 1 :].lstrip()
    prefix = ""
    if not rest.startswith(("$", "!")):
        starts = [i for i in (rest.find("$"), rest.find("!")) if i >= 0]
        if not starts:
            raise BadSentence("parse", "no NMEA sentence ($ or !) in the line")
        prefix, rest = (
            rest[: min(starts)],
            rest[min(starts) :],
        )  # an unknown logger prefix before the sentence
    return LogLine(logger_time, tag_time, rest, prefix.strip())


# -- 2. sentences -----------------------------------------------------------------------------------------------
def parse_sentence(sentence: str, require_checksum: bool = True):
    """The pynmea2 message of one ``$`` sentence, checksum verified; :class:`BadSentence` or :class:`Ignored`."""
    if require_checksum and "*" not in sentence:
        raise BadSentence("no_checksum", sentence)
    try:
        return pynmea2.parse(sentence, check=require_checksum)
    except pynmea2.ChecksumError as exc:
        raise BadSentence("checksum", str(exc)) from None
    except pynmea2.SentenceTypeError:  # checksum verified before the type lookup: valid, but not known here
        raise Ignored(sentence[3:6].lower() if len(sentence) > 6 else "unknown") from None
    except (pynmea2.ParseError, ValueError) as exc:
        raise BadSentence("parse", str(exc)) from None


@dataclass(frozen=True)
class Limits:
    """Plausibility limits: values outside them are ``sentinel`` (not available, or corrupt)."""

    max_sog_kn: float = 60.0
    max_rot_deg_min: float = 720.0


def _number(msg, name: str) -> float:
    """A numeric field of a pynmea2 message; ``missing`` when empty, ``parse``/``sentinel`` when not a number."""
    value = getattr(msg, name)
    if value is None or value == "":
        raise BadSentence("missing", f"{msg.sentence_type}: empty field {name}")
    try:
        number = float(value)  # pynmea2 gives int/float/Decimal, or the raw text when its conversion failed
    except (TypeError, ValueError):
        raise BadSentence("parse", f"{msg.sentence_type}: field {name}={value!r} is not a number") from None
    if not math.isfinite(number):
        raise BadSentence("sentinel", f"{msg.sentence_type}: field {name}={value!r}")
    return number


def _angle(msg, name: str) -> float:
    a = _number(msg, name)
    if not 0.0 <= a <= 360.0:
        raise BadSentence("sentinel", f"{msg.sentence_type}: {name} {a} deg")
    return a % 360.0


def _sog(msg, name: str, limits: Limits) -> float:
    sog = _number(msg, name)
    if not 0.0 <= sog <= limits.max_sog_kn:
        raise BadSentence("sentinel", f"{msg.sentence_type}: SOG {sog} kn")
    return sog


def _velocity(msg, sog_name: str, cog_name: str, limits: Limits) -> tuple[float, float | None]:
    sog = _sog(msg, sog_name, limits)
    if getattr(msg, cog_name) is None and sog < STILL_KN:
        return sog, None  # at rest COG is undefined; the assembler uses the heading
    return sog, _angle(msg, cog_name)


def _position(msg) -> tuple[float, float]:
    """(lat, lon) [deg] from pynmea2's ``latitude``/``longitude``, which read an empty field as 0.0: checked first."""
    for value_field, hemi_field, hemis in (("lat", "lat_dir", "NS"), ("lon", "lon_dir", "EW")):
        value, hemi = getattr(msg, value_field), getattr(msg, hemi_field)
        if not value or not hemi:
            raise BadSentence("missing", f"{msg.sentence_type}: empty {value_field}/{hemi_field}")
        if hemi.upper() not in hemis:
            raise BadSentence("parse", f"{msg.sentence_type}: hemisphere {hemi!r}")
        try:
            minutes = float(value) % 100.0
        except ValueError:
            raise BadSentence("parse", f"{msg.sentence_type}: {value_field}={value!r}") from None
        if minutes >= 60.0:
            raise BadSentence("sentinel", f"{msg.sentence_type}: {value_field}={value!r} (minutes >= 60)")
    try:
        lat, lon = float(msg.latitude), float(msg.longitude)
    except ValueError as exc:
        raise BadSentence("parse", f"{msg.sentence_type}: {exc}") from None
    if abs(lat) > 90.0 or abs(lon) > 180.0:
        raise BadSentence("sentinel", f"{msg.sentence_type}: position {lat}, {lon} out of range")
    return lat, lon


def _time_of_day(msg) -> float:
    """Seconds of the UTC day. pynmea2 truncates ``int(float('.57') * 1e6)`` to 569999 us: rounded to 0.1 ms."""
    if getattr(msg, "timestamp", None) is None:
        raise BadSentence("missing", f"{msg.sentence_type}: empty time field")
    t = msg.timestamp
    if isinstance(t, str):
        raise BadSentence("parse", f"{msg.sentence_type}: time field {t!r}")
    return round(t.hour * 3600.0 + t.minute * 60.0 + t.second + t.microsecond * 1e-6, 4)


def _status(msg, name: str, valid: tuple[str, ...], what: str) -> None:
    value = (getattr(msg, name) or "").strip().upper()
    if value not in valid:
        raise BadSentence("invalid", f"{msg.sentence_type}: {what} {value!r}")


def _signed(msg, value_name: str, dir_name: str) -> float | None:
    """An E/W-signed angle (E positive); None when the value field is empty."""
    if getattr(msg, value_name) is None:
        return None
    value = _number(msg, value_name)
    side = (getattr(msg, dir_name) or "").strip().upper()
    if side not in ("E", "W"):
        raise BadSentence("missing", f"{msg.sentence_type}: {value_name} {value} without E/W")
    if abs(value) > 180.0:
        raise BadSentence("sentinel", f"{msg.sentence_type}: {value_name} {value} deg")
    return value if side == "E" else -value


def _rmc(msg, limits):
    _status(msg, "status", ("A",), "status")
    tod, pos, vel = _time_of_day(msg), _position(msg), _velocity(msg, "spd_over_grnd", "true_course", limits)
    out = [("tod", tod), ("pos", pos), ("vel", vel)]
    if msg.datestamp is not None:
        if not isinstance(msg.datestamp, date):
            raise BadSentence("parse", f"RMC date {msg.datestamp!r}")
        out.insert(0, ("date", msg.datestamp))
    return out


def _gga(msg, limits):
    if msg.gps_qual is None or msg.gps_qual == 0:
        raise BadSentence("invalid", "GGA fix quality 0 (no fix)")
    if not isinstance(msg.gps_qual, int):
        raise BadSentence("parse", f"GGA fix quality {msg.gps_qual!r}")
    return [("tod", _time_of_day(msg)), ("pos", _position(msg))]


def _gll(msg, limits):
    if msg.status:  # NMEA 2.x; older GLL have no status field
        _status(msg, "status", ("A",), "status")
    out = [("pos", _position(msg))]
    if msg.timestamp is not None:
        out.insert(0, ("tod", _time_of_day(msg)))
    return out


def _vtg(msg, limits):
    if (msg.faa_mode or "").strip().upper() == "N":
        raise BadSentence("invalid", "VTG mode N (data not valid)")
    return [("vel", _velocity(msg, "spd_over_grnd_kts", "true_track", limits))]


def _hdt(msg, limits):
    return [("hdg", _angle(msg, "heading"))]


def _ths(msg, limits):
    if (msg.mode or "").strip().upper() == "V":
        raise BadSentence("invalid", "THS mode V (data not valid)")
    return _hdt(msg, limits)


def _hdg(msg, limits):
    """Magnetic heading + deviation + variation (E +, W -) = true heading; zeros are values (``is not None``)."""
    magnetic = _angle(msg, "heading")
    deviation = _signed(msg, "deviation", "dev_dir")
    variation = _signed(msg, "variation", "var_dir")
    if variation is None:
        raise Ignored("hdg_without_variation")  # valid, but the true heading is unknown
    return [("hdg", (magnetic + (deviation if deviation is not None else 0.0) + variation) % 360.0)]


def _rot(msg, limits):
    _status(msg, "status", ("A", ""), "status")  # older ROT sentences have no status field
    rot = _number(msg, "rate_of_turn")
    if abs(rot) > limits.max_rot_deg_min:
        raise BadSentence("sentinel", f"ROT {rot} deg/min")
    return [("rot", rot)]


def _vhw(msg, limits):
    """Speed through water [kn] (the knots field, else km/h converted); the headings of VHW are not used."""
    if getattr(msg, "water_speed_knots", None) is not None:
        stw = _number(msg, "water_speed_knots")
    else:
        stw = _number(msg, "water_speed_km") / 1.852
    if not 0.0 <= stw <= limits.max_sog_kn:
        raise BadSentence("sentinel", f"VHW: speed through water {stw} kn")
    return [("stw", stw)]


def _rsa(msg, limits):
    """Rudder angle [deg] of the starboard (or single) sensor; IEC 61162-1: negative = bow turns to port."""
    _status(msg, "rsa_starboard_status", ("A",), "starboard rudder status")
    rudder = _number(msg, "rsa_starboard")
    if abs(rudder) > 90.0:
        raise BadSentence("sentinel", f"RSA: rudder {rudder} deg")
    return [("rudder", rudder)]


def _rpm(msg, limits):
    """Shaft or engine speed [rev/min] (negative astern), status A."""
    _status(msg, "status", ("A",), "status")
    return [("rpm", _number(msg, "speed"))]


def _zda(msg, limits):
    tod = _time_of_day(msg)
    try:
        day = msg.datestamp
    except (TypeError, ValueError):
        raise BadSentence("missing", f"ZDA date {msg.data[1:4]}") from None
    return [("date", day), ("tod", tod)]


# sentence type -> decoder(msg, limits) -> [(quantity, value), ...]; a new sentence is one entry here.
DECODERS: dict[str, Callable] = {
    "RMC": _rmc,
    "GGA": _gga,
    "GLL": _gll,
    "VTG": _vtg,
    "HDT": _hdt,
    "THS": _ths,
    "HDG": _hdg,
    "ROT": _rot,
    "VHW": _vhw,
    "RSA": _rsa,
    "RPM": _rpm,
    "ZDA": _zda,
}


def decode(msg, limits: Limits | None = None) -> list[Reading]:
    """The readings of one pynmea2 message, clock readings (date, tod) first; :class:`BadSentence` or
    :class:`Ignored` when there are none."""
    limits = limits if limits is not None else Limits()
    kind = getattr(msg, "sentence_type", None)
    decoder = DECODERS.get(kind) if isinstance(msg, pynmea2.TalkerSentence) else None
    if decoder is None:
        name = getattr(msg, "manufacturer", None)
        raise Ignored(f"p{name}".lower() if name else str(kind or type(msg).__name__).lower())
    talker = msg.talker
    if kind == "RPM":  # one talker may report several shafts and engines: each is its own source
        talker = f"{talker}/{(msg.source or '').strip().upper()}{msg.engine_no if msg.engine_no is not None else ''}"
    return [Reading(q, value, talker, kind) for q, value in decoder(msg, limits)]


def source_of(reading: Reading) -> str:
    """The source-selection name of a reading's quantity (``clock`` for date and time of day)."""
    return CLOCK if reading.quantity in ("date", "tod") else reading.quantity


def survey(readings: Iterable[Reading]) -> dict[str, str]:
    """The talker with the most readings of each quantity, ties to the first seen (the batch reader's choice
    of :class:`NmeaAssembler` ``sources``). The clock counts only date readings when there are any."""
    counts: dict[str, Counter] = {}
    for r in readings:
        q = source_of(r)
        if q == CLOCK and r.quantity == "tod" and CLOCK + "_date" in counts:
            continue
        key = CLOCK + "_date" if q == CLOCK and r.quantity == "date" else q
        counts.setdefault(key, Counter())[r.talker] += 1  # Counter keeps first-seen order for ties
    if CLOCK + "_date" in counts:
        counts[CLOCK] = counts.pop(CLOCK + "_date")
    return {q: c.most_common(1)[0][0] for q, c in counts.items()}


def survey_lines(
    lines: Iterable[str], require_checksum: bool = True, limits: Limits | None = None
) -> dict[str, str]:
    """:func:`survey` of the readings in NMEA 0183 lines (unusable lines are skipped; the assembler counts them)."""

    def readings():
        for line in lines:
            try:
                sentence = split_line(line, require_checksum).sentence
                if sentence.startswith("$"):
                    yield from decode(parse_sentence(sentence, require_checksum), limits)
            except Exception:  # BadSentence, Ignored, anything pynmea2 throws: the assembler counts it
                continue

    return survey(readings())


# -- 3. the assembler -------------------------------------------------------------------------------------------
@dataclass
class _Latest:
    reading: Reading
    t: float | None  # the clock when it arrived [s POSIX]


class NmeaAssembler:
    """Feed NMEA lines one at a time (:meth:`feed`); get fixes as soon as they are complete.

    State (the minimum): the clocks (latest logger stamp, tag-block time, sentence date and time of day),
    the latest reading of each quantity with its arrival time, which quantities were refreshed since the
    last fix, and the time of the last fix.

    Args:
        require_checksum: a sentence (or tag block) without ``*hh`` counts as bad (``no_checksum``).
        max_sog_kn, max_rot_deg_min: larger values are ``sentinel``; so are angles outside [0, 360], |lat| > 90.
        time_source: ``auto`` | ``logger`` | ``sentence`` (module docstring).
        max_age_s: how far [s] from the position's time velocity and heading (else ``stale``) and the optional
            quantities (else None) may be.
        sources: the talker to use per quantity (``pos``, ``vel``, ``hdg``, ``rot``, ``stw``, ``rudder``,
            ``rpm``, ``clock``); a quantity not named takes the first talker that reports it (module docstring).
        source_timeout_s: a chosen talker silent this long [s of stream time] hands over to another.
    """

    def __init__(
        self,
        require_checksum: bool = True,
        max_sog_kn: float = 60.0,
        max_rot_deg_min: float = 720.0,
        time_source: str = "auto",
        max_age_s: float = 1.5,
        sources: dict[str, str] | None = None,
        source_timeout_s: float = 10.0,
    ):
        if time_source not in TIME_SOURCES:
            raise ValueError(f"nmea.time_source={time_source!r}: choose auto, logger or sentence")
        self.time_source = time_source
        self.require_checksum = require_checksum
        self.limits = Limits(float(max_sog_kn), float(max_rot_deg_min))
        self.max_age_s = float(max_age_s)
        self.counts: Counter = Counter()
        self.ignored: Counter = (
            Counter()
        )  # ignored sentences per type (psxn, vdm, gsv, hdg_without_variation...)
        self.examples: dict[str, str] = {}  # first offending line of each bad reason, for the report
        self.seen: set[str] = set()  # quantities that arrived at least once (to explain an empty log)
        self._logger_t: float | None = None
        self._tag_t: float | None = None
        self._day: float | None = None  # POSIX seconds of 00:00 UTC of the current date
        self._tod: float | None = None
        self._latest: dict[str, _Latest] = {}
        self._fresh: set[str] = set()
        self._last_time: float | None = None
        self.sources: dict[str, str] = {str(k): str(v) for k, v in (sources or {}).items()}
        self.source_timeout_s = float(source_timeout_s)
        self._clock_dated = CLOCK in self.sources  # the clock's talker is final once it sent a date
        self._source_t: dict[str, float] = {}  # last stream time the chosen talker of a quantity reported
        self.used: Counter = Counter()  # (quantity, talker) -> readings used
        self.unused: Counter = Counter()  # (quantity, talker) -> readings of the talkers not chosen
        self._acc: dict[str, list[float]] = {}  # optional quantity -> [sum, count] since the last fix

    # -- public ----------------------------------------------------------------------------------------------
    @property
    def bad(self) -> int:
        return sum(self.counts[r] for r in BAD_REASONS)

    def report(self) -> dict:
        """Counts of lines, sentences, fixes, ignored sentences, bad lines per reason, dropped fixes, repairs."""
        out = {k: int(self.counts[k]) for k in ("lines", "blank", "used", "sentences", "fixes", IGNORED)}
        out.update({f"bad_{r}": int(self.counts[r]) for r in BAD_REASONS})
        out["bad_total"] = int(self.bad)
        out.update({f"dropped_{r}": int(self.counts[r]) for r in FIX_DROPS})
        out.update({r: int(self.counts[r]) for r in REPAIRS})
        out["source_switch"] = int(self.counts["source_switch"])
        return out

    def source_report(self) -> dict[str, dict]:
        """Per quantity: the talker(s) used with their reading counts and the talkers not used with theirs."""
        out: dict[str, dict] = {}
        for (q, talker), n in sorted(self.used.items()):
            out.setdefault(q, {"used": {}, "unused": {}})["used"][talker] = int(n)
        for (q, talker), n in sorted(self.unused.items()):
            out.setdefault(q, {"used": {}, "unused": {}})["unused"][talker] = int(n)
        return out

    def feed(self, line: str | bytes) -> Fix | None:
        """Consume one line. Returns the new fix, or None. Never raises on bad input."""
        self.counts["lines"] += 1
        if isinstance(line, bytes):
            line = line.decode("ascii", errors="replace")
        line = line.strip()
        if not line:
            self.counts["blank"] += 1
            return None
        if line.startswith("#"):
            self._ignore("comment")
            return None
        try:
            parts = split_line(line, self.require_checksum)
            if parts.sentence.startswith("!"):
                if not _ENCAPSULATED.match(parts.sentence):
                    raise BadSentence("parse", parts.sentence)
                self._clock(parts)  # AIS lines carry the log's clock too (tag-block groups)
                raise Ignored(parts.sentence[3:6].lower())
            msg = parse_sentence(parts.sentence, self.require_checksum)
            self.counts["sentences"] += 1
            self._clock(parts)
            readings = decode(msg, self.limits)
        except BadSentence as exc:
            self._bad(exc.reason, line)
            return None
        except Ignored as exc:
            self._ignore(exc.kind)
            return None
        except Exception:  # anything pynmea2 or a field conversion throws: counted, never fatal
            self._bad("parse", line)
            return None
        return self._take(readings)

    def feed_readings(self, readings: Iterable[Reading], line_time: float | None = None) -> Fix | None:
        """Consume the readings of one decoded record (an NMEA 2000 PGN, say) stamped ``line_time`` [s POSIX
        UTC] or None (then the clock readings among them, or the clock so far, date it). Returns the new fix."""
        self.counts["lines"] += 1
        self.counts["sentences"] += 1
        if line_time is not None:
            self._logger_t = float(line_time)
        return self._take(list(readings))

    def _take(self, readings: list[Reading]) -> Fix | None:
        dated = any(r.quantity == "date" for r in readings)
        for reading in readings:
            if self.accept(reading):
                self._apply(reading, dated)
        no_time = self.counts["no_time"]
        fix = self._maybe_fix()
        if self.counts["no_time"] == no_time:  # else this line was counted bad (its fix has no clock)
            self.counts["used"] += 1
        return fix

    def feed_many(self, lines: Iterable[str | bytes]) -> Iterator[Fix]:
        for line in lines:
            fix = self.feed(line)
            if fix is not None:
                yield fix

    def accept(self, reading: Reading) -> bool:
        """Whether a reading updates its quantity: only the chosen talker of each quantity does (``sources``,
        else the first talker to report it; the clock's talker is the first whose sentence carries a date); a
        chosen talker silent for ``source_timeout_s`` hands over. The readings not used are counted per talker."""
        q, talker = source_of(reading), reading.talker
        chosen = self.sources.get(q)
        if q == CLOCK and not self._clock_dated and reading.quantity == "date":
            chosen = self.sources[q] = talker  # the first dated sentence fixes the clock's talker
            self._clock_dated = True
        if chosen is None:
            chosen = self.sources[q] = talker
        elif chosen != talker:
            now, last = self.now(), self._source_t.get(q)
            if last is None and now is not None:  # a named talker not heard yet: its timeout starts now
                self._source_t[q] = last = now
            if now is not None and last is not None and now - last > self.source_timeout_s:
                self.counts["source_switch"] += 1
                chosen = self.sources[q] = talker
        if chosen != talker:
            self.unused[(q, talker)] += 1
            return False
        self.used[(q, talker)] += 1
        now = self.now()
        if now is not None:
            self._source_t[q] = now
        return True

    def now(self) -> float | None:
        """The stream's clock [s POSIX UTC] after the lines fed so far (``time_source``), or None."""
        line_t = self._logger_t if self._logger_t is not None else self._tag_t
        if self.time_source == "logger" or (self.time_source == "auto" and line_t is not None):
            return line_t
        if self._tod is None:
            return None
        if self._day is not None:
            return self._day + self._tod
        if line_t is not None:  # time of day from the sentences, the date from the line clock
            t = math.floor(line_t / 86400.0) * 86400.0 + self._tod
            return t - 86400.0 if t - line_t > 43200.0 else t
        return None

    # -- internals -------------------------------------------------------------------------------------------
    def _bad(self, reason: str, line: str) -> None:
        self.counts[reason] += 1
        self.examples.setdefault(reason, line[:120])

    def _ignore(self, kind: str) -> None:
        self.counts[IGNORED] += 1
        self.ignored[kind] += 1

    def _clock(self, parts: LogLine) -> None:
        if (
            parts.logger_time is None
            and parts.prefix
            and self._logger_t is not None
            and self.time_source != "sentence"
        ):  # the lines of this log carry logger stamps: this one's is unreadable (its time is unknown)
            raise BadSentence("stamp", f"logger time stamp {parts.prefix[:40]!r} is not a time")
        if parts.logger_time is not None:
            self._logger_t = parts.logger_time
        if parts.tag_time is not None:
            self._tag_t = parts.tag_time

    def _apply(self, reading: Reading, dated: bool) -> None:
        """Store one reading; ``dated``: its sentence also carried the date (then no midnight guess)."""
        q, value = reading.quantity, reading.value
        if q == "date":
            self._day = datetime(value.year, value.month, value.day, tzinfo=timezone.utc).timestamp()
            return
        if q == "tod":
            if not dated and self._tod is not None and self._day is not None and value < self._tod - 43200.0:
                self._day += 86400.0  # midnight passed without a new RMC/ZDA date
            self._tod = value
            return
        self._latest[q] = _Latest(reading, self.now())
        self.seen.add(q)
        if q in REQUIRED:
            self._fresh.add(q)
        elif q in OPTIONAL:
            acc = self._acc.setdefault(q, [0.0, 0])
            acc[0] += float(value)
            acc[1] += 1

    def _maybe_fix(self) -> Fix | None:
        if not set(REQUIRED) <= self._fresh:
            return None
        pos = self._latest["pos"]
        t = pos.t if pos.t is not None else self.now()
        if t is None:
            self._bad("no_time", "(a complete fix before any clock)")
            self._fresh.clear()
            return None
        stale = [q for q in ("vel", "hdg") if not self._near(self._latest[q], t)]
        if stale:
            self.counts["stale"] += 1
            self._fresh.difference_update(stale)
            return None
        if self._last_time is not None and t == self._last_time:
            self.counts["repeated_time"] += 1
            self._fresh.clear()
            return None
        if self._last_time is not None and t < self._last_time:
            self.counts["clock_back"] += (
                1  # emitted all the same: the voyage segments sort, the stream restarts
            )
        self._fresh.clear()
        self._last_time = t
        (lat, lon), (sog, cog) = pos.reading.value, self._latest["vel"].reading.value
        hdg = self._latest["hdg"].reading.value
        if cog is None:
            cog = hdg
            self.counts["cog_from_heading"] += 1
        optional = {q: self._optional(q, t) for q in OPTIONAL}
        self._acc.clear()
        self.counts["fixes"] += 1
        return Fix(t, lat, lon, sog, cog, hdg, **optional)

    def _optional(self, quantity: str, t: float):
        """The mean of the readings since the previous fix, else the latest one within max_age_s, else None."""
        latest = self._latest.get(quantity)
        if latest is None or not self._near(latest, t):
            return None
        total, n = self._acc.get(quantity, (0.0, 0))
        return total / n if n else latest.reading.value

    def _near(self, latest: _Latest, t: float) -> bool:
        return latest.t is None or abs(t - latest.t) <= self.max_age_s


# -- writing ----------------------------------------------------------------------------------------------------
def _ddmm(value: float, width: int) -> str:
    a = abs(float(value))
    deg = int(a)
    minutes = (a - deg) * 60.0
    if minutes >= 59.9999995:  # rounding would print 60.000000
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{width}d}{minutes:09.6f}"


def log_to_nmea(log, talker: str = "GP", heading_talker: str = "HE") -> list[str]:
    """NMEA 0183 lines of a voyage log (time UTC, lat, lon [deg], sog [kn], cog, hdg [deg], rot [deg/min]):
    per fix RMC, ROT (where ``rot`` is finite) and HDT, rendered with checksums by pynmea2.
    :class:`NmeaAssembler` reads them back to one fix per row (positions to 1e-8 deg, speeds and angles to 0.01)."""
    import numpy as np
    import pandas as pd

    times = pd.to_datetime(log["time"], utc=True)
    rot = log["rot"].to_numpy(float) if "rot" in log.columns else np.full(len(log), np.nan)
    lines = []
    for ts, lat, lon, sog, cog, hdg, r in zip(
        times,
        log["lat"].to_numpy(float),
        log["lon"].to_numpy(float),
        log["sog"].to_numpy(float),
        log["cog"].to_numpy(float),
        log["hdg"].to_numpy(float),
        rot,
    ):
        hms = f"{ts.hour:02d}{ts.minute:02d}{ts.second:02d}.{ts.microsecond // 10000:02d}"
        dmy = f"{ts.day:02d}{ts.month:02d}{ts.year % 100:02d}"
        rmc = [hms, "A", _ddmm(lat, 2), "N" if lat >= 0 else "S", _ddmm(lon, 3), "E" if lon >= 0 else "W"]
        rmc += [f"{sog:.2f}", f"{cog % 360.0:.2f}", dmy, "", "", "A"]
        lines.append(pynmea2.RMC(talker, "RMC", rmc).render())
        if math.isfinite(r):
            lines.append(pynmea2.ROT(heading_talker, "ROT", [f"{r:.2f}", "A"]).render())
        lines.append(pynmea2.HDT(heading_talker, "HDT", [f"{hdg % 360.0:.2f}", "T"]).render())
    return lines


def _hms(ts) -> str:
    return f"{ts.hour:02d}{ts.minute:02d}{ts.second:02d}.{ts.microsecond // 10000:02d}"


def _rmc_fields(ts, lat, lon, sog, cog, dated: bool) -> list[str]:
    dmy = f"{ts.day:02d}{ts.month:02d}{ts.year % 100:02d}" if dated else ""
    return [
        _hms(ts),
        "A",
        _ddmm(lat, 2),
        "N" if lat >= 0 else "S",
        _ddmm(lon, 3),
        "E" if lon >= 0 else "W",
        f"{sog:.2f}",
        f"{cog % 360.0:.2f}",
        dmy,
        "",
        "",
        "A",
    ]


def _signed_field(value: float) -> list[str]:
    return [f"{abs(value):.1f}", "E" if value >= 0 else "W"]


def _ais_lines(report: dict, sentence_type: str = "VDM") -> list[str]:
    from pyais.encode import encode_dict

    return encode_dict(report, talker_id="AI", sentence_type=sentence_type, radio_channel="A")


def log_to_multiplexed(
    log,
    target=None,
    target_mmsi: int = 219000734,
    target_static: dict | None = None,
    ais_interval_s: float = 10.0,
    static_interval_s: float = 360.0,
    variation_deg: float = 0.0,
    deviation_deg: float = 0.0,
    repeater_lag: int = 1,
) -> list[str]:
    """A multiplexed NMEA 0183 stream of a voyage log as a VDR or an OpenCPN recording writes it: no line time
    stamps, the clock only in the RMC sentences. Per fix of ``log``: ``$IIHDG`` (magnetic heading = true -
    ``deviation_deg`` - ``variation_deg``, both written even when zero), ``$IIROT`` (where ``rot`` is finite),
    ``$IIVHW`` (the log's ``stw`` [kn], else its SOG), ``$IIRSA`` / ``$IIRPM`` when the log has ``rudder`` [deg] /
    ``rpm`` [rev/min], ``$GPRMC`` (with the date; the fix completes on it), then ``$IIRMC`` without a date
    repeating the fix ``repeater_lag`` rows earlier and the ``$IIHDG`` again (a delayed repeater on a second
    talker: read with every talker accepted, it makes a second fix per second dated one second late).

    ``target``: a second voyage log, re-timed to start with ``log``: its position reports (AIS type 1, encoded by
    pyais) as ``!AIVDM`` every ``ais_interval_s`` of the stream and its static data (type 5, two fragments:
    ``target_static`` with shipname, ship_type, to_bow, to_stern, to_port, to_starboard, draught) every
    ``static_interval_s``. The AIS message carries only the UTC second: a reader dates it with the stream's clock.
    """
    import numpy as np
    import pandas as pd

    times = pd.to_datetime(log["time"], utc=True)
    cols = {c: log[c].to_numpy(float) for c in ("lat", "lon", "sog", "cog", "hdg")}
    opt = {c: (log[c].to_numpy(float) if c in log.columns else None) for c in ("rot", "stw", "rudder", "rpm")}
    tgt = None
    if target is not None and len(target):
        ttimes = pd.to_datetime(target["time"], utc=True)
        t_rel = (ttimes - ttimes.iloc[0]).dt.total_seconds().to_numpy()
        tgt = {c: target[c].to_numpy(float) for c in ("lat", "lon", "sog", "cog", "hdg")}
        tgt["t"] = t_rel
    t0 = times.iloc[0]
    next_ais, next_static = 0.0, 0.0
    lines: list[str] = []
    for i, ts in enumerate(times):
        lat, lon, sog, cog, hdg = (cols[c][i] for c in ("lat", "lon", "sog", "cog", "hdg"))
        magnetic = (hdg - deviation_deg - variation_deg) % 360.0
        hdg_fields = [f"{magnetic:.1f}", *_signed_field(deviation_deg), *_signed_field(variation_deg)]
        heading = pynmea2.HDG("II", "HDG", hdg_fields).render()
        lines.append(heading)
        if opt["rot"] is not None and math.isfinite(opt["rot"][i]):
            lines.append(pynmea2.ROT("II", "ROT", [f"{opt['rot'][i]:.2f}", "A"]).render())
        stw = opt["stw"][i] if opt["stw"] is not None else sog
        if math.isfinite(stw):
            lines.append(pynmea2.VHW("II", "VHW", ["", "T", "", "M", f"{stw:.2f}", "N", "", "K"]).render())
        if opt["rudder"] is not None and math.isfinite(opt["rudder"][i]):
            lines.append(pynmea2.RSA("II", "RSA", [f"{opt['rudder'][i]:.1f}", "A", "", ""]).render())
        if opt["rpm"] is not None and math.isfinite(opt["rpm"][i]):
            lines.append(pynmea2.RPM("II", "RPM", ["S", "1", f"{opt['rpm'][i]:.1f}", "", "A"]).render())
        lines.append(pynmea2.RMC("GP", "RMC", _rmc_fields(ts, lat, lon, sog, cog, True)).render())
        j = i - repeater_lag
        if (
            j >= 0
        ):  # the repeater's late copy with its heading: a second fix, one second late, if every talker counted
            rep = _rmc_fields(
                times.iloc[j], cols["lat"][j], cols["lon"][j], cols["sog"][j], cols["cog"][j], False
            )
            lines += [pynmea2.RMC("II", "RMC", rep).render(), heading]
        elapsed = (ts - t0).total_seconds()
        if tgt is not None and elapsed >= next_ais and elapsed <= tgt["t"][-1]:
            k = int(np.searchsorted(tgt["t"], elapsed, side="right")) - 1
            report = {
                "type": 1,
                "mmsi": int(target_mmsi),
                "lat": float(tgt["lat"][k]),
                "lon": float(tgt["lon"][k]),
                "speed": float(round(tgt["sog"][k], 1)),
                "course": float(round(tgt["cog"][k] % 360.0, 1)),
                "heading": int(round(tgt["hdg"][k])) % 360,
                "second": int(ts.second),
                "status": 0,
            }
            lines += _ais_lines(report)
            next_ais = elapsed + ais_interval_s
        if tgt is not None and target_static and elapsed >= next_static:
            lines += _ais_lines({"type": 5, "mmsi": int(target_mmsi), "ais_version": 0, **target_static})
            next_static = elapsed + static_interval_s
    return lines
