"""The one NMEA 0183 parser (pine.voyage.nmea): clock rule, HDG rule, counting, talkers, writer round trip.

The batch reader (``pine voyage``) and the stream (``pine estimate``) both read through NmeaAssembler; the
test that they give identical states on the same lines is in test_deploy.py (it streams through the real
estimate stage with a trained model). ``issue10_lines`` are the lines on which the two old parsers disagreed.
"""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pine.voyage import read_log, read_nmea
from pine.voyage.nmea import NmeaAssembler, checksum, decode, log_to_nmea, parse_sentence, with_checksum

C = 1400022800  # 2014-05-13T23:13:20Z, the logger's receive clock; the GNSS sentences say 22:13:20
LOGGER = {C + k: f"2014-05-13T23:13:2{k}.000Z" for k in range(3)}


def _tag(c: int) -> str:
    body = f"s:GP01,c:{c}"
    return f"\\{body}*{checksum(body)}\\"


def issue10_lines(clock: str = "tag") -> list[str]:
    """The ten lines of issue 10. ``clock``: ``tag`` (NMEA 4 tag block, c: 23:13:20), ``logger`` (an ISO stamp
    before each sentence, 23:13:20) or ``sentence`` (no line clock: the RMC/ZDA UTC, 22:13:20).

    Old code: the batch reader gave 23:13:20 and HDG 43.0 (deviation ignored, the 0.0 variations dropped);
    the stream gave 22:13:20 (it skipped tag blocks) and 45.0."""
    epochs = [
        (
            C,
            [
                with_checksum("GPZDA,221320.00,13,05,2014,00,00"),
                with_checksum("GPRMC,221320.00,A,3718.0000,N,12624.0000,E,12.0,45.0,130514,,,A"),
                with_checksum("TIROT,6.0,A"),
                with_checksum("HCHDG,40.0,2.0,E,3.0,E"),  # 40 + 2 (deviation E) + 3 (variation E) = 45
                "!AIVDM,1,1,,A,13aEOK?P00PD2wVMdLDRhgvL289?,0*26",  # AIS interleaved: ignored, counted
            ],
        ),
        (
            C + 1,
            [
                with_checksum("GPRMC,221321.00,A,3718.0020,N,12624.0020,E,12.0,45.0,130514,,,A"),
                with_checksum("TIROT,6.0,A"),
                with_checksum("HCHDG,44.0,1.0,E,0.0,E"),  # variation 0.0 is a value: 45
            ],
        ),
        (
            C + 2,
            [
                with_checksum("GPRMC,221322.00,A,3718.0040,N,12624.0040,E,12.0,45.0,130514,,,A"),
                with_checksum(
                    "HCHDG,43.0,2.0,E,0.0,W"
                ),  # 45; no ROT: the one from 1 s before (max_age_s 1.5)
            ],
        ),
    ]
    prefix = {"tag": _tag, "logger": lambda c: LOGGER[c] + " ", "sentence": lambda c: ""}[clock]
    return [prefix(c) + s for c, sentences in epochs for s in sentences]


def issue10_expected(clock: str = "tag") -> pd.DataFrame:
    """The states every reader must give for :func:`issue10_lines` (time POSIX s)."""
    t0 = C if clock in ("tag", "logger") else C - 3600
    return pd.DataFrame(
        {
            "time": [t0, t0 + 1.0, t0 + 2.0],
            "lat": [37.3 + k * 0.002 / 60 for k in range(3)],
            "lon": [126.4 + k * 0.002 / 60 for k in range(3)],
            "sog": 12.0,
            "cog": 45.0,
            "hdg": 45.0,
            "rot": 6.0,
        }
    )


def _fixes(lines, **kw) -> tuple[pd.DataFrame, NmeaAssembler]:
    asm = NmeaAssembler(**kw)
    return pd.DataFrame([f.as_dict() for f in asm.feed_many(lines)]), asm


@pytest.mark.parametrize("clock", ["tag", "logger", "sentence"])
def test_issue10_lines_clock_and_true_heading(clock, tmp_path):
    stream, asm = _fixes(issue10_lines(clock))
    pd.testing.assert_frame_equal(stream, issue10_expected(clock), check_dtype=False, rtol=0, atol=1e-9)
    assert asm.report()["bad_total"] == 0 and dict(asm.ignored) == {"vdm": 1}
    path = tmp_path / "ten.nmea"
    path.write_text("\n".join(issue10_lines(clock)) + "\n")
    batch, rep = read_nmea(path)
    assert rep.read == 10 and rep.kept == 3 and dict(rep.dropped) == {"ignored_vdm": 1}
    assert (batch["time"] - pd.Timestamp("1970-01-01", tz="UTC")).dt.total_seconds().tolist() == stream[
        "time"
    ].tolist()


