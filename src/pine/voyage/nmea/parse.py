"""An NMEA 0183 log line taken apart (logger stamp, tag-block time, sentence); the sentence parsed.

Parsing is pynmea2's, with the checksum verified; THS, which pynmea2 lacks, is registered here.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from datetime import datetime, timezone
from decimal import Decimal

import pynmea2
from pyais.messages import TagBlock

from pine.voyage.nmea.records import BadSentence, Ignored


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
