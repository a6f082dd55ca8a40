"""A parsed NMEA 0183 sentence -> its readings, one quantity each, within the plausibility limits."""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from datetime import date

import pynmea2

from pine.voyage.nmea.records import STILL_KN, BadSentence, Ignored, Reading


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
    """An E/W-signed angle (E positive); None when the value field is empty (pynmea2: None, or '' where the
    field has no type, as RMC's variation)."""
    if getattr(msg, value_name) in (None, ""):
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
    variation = _signed(msg, "mag_variation", "mag_var_dir")
    if variation is not None:  # the receiver's magnetic variation: the HDG sentences without one take it
        out.append(("variation", variation))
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
    """Magnetic heading + deviation + variation (E +, W -) = true heading; zeros are values (``is not None``).
    Without a variation: ``hdg_mag`` (magnetic + deviation), which the assembler makes true (its ``declination``)."""
    magnetic = _angle(msg, "heading")
    deviation = _signed(msg, "deviation", "dev_dir")
    variation = _signed(msg, "variation", "var_dir")
    compass = magnetic + (deviation if deviation is not None else 0.0)
    if variation is None:
        return [("hdg_mag", compass % 360.0)]
    return [("hdg", (compass + variation) % 360.0)]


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


# MWV wind speed units -> knots per unit
_WIND_UNITS = {"N": 1.0, "M": 3600.0 / 1852.0, "K": 1000.0 / 1852.0, "S": 1609.344 / 1852.0}


def apparent_wind(angle_deg: float, speed_kn: float) -> list:
    """The ``awa`` [deg off the bow, + from starboard, (-180, 180]] and ``aws`` [kn] readings of an apparent wind
    measured 0-360 clockwise from the bow."""
    awa = angle_deg % 360.0
    return [("awa", awa - 360.0 if awa > 180.0 else awa), ("aws", speed_kn)]


def _mwv(msg, limits):
    """Apparent wind (reference R, status A); the theoretical (true, T) wind needs a model: not read."""
    if (msg.reference or "").strip().upper() != "R":
        raise Ignored("mwv_true_wind")
    _status(msg, "status", ("A",), "status")
    angle = _angle(msg, "wind_angle")
    unit = (msg.wind_speed_units or "").strip().upper()
    if unit not in _WIND_UNITS:
        raise BadSentence("parse", f"MWV: wind speed unit {unit!r}")
    speed = _number(msg, "wind_speed") * _WIND_UNITS[unit]
    if not 0.0 <= speed <= 250.0:
        raise BadSentence("sentinel", f"MWV: wind speed {speed} kn")
    return apparent_wind(angle, speed)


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
    "MWV": _mwv,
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