def test_hdg_true_heading_signs_and_zero_values():
    def true_heading(body):
        (reading,) = decode(parse_sentence(with_checksum(body)))
        return reading.value

    assert true_heading("HCHDG,40.0,2.0,E,3.0,E") == 45.0
    assert true_heading("HCHDG,40.0,2.0,W,3.0,W") == 35.0
    assert true_heading("HCHDG,40.0,0.0,E,0.0,E") == 40.0  # Decimal('0.0') is falsy: still a value
    assert true_heading("HCHDG,40.0,,,3.0,W") == 37.0  # no deviation given: 0
    assert true_heading("HCHDG,359.0,0.5,E,1.0,E") == pytest.approx(0.5)  # wraps
    lines = [with_checksum("GPRMC,221320.00,A,3718.0,N,12624.0,E,12.0,45.0,130514,,,A")]
    _, asm = _fixes([*lines, with_checksum("HCHDG,40.0,2.0,E,,")])  # no variation: true heading unknown
    assert asm.counts["fixes"] == 0 and asm.ignored["hdg_without_variation"] == 1 and asm.bad == 0
    _, asm = _fixes([*lines, with_checksum("HCHDG,40.0,2.0,,3.0,E")])  # a deviation without E/W
    assert asm.report()["bad_missing"] == 1


def test_clock_precedence_groups_and_time_source():
    rmc = with_checksum("GPRMC,221320.00,A,3718.0,N,12624.0,E,12.0,45.0,130514,,,A")
    hdt = with_checksum("HEHDT,45.0,T")
    both = f"{LOGGER[C + 2]} {_tag(C)}"  # a logger stamp wins over a tag block on the same line
    fixes, _ = _fixes([both + rmc, both + hdt])
    assert fixes["time"].tolist() == [C + 2.0]
    group = [_tag(C) + rmc, "\\g:2-2-1*" + checksum("g:2-2-1") + "\\" + hdt]  # 2nd line: no c:
    fixes, _ = _fixes(group)
    assert fixes["time"].tolist() == [C]
    fixes, _ = _fixes(group, time_source="sentence")
    assert fixes["time"].tolist() == [C - 3600.0]
    fixes, asm = _fixes([rmc, hdt], time_source="logger")  # no line clock at all
    assert fixes.empty and asm.report()["bad_no_time"] == 1
    with pytest.raises(ValueError, match="time_source"):
        NmeaAssembler(time_source="gps")


def test_bad_parser_options_are_config_errors():
    """A bad nmea.time_source or declination is a ConfigError (a one-line refusal, exit 2, in pine estimate as in
    pine voyage), not a bare ValueError, which the CLI would show as a traceback."""
    from pine.errors import ConfigError
    from pine.runtime import INPUT_ERRORS

    for options in ({"time_source": "gps"}, {"declination": "west"}, {"declination": 200.0}):
        with pytest.raises(ConfigError) as err:
            NmeaAssembler(**options)
        assert isinstance(err.value, INPUT_ERRORS) and "\n" not in str(err.value)


def test_corrupt_tag_block_is_counted_not_trusted():
    rmc = with_checksum("GPRMC,221320.00,A,3718.0,N,12624.0,E,12.0,45.0,130514,,,A")
    bad_tag = _tag(C)[:-3] + "00\\"
    fixes, asm = _fixes([bad_tag + rmc, with_checksum("HEHDT,45.0,T")])
    assert asm.report()["bad_checksum"] == 1 and fixes.empty


def test_midnight_rollover_with_and_without_date():
    def rmc(hms, dmy, lat):
        return with_checksum(f"GPRMC,{hms},A,{lat},N,12624.0,E,12.0,45.0,{dmy},,,A")

    hdt = with_checksum("HEHDT,45.0,T")
    fixes, _ = _fixes([rmc("235959.00", "010814", "3718.0"), hdt, rmc("000000.00", "020814", "3718.1"), hdt])
    assert np.diff(fixes["time"]).tolist() == [1.0]  # the RMC date and time of day, no double day step
    gga = with_checksum("GPGGA,000001.00,3718.2,N,12624.0,E,1,12,0.7,1.0,M,0.0,M,,")
    vtg = with_checksum("GPVTG,45.0,T,,M,12.0,N,22.2,K,A")
    fixes, _ = _fixes([rmc("235959.00", "010814", "3718.0"), hdt, gga, vtg, hdt])
    assert np.diff(fixes["time"]).tolist() == [2.0]  # GGA after midnight without a new date: next day


