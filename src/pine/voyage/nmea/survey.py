"""The talker to use per quantity of an NMEA 0183 log: the one with most readings (the batch choice)."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable

from pine.voyage.nmea.decode import Limits, decode
from pine.voyage.nmea.parse import parse_sentence, split_line
from pine.voyage.nmea.records import CLOCK, VARIATION, Reading, source_of

# sentences (PGNs) that carry a quantity only as a by-product: a talker that sends the quantity's own sentence
# wins over them whatever the counts (PGN 127257 Attitude yaw ranks below 127250 Vessel Heading)
BY_PRODUCT = {"127257": 1}


def survey(readings: Iterable[Reading]) -> dict[str, str]:
    """The talker of each quantity for the batch reader (:class:`NmeaAssembler` ``sources``): by the meaning of
    its sentence first (:data:`BY_PRODUCT`: a Vessel Heading before an attitude yaw), then the most readings,
    ties to the first seen. The clock counts only date readings when there are any."""
    counts: dict[str, Counter] = {}
    rank: dict[tuple[str, str], int] = {}
    for r in readings:
        if r.quantity == VARIATION:  # not a quantity of its own: it completes the magnetic headings
            continue
        q = source_of(r)
        if q == CLOCK and r.quantity == "tod" and CLOCK + "_date" in counts:
            continue
        key = CLOCK + "_date" if q == CLOCK and r.quantity == "date" else q
        counts.setdefault(key, Counter())[r.talker] += 1  # Counter keeps first-seen order for ties
        rank[(key, r.talker)] = min(rank.get((key, r.talker), 9), BY_PRODUCT.get(r.sentence, 0))
    out = {}
    for key, c in sorted(counts.items(), key=lambda kv: kv[0] == CLOCK + "_date"):  # date-clock last: it wins
        order = list(c)  # first seen first
        best = min(order, key=lambda t: (rank[(key, t)], -c[t], order.index(t)))
        out[CLOCK if key == CLOCK + "_date" else key] = best
    return out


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
