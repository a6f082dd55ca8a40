"""The NMEA 0183 reader: a log file through the stream's assembler, one fix per row, every line counted."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import pandas as pd

from pine.errors import VoyageInputError
from pine.schema import LOG_COLUMNS, LOG_OPTIONAL
from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.records import BAD_REASONS
from pine.voyage.nmea.survey import survey_lines
from pine.voyage.readers.ais import ais_vessels
from pine.voyage.readers.finish import _finish
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.text import _text_lines, _utc
from pine.voyage.vessel import vessel_list


def _source_notes(report: ReadReport, asm: NmeaAssembler, what: str = "talker") -> None:
    """Which talker (device) gave each quantity, and how many readings of the others were not used."""
    for q, info in asm.source_report().items():
        used = ", ".join(f"{t} ({n} readings)" for t, n in info["used"].items())
        text = f"{q}: {what} {used}"
        if info["unused"]:
            rest = ", ".join(f"{t} ({n})" for t, n in info["unused"].items())
            text += f"; not used: {rest}"
            for t, n in info["unused"].items():
                report.drop(f"unused_source/{q}/{t}", n)
        report.sources[q] = ", ".join(info["used"])
        report.note(text)
    if asm.counts["source_switch"]:
        report.note(
            f"{asm.counts['source_switch']} hand-overs to another {what} after the chosen one fell silent"
        )


def _fixes_frame(fixes, asm: NmeaAssembler, report: ReadReport) -> pd.DataFrame:
    """The voyage log of the assembler's fixes (the counts and notes of read_nmea and read_n2k)."""
    report.read = asm.counts["lines"]
    for reason in BAD_REASONS:
        report.drop(f"bad_{reason}", asm.counts[reason])
    for kind, n in asm.ignored.items():
        report.drop(f"ignored_{kind}", n)
    report.drop("stale_fix", asm.counts["stale"])
    report.drop("repeated_time", asm.counts["repeated_time"])
    if not fixes:
        needs = {
            "pos": "no valid position (RMC, GGA, GLL; PGN 129025/129029)",
            "vel": "no speed and course over ground (RMC, VTG; PGN 129026)",
            "hdg": "no heading (HDT, THS, HDG; PGN 127250/127257; a magnetic one needs a position and a date for "
            "data.declination=auto, or a number): the heading is required",
        }
        missing = [text for q, text in needs.items() if q not in asm.seen]
        cause = "; ".join(missing) or "no fix with a clock time (no logger stamp, tag block or RMC/ZDA date)"
        raise VoyageInputError(report.source, f"no fix: {cause} ({report.summary()})")
    _source_notes(report, asm, "talker" if report.reader == "nmea" else "NMEA 2000 source")
    df = pd.DataFrame([fix.as_dict() for fix in fixes]).reindex(columns=[*LOG_COLUMNS, *LOG_OPTIONAL])
    df["time"] = _utc(df["time"])
    for col in ("rot", *LOG_OPTIONAL):
        df[col] = df[col].astype(float)  # None (not within max_age_s) -> NaN
    present = [c for c in LOG_OPTIONAL if df[c].notna().any()]
    if present:
        report.note(f"optional quantities read: {present} (kept as states stw, delta, n, awa, aws)")
    if asm.declinations:
        lo, hi = min(asm.declinations), max(asm.declinations)
        how = (
            "the IGRF declination at the fix's date and position (data.declination=auto)"
            if asm.declination == "auto"
            else f"data.declination={asm.declination:g} deg"
        )
        report.repaired["magnetic_heading_declination"] += len(asm.declinations)
        report.note(
            f"{len(asm.declinations)} magnetic headings without variation made true with {how}: "
            f"{lo:+.2f} .. {hi:+.2f} deg (E positive)"
        )
    if asm.variations_used:
        report.repaired["magnetic_heading_rmc_variation"] += asm.variations_used
        report.note(f"{asm.variations_used} magnetic headings without variation took the RMC's variation")
    if df["rot"].isna().all():
        report.note("no rate of turn: the yaw rate will come from the heading (voyage.rot=auto/heading)")
    for name, what in (
        ("cog_from_heading", "fixes at SOG 0 without COG: COG set to the heading (v = 0)"),
        ("clock_back", "times the clock went back: fixes kept in file order"),
    ):
        if asm.counts[name]:
            report.repaired[name] += int(asm.counts[name])
            report.note(f"{asm.counts[name]} {what}")
    return df


def _assembler_options(options: Mapping[str, Any]) -> dict:
    out = dict(options)
    out["sources"] = dict(out.get("sources") or {})
    return out


def read_nmea(path: str | Path, **options) -> tuple[pd.DataFrame, ReadReport]:
    """Read an NMEA 0183 log into a voyage log through :class:`pine.voyage.nmea.NmeaAssembler`, the parser
    ``pine estimate`` streams with: every line is fed to it, each fix it emits is one row (file order).

    ``options`` are the assembler's (``max_age_s``, ``time_source``, ``require_checksum``, ``max_sog_kn``,
    ``max_rot_deg_min``, ``sources``); the clock, HDG and source rules are in :mod:`pine.voyage.nmea`. The file
    is surveyed first (:func:`pine.voyage.nmea.survey_lines`): of several talkers of one quantity, the one
    with the most readings is used (``sources`` overrides per quantity), the others are counted
    (``unused_source/<quantity>/<talker>``). Every unusable line is counted in the report: ``bad_<reason>``,
    ``ignored_<type>`` (sentences without use here, AIS of other vessels), ``stale_fix`` / ``repeated_time``.
    """
    path = Path(path)
    source = str(path)
    text = _text_lines(path, source)
    report = ReadReport(source, "nmea")
    options = _assembler_options(options)
    chosen = survey_lines(text, options.get("require_checksum", True))
    options["sources"] = {**chosen, **options["sources"]}
    asm = NmeaAssembler(**options)
    fixes = list(asm.feed_many(text))
    df = _fixes_frame(fixes, asm, report)
    report.note(f"{len(df)} fixes; {asm.counts['sentences']} sentences, ignored {dict(asm.ignored)}")
    if asm.ignored.get("vdm"):
        counts, names = ais_vessels(text)
        if counts:
            report.note(
                f"the stream also carries AIS reports of other vessels ({vessel_list(counts, names)}): "
                "data.mmsi=<MMSI> reads one of them instead of the own ship"
            )
    return _finish(df, report, ais_sentinels=False)