def test_ages_rot_expires_stale_heading_is_not_used():
    def line(t, body):
        return f"{pd.Timestamp(t, unit='s', tz='UTC').isoformat()} {with_checksum(body)}"

    rmc = "GPRMC,221320.00,A,3718.0,N,12624.0,E,12.0,45.0,130514,,,A"
    lines = [line(C, "TIROT,6.0,A"), line(C, rmc), line(C, "HEHDT,45.0,T")]
    lines += [line(C + 1, rmc), line(C + 1, "HEHDT,45.0,T")]  # ROT 1 s old: kept
    lines += [line(C + 3, rmc), line(C + 3, "HEHDT,45.0,T")]  # ROT 3 s old: None
    assert [f.rot for f in NmeaAssembler().feed_many(lines)] == [6.0, 6.0, None]
    stale = [line(C, "HEHDT,45.0,T"), line(C + 1, "GPVTG,45.0,T,,M,12.0,N,22.2,K,A"), line(C + 5, rmc)]
    fixes, asm = _fixes(stale)
    assert fixes.empty and asm.report()["dropped_stale"] == 1


def test_bad_lines_counted_by_reason_and_nothing_is_fatal():
    rmc = "GPRMC,221320.00,A,3718.0,N,12624.0,E,12.0,45.0,130514,,,A"
    lines = {
        "checksum": with_checksum(rmc)[:-2] + "00",
        "no_checksum": "$" + rmc,
        "parse": "\x00\x01 no sentence",
        "missing": with_checksum(
            "GPRMC,221320.00,A,,N,12624.0,E,12.0,45.0,130514,,,A"
        ),  # pynmea2 says lat 0.0
        "sentinel": with_checksum("HEHDT,511.0,T"),
        "invalid": with_checksum("INTHS,45.0,V"),  # THS: not in pynmea2, registered by pine.voyage.nmea
    }
    _, asm = _fixes(lines.values())
    assert {r: asm.report()[f"bad_{r}"] for r in lines} == dict.fromkeys(lines, 1)
    _, asm = _fixes([with_checksum("GPXYZ,1,2"), with_checksum("PSXN,20,1,0,0,0"), "# a comment"])
    assert asm.bad == 0 and dict(asm.ignored) == {"xyz": 1, "psxn": 1, "comment": 1}
    fixes, _ = _fixes([with_checksum(rmc), with_checksum("INTHS,45.5,A")])
    assert fixes["hdg"].tolist() == [45.5]


def test_readings_keep_their_talker():
    readings = decode(
        parse_sentence(with_checksum("INRMC,221320.00,A,3718.0,N,12624.0,E,9.1,215.1,130514,,,A"))
    )
    assert {r.quantity for r in readings} == {"date", "tod", "pos", "vel"}
    assert {r.talker for r in readings} == {"IN"} and {r.sentence for r in readings} == {"RMC"}


def test_at_rest_without_cog_the_heading_is_the_course():
    fixes, asm = _fixes(
        [with_checksum("GPRMC,221320.00,A,3718.0,N,12624.0,E,0.0,,130514,,,A"), with_checksum("HEHDT,45.0,T")]
    )
    assert fixes["cog"].tolist() == [45.0] and asm.counts["cog_from_heading"] == 1


def test_writer_round_trip_through_the_batch_reader(tmp_path):
    t = np.arange(120.0)
    log = pd.DataFrame(
        {
            "time": pd.Timestamp("2025-05-17T23:59:00Z") + pd.to_timedelta(t, unit="s"),  # crosses midnight
            "lat": -33.9 + 1e-5 * t,
            "lon": 151.2 - 1e-5 * t,
            "sog": 10.0 + 0.01 * t,
            "cog": (355.0 + 0.1 * t) % 360,
            "hdg": (354.0 + 0.1 * t) % 360,
            "rot": np.where(t < 60, 6.0, np.nan),  # ROT stops half way
        }
    )
    path = tmp_path / "log.nmea"
    path.write_text("\n".join(log_to_nmea(log)) + "\n")
    back, rep = read_log({"reader": "nmea", "path": str(path), "max_age_s": 1.5})
    assert rep.kept == len(log) and sum(rep.dropped.values()) == 0
    assert (back["time"] == log["time"]).all()
    for col, tol in (("lat", 1e-8), ("lon", 1e-8), ("sog", 0.005), ("cog", 0.005), ("hdg", 0.005)):
        assert np.abs(back[col] - log[col]).max() <= tol, col
    assert back["rot"].iloc[:60].eq(6.0).all()
    assert math.isnan(back["rot"].iloc[61])  # the last ROT is 2 s old there: not carried on
