"""The raw AIS reader: one vessel's !AIVDM position reports and static data, dated by the stream clock."""

from __future__ import annotations

from collections import Counter
from collections.abc import Iterable
from pathlib import Path

import numpy as np
import pandas as pd

from pine.errors import VoyageInputError
from pine.schema import LOG_COLUMNS
from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.parse import split_line
from pine.voyage.nmea.records import BadSentence
from pine.voyage.readers.finish import _finish
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.text import _text_lines, _utc
from pine.voyage.vessel import VesselInfo, from_ais_message, vessel_list

AIS_POSITION_TYPES = (1, 2, 3, 18, 19)  # class A position reports, class B (18) and extended class B (19)
AIS_STATIC_TYPES = (5, 24)


class _Fragments:
    """Multi-sentence AIS messages (type 5 takes two): fragments joined by (talker, sequence id, channel)."""

    def __init__(self):
        self._open: dict[tuple, list[str]] = {}
        self.incomplete = 0

    def add(self, sentence: str) -> list[str] | None:
        parts = sentence.split(",")
        try:
            total, index = int(parts[1]), int(parts[2])
        except (IndexError, ValueError):
            return None
        if total == 1:
            return [sentence]
        key = (parts[0], parts[3], parts[4])
        if index == 1:
            if key in self._open:
                self.incomplete += 1
            self._open[key] = [sentence]
            return None
        frags = self._open.get(key)
        if frags is None or len(frags) != index - 1:
            self.incomplete += 1
            self._open.pop(key, None)
            return None
        frags.append(sentence)
        if index == total:
            return self._open.pop(key)
        return None


def _ais_messages(lines: Iterable[str], asm: NmeaAssembler | None = None):
    """(stream time [s POSIX] or None, decoded pyais message or an error reason) of each AIS message in
    ``lines``; every line also goes through ``asm`` so its clock follows the stream (RMC/ZDA, tag blocks)."""
    from pyais import decode
    from pyais.exceptions import InvalidNMEAChecksum

    frags = _Fragments()
    for line in lines:
        if asm is not None:
            asm.feed(line)
        try:
            sentence = split_line(line, require_checksum=False).sentence
        except BadSentence:
            yield None, "not_ais"
            continue
        if not sentence.startswith("!") or sentence[3:6] not in ("VDM", "VDO"):
            yield None, "not_ais"
            continue
        group = frags.add(sentence)
        if group is None:
            continue
        try:
            msg = decode(*group, error_if_checksum_invalid=True)
        except InvalidNMEAChecksum:
            yield None, "bad_checksum"
            continue
        except Exception:
            yield None, "undecodable"
            continue
        yield (asm.now() if asm is not None else None), msg
    if frags.incomplete:
        yield None, "incomplete_fragments"


def ais_vessels(lines: Iterable[str]) -> tuple[Counter, dict]:
    """(position reports per MMSI, names from static data) of the AIS lines in ``lines``."""
    counts: Counter = Counter()
    names: dict = {}
    for _, msg in _ais_messages(lines):
        if isinstance(msg, str):
            continue
        if msg.msg_type in AIS_POSITION_TYPES:
            counts[int(msg.mmsi)] += 1
        elif msg.msg_type in AIS_STATIC_TYPES:
            name = str(getattr(msg, "shipname", "") or "").strip(" @")
            if name:
                names.setdefault(int(msg.mmsi), name)
    return counts, names


def _report_time(stamp: pd.Timestamp, second: int) -> pd.Timestamp:
    """The report's own UTC second near the stream clock (the clock marks reception, the second the fix)."""
    if second < 60:
        cand = stamp.floor("min") + pd.Timedelta(seconds=second)
        for c in (cand, cand - pd.Timedelta(minutes=1), cand + pd.Timedelta(minutes=1)):
            if abs((c - stamp).total_seconds()) <= 30:
                return c
    return stamp


def read_ais_nmea(path: str | Path, mmsi: int | None = None, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read raw AIS NMEA (``!AIVDM``/``!AIVDO``) position reports (types 1, 2, 3, 18, 19) of one vessel via pyais,
    with its static data (types 5 and 24, multi-sentence messages joined).

    The AIS message carries only the UTC second; each report is dated by the stream's clock at its line, as
    :class:`pine.voyage.nmea.NmeaAssembler` keeps it (``options``: its ``time_source``, ``require_checksum``):
    a leading logger time stamp, an NMEA 4 tag block ``c:``, else the RMC/ZDA date and time of the NMEA 0183
    sentences of the same stream. The report's own second then corrects the clock when within 30 s of it.
    Reports before any clock are dropped (``no_time``). ``mmsi`` selects the vessel; a file of several vessels
    without it is an error that lists them with their report counts.
    """
    path = Path(path)
    source = str(path)
    lines = _text_lines(path, source)
    report = ReadReport(source, "ais_nmea")
    clock_options = {k: options[k] for k in ("time_source", "require_checksum") if k in options}
    asm = NmeaAssembler(**clock_options)
    rows = []
    seen: Counter = Counter()
    names: dict = {}
    static: dict[int, VesselInfo] = {}
    for t, msg in _ais_messages(lines, asm):
        report.read += 1
        if isinstance(msg, str):
            report.drop(msg)
            continue
        vessel = int(msg.mmsi)
        if msg.msg_type in AIS_STATIC_TYPES:
            info = from_ais_message(msg.asdict(), f"AIS type {msg.msg_type}")
            static[vessel] = static[vessel].merge(info) if vessel in static else info
            if info.name:
                names.setdefault(vessel, info.name)
            report.drop("static_data")  # not a position: used for the vessel's particulars
            continue
        if msg.msg_type not in AIS_POSITION_TYPES:
            report.drop("not_position_report")
            continue
        seen[vessel] += 1
        if mmsi is not None and vessel != int(mmsi):
            report.drop("other_mmsi")
            continue
        if t is None:
            report.drop("no_time")
            continue
        stamp = _report_time(_utc([t]).iloc[0], int(msg.second))
        turn = getattr(msg, "turn", None)
        rot = float(turn) if type(turn) is float else np.nan  # TurnRate enums: n/a or turning without sensor
        heading = getattr(msg, "heading", None)
        rows.append(
            (
                stamp,
                float(msg.lat),
                float(msg.lon),
                float(msg.speed),
                float(msg.course),
                float(heading) if heading is not None else np.nan,
                rot,
            )
        )
    report.read = len(lines)
    if mmsi is None and len(seen) > 1:
        raise VoyageInputError(
            source, f"holds {len(seen)} vessels: set data.mmsi to one of them ({vessel_list(seen, names)})"
        )
    if mmsi is not None and seen.get(int(mmsi), 0) == 0:
        raise VoyageInputError(
            source,
            f"no fix of MMSI {mmsi} (no position report); the file holds {vessel_list(seen, names) or 'none'}",
        )
    if not rows:
        raise VoyageInputError(source, f"no usable AIS position report ({dict(report.dropped)})")
    target = int(mmsi) if mmsi is not None else next(iter(seen))
    report.vessel = static.get(target, VesselInfo(mmsi=target))
    if target in static:
        report.note(f"static data of MMSI {target}: {static[target]}")
    if "other_mmsi" in report.dropped:
        report.note(f"MMSI {target} of the vessels {vessel_list(seen, names)}")
    df = pd.DataFrame(rows, columns=list(LOG_COLUMNS))
    df["time"] = pd.to_datetime(df["time"], utc=True).astype("datetime64[ns, UTC]")
    return _finish(df, report)
