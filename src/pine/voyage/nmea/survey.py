"""The talker to use per quantity of an NMEA 0183 log: the one with most readings (the batch choice)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from pine.voyage.nmea.decode import Limits, decode
from pine.voyage.nmea.parse import parse_sentence, split_line
from pine.voyage.nmea.records import CLOCK, Reading, source_of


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
