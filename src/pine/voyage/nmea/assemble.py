"""The NMEA 0183 assembler: lines or readings in, a fix out once position, velocity and heading are new."""

from __future__ import annotations

import math
from collections import Counter
from collections.abc import Iterable, Iterator
from dataclasses import dataclass
from datetime import datetime, timezone

from pine.errors import ConfigError
from pine.voyage.declination import declination_deg
from pine.voyage.nmea.decode import Limits, decode
from pine.voyage.nmea.parse import _ENCAPSULATED, LogLine, parse_sentence, split_line
from pine.voyage.nmea.records import (
    BAD_REASONS,
    CLOCK,
    DECLINATION_MODES,
    FIX_DROPS,
    IGNORED,
    LATEST_ONLY,
    MAGNETIC,
    OPTIONAL,
    REPAIRS,
    REQUIRED,
    TIME_SOURCES,
    VARIATION,
    BadSentence,
    Fix,
    Ignored,
    Reading,
    source_of,
)


def declination_mode(value):
    """``auto``, a finite number [deg] or None (the ``declination`` of :class:`NmeaAssembler`)."""
    if value is None or value in DECLINATION_MODES:
        return value
    try:
        number = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"declination={value!r}: auto or a number of degrees (E positive)") from None
    if not math.isfinite(number) or abs(number) > 180.0:
        raise ConfigError(f"declination={value!r}: auto or a number of degrees within +-180 (E positive)")
    return number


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
        declination: how a magnetic heading without variation (HDG without its variation field, NMEA 2000
            127250 magnetic without variation) becomes true when no RMC variation came before it: ``auto``
            (the IGRF declination at the latest position and the clock's date, :mod:`pine.voyage.declination`),
            a number [deg, E positive], or None (such headings are ignored, ``hdg_without_variation``).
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
        declination=None,
    ):
        if time_source not in TIME_SOURCES:
            raise ConfigError(f"nmea.time_source={time_source!r}: choose auto, logger or sentence")
        self.declination = declination_mode(declination)
        self._variation: float | None = None  # the latest RMC magnetic variation [deg]
        self._igrf: dict[tuple, float] = {}  # (lat, lon to 0.1 deg, UTC date) -> IGRF declination [deg]
        # declination [deg] added to each magnetic heading without variation, and the RMC variations so used
        self.declinations: list[float] = []
        self.variations_used = 0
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
        for r in readings:
            if r.quantity == VARIATION:
                self._variation = float(r.value)
        given = [r for r in readings if r.quantity != VARIATION]
        readings = [self._true_heading(r) if r.quantity == MAGNETIC else r for r in given]
        readings = [r for r in readings if r is not None]
        if given and not readings:  # only a magnetic heading whose variation is unknown: counted ignored
            return None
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
    def _true_heading(self, reading: Reading) -> Reading | None:
        """A magnetic heading without variation made true: + the latest RMC variation, else + the declination
        (``declination``); None (counted ``hdg_without_variation``) when neither is known."""
        if self._variation is not None:
            self.variations_used += 1
            variation = self._variation
        elif self.declination is None:
            variation = None
        elif self.declination != "auto":
            variation = float(self.declination)
        else:
            variation = self._igrf_at_fix()
        if variation is None:
            self._ignore("hdg_without_variation")
            return None
        if self._variation is None:
            self.declinations.append(variation)
        return Reading("hdg", (float(reading.value) + variation) % 360.0, reading.talker, reading.sentence)

    def _igrf_at_fix(self) -> float | None:
        pos, now = self._latest.get("pos"), self.now()
        if pos is None or now is None:
            return None  # the declination needs a position and a date
        lat, lon = pos.reading.value
        day = datetime.fromtimestamp(now, tz=timezone.utc).date()
        key = (round(lat, 1), round(lon, 1), day)
        if key not in self._igrf:
            noon = datetime(day.year, day.month, day.day, 12, tzinfo=timezone.utc)
            self._igrf[key] = float(declination_deg(key[0], key[1], noon)[0])
        return self._igrf[key]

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
        elif q in OPTIONAL and q not in LATEST_ONLY:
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
