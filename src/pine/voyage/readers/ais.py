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
    """(stream time [s POSIX] or None, decoded pyais message or an error reason, own: a ``!xxVDO`` own-vessel
    report) of each AIS message in ``lines``; every line also goes through ``asm`` so its clock follows the
    stream (RMC/ZDA, tag blocks)."""
    from pyais import decode
    from pyais.exceptions import InvalidNMEAChecksum

    frags = _Fragments()
    for line in lines:
        if asm is not None:
            asm.feed(line)
        try:
            sentence = split_line(line, require_checksum=False).sentence
        except BadSentence:
            yield None, "not_ais", False
            continue
        if not sentence.startswith("!") or sentence[3:6] not in ("VDM", "VDO"):
            yield None, "not_ais", False
            continue
        group = frags.add(sentence)
        if group is None:
            continue
        try:
            msg = decode(*group, error_if_checksum_invalid=True)
        except InvalidNMEAChecksum:
            yield None, "bad_checksum", False
            continue
        except Exception:
            yield None, "undecodable", False
            continue
        yield (asm.now() if asm is not None else None), msg, group[0][3:6] == "VDO"
    if frags.incomplete:
        yield None, "incomplete_fragments", False


def ais_vessels(lines: Iterable[str]) -> tuple[Counter, dict]:
    """(position reports per MMSI, names from static data) of the AIS lines in ``lines``."""
    counts: Counter = Counter()
    names: dict = {}
    for _, msg, _own in _ais_messages(lines):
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


def _position_row(msg, t: float) -> tuple:
    """The voyage-log row of one AIS position report received at stream time ``t`` [s POSIX]."""
    stamp = _report_time(_utc([t]).iloc[0], int(msg.second))
    turn = getattr(msg, "turn", None)
    rot = float(turn) if type(turn) is float else np.nan  # TurnRate enums: n/a or turning without sensor
    heading = getattr(msg, "heading", None)
    heading = float(heading) if heading is not None else np.nan
    return (stamp, float(msg.lat), float(msg.lon), float(msg.speed), float(msg.course), heading, rot)


def _target(source: str, mmsi: int | None, seen: Counter, own: Counter, names: dict) -> int:
    """The vessel to read: ``data.mmsi``, else the own ship of the !AIVDO reports, else the file's one vessel."""
    if mmsi is not None:
        if seen.get(int(mmsi), 0) == 0:
            raise VoyageInputError(
                source,
                f"no fix of MMSI {mmsi} (data.mmsi; no AIS position report of it); the file holds "
                f"{vessel_list(seen, names) or 'no AIS position report at all'}",
            )
        return int(mmsi)
    if +own:
        return own.most_common(1)[0][0]
    if len(seen) > 1:
        raise VoyageInputError(
            source, f"holds {len(seen)} vessels: set data.mmsi to one of them ({vessel_list(seen, names)})"
        )
    return next(iter(seen))


def read_ais_nmea(path: str | Path, mmsi: int | None = None, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read raw AIS NMEA (``!AIVDM``/``!AIVDO``) position reports (types 1, 2, 3, 18, 19) of one vessel via pyais,
    with its static data (types 5 and 24, multi-sentence messages joined).

    The AIS message carries only the UTC second; each report is dated by the stream's clock at its line, as
    :class:`pine.voyage.nmea.NmeaAssembler` keeps it (``options``: its ``time_source``, ``require_checksum``):
    a leading logger time stamp, an NMEA 4 tag block ``c:``, else the RMC/ZDA date and time of the NMEA 0183
    sentences of the same stream. The report's own second then corrects the clock when within 30 s of it.
    Reports before any clock are dropped (``no_time``). ``mmsi`` selects the vessel; without it the own ship
    of the ``!AIVDO`` own-vessel reports is read (noted), and a file of several vessels without one is an error
    that lists them with their report counts.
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
    own: Counter = Counter()  # position reports per MMSI sent as !xxVDO: the own vessel's transponder
    for t, msg, own_report in _ais_messages(lines, asm):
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
        own[vessel] += int(own_report)
        rows.append((vessel, None if t is None else _position_row(msg, t)))
    report.read = len(lines)
    if not seen and mmsi is None:
        raise VoyageInputError(source, f"no usable AIS position report ({dict(report.dropped)})")
    target = _target(source, mmsi, seen, own, names)
    kept = []
    for vessel, row in rows:
        if vessel != target:
            report.drop("other_mmsi")
        elif row is None:
            report.drop("no_time")
        else:
            kept.append(row)
    if not kept:
        raise VoyageInputError(source, f"no usable AIS position report ({dict(report.dropped)})")
    rows = kept
    report.vessel = static.get(target, VesselInfo(mmsi=target))
    if mmsi is None and own[target]:
        report.note(
            f"MMSI {target} is the own ship: its {own[target]} !AIVDO own-vessel reports are read "
            "(data.mmsi=<MMSI> reads another vessel of the file instead)"
        )
    if target in static:
        report.note(f"static data of MMSI {target}: {static[target]}")
    if "other_mmsi" in report.dropped:
        report.note(f"MMSI {target} of the vessels {vessel_list(seen, names)}")
    df = pd.DataFrame(rows, columns=list(LOG_COLUMNS))
    df["time"] = pd.to_datetime(df["time"], utc=True).astype("datetime64[ns, UTC]")
    return _finish(df, report)
