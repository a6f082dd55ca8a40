"""Issue 11 (second half): any voyage log in one command.

The problems a user met with a multiplexed log, each reproduced; format detection; NMEA 2000 through the
``nmea2000`` package; one source per quantity; STW / rudder / rpm into the states; the ship from AIS static
data; dt from the data; windows that do not fit; bad input as one line and exit code 2; and ``pine voyage
data.path=...`` end to end without a data config on the shared logs and on a multiplexed log.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pandas as pd
import pytest

from pine.voyage import VoyageInputError, log_to_states, read_log
from pine.voyage.nmea import NmeaAssembler, decode, log_to_multiplexed, parse_sentence, with_checksum
from pine.voyage.readers import read_ais_nmea, read_n2k, read_nmea

TARGET = 219000734


def kinematic_log(n: int = 900, dt: float = 1.0, t0: str = "2025-05-17T12:00:00Z") -> pd.DataFrame:
    """A consistent voyage log: 10 kn, heading 45 +- 20 deg (period 120 s), drift 2 deg, rudder and rpm."""
    t = np.arange(n) * dt
    hdg = 45.0 + 20.0 * np.sin(2 * np.pi * t / 120.0)
    cog = hdg + 2.0 * np.sin(2 * np.pi * t / 120.0 + 1.0)
    sog = 10.0 + 0.5 * np.sin(2 * np.pi * t / 300.0)
    v = sog * 1852.0 / 3600.0
    north = np.cumsum(v * np.cos(np.radians(cog))) * dt
    east = np.cumsum(v * np.sin(np.radians(cog))) * dt
    lat = 37.3 + north / 111320.0
    lon = 126.4 + east / (111320.0 * np.cos(np.radians(37.3)))
    rot = np.gradient(hdg, t) * 60.0
    return pd.DataFrame(
        {
            "time": pd.Timestamp(t0) + pd.to_timedelta(t, unit="s"),
            "lat": lat,
            "lon": lon,
            "sog": sog,
            "cog": cog % 360.0,
            "hdg": hdg % 360.0,
            "rot": rot,
            "rudder": -10.0 * np.cos(2 * np.pi * t / 120.0),
            "rpm": 90.0 + 5.0 * np.sin(2 * np.pi * t / 300.0),
        }
    )


@pytest.fixture(scope="module")
def mux(tmp_path_factory):
    """A multiplexed log (no line stamps, clock in RMC only, GP + II talkers, AIS of TARGET interleaved)."""
    own, target = kinematic_log(900), kinematic_log(900, t0="2030-01-01T00:00:00Z")
    target["lat"] += 0.05
    static = {
        "shipname": "TARGET",
        "ship_type": 70,
        "to_bow": 60,
        "to_stern": 40,
        "to_port": 8,
        "to_starboard": 8,
    }
    lines = log_to_multiplexed(own, target, TARGET, {**static, "draught": 6.5}, ais_interval_s=3.0)
    path = tmp_path_factory.mktemp("mux") / "mux.nmea"
    path.write_text("\n".join(lines) + "\n")
    return path, own, lines


# -- the problems a user met -----------------------------------------------------------------------------------
def test_hdg_with_zero_deviation_and_variation_is_a_true_heading():
    (reading,) = decode(parse_sentence(with_checksum("IIHDG,25.0,0,E,0.0,E")))
    assert (reading.quantity, reading.value, reading.talker) == ("hdg", 25.0, "II")
    (reading,) = decode(parse_sentence(with_checksum("IIHDG,25.0,0,E,3.5,W")))
    assert reading.value == pytest.approx(21.5)


def test_multiplexed_log_gives_one_fix_per_rmc_second(mux):
    """The IIRMC repeater (no date, one second late) neither duplicates fixes nor moves the clock; the HDG with
    variation 0.0 gives the heading; VHW, RSA, RPM reach the log."""
    path, own, lines = mux
    assert not any(ln[0].isdigit() for ln in lines)  # no line time stamps
    hdg = [ln for ln in lines if ln.startswith("$IIHDG")]
    assert hdg[0].startswith("$IIHDG,45.0,0.0,E,0.0,E*")  # variation 0.0 written, as the user's log has it
    log, rep = read_nmea(path)
    assert len(log) == len(own) and log["time"].is_monotonic_increasing and not log["time"].duplicated().any()
    np.testing.assert_allclose(log["lat"], own["lat"], atol=1e-7)
    np.testing.assert_allclose(log["hdg"], own["hdg"], atol=0.06)
    np.testing.assert_allclose(log["rudder"], own["rudder"], atol=0.06)
    assert rep.sources == {
        "clock": "GP",
        "pos": "GP",
        "vel": "GP",
        "hdg": "II",
        "rot": "II",
        "stw": "II",
        "rudder": "II",
        "rpm": "II/S1",
    }
    assert rep.dropped["unused_source/pos/II"] == len(own) - 1 and rep.dropped["ignored_vdm"] > 0
    assert any("pos: talker GP" in n and "not used: II" in n for n in rep.notes)
    assert any(f"{TARGET} (TARGET)" in n for n in rep.notes)  # the AIS vessels of the stream are listed
    states = log_to_states(log, {"dt": 1.0})
    assert states.attrs["report"]["counts"]["duplicate_time"] == 0
    np.testing.assert_allclose(states["delta"], np.radians(own["rudder"]), atol=2e-3)
    np.testing.assert_allclose(states["n"], own["rpm"] / 60.0, atol=2e-3)
    np.testing.assert_allclose(states["stw"], own["sog"] * 1852 / 3600, atol=0.01)


def test_accepting_every_talker_reproduces_the_repeater_failure(mux):
    """The behaviour the user met: with every talker accepted, the late IIRMC repeater (no date) drags the clock
    back each second, so its copies become fixes dated a second late and the real fixes go stale."""

    class EveryTalker(NmeaAssembler):
        def accept(self, reading):
            return True

    path, own, lines = mux
    old = EveryTalker()
    fixes = list(old.feed_many(lines))
    assert old.counts["stale"] > len(own) // 2  # the GPRMC fixes: heading stamped on the dragged-back clock
    gp_times = (pd.to_datetime(own["time"]) - pd.Timestamp(0, tz="UTC")).dt.total_seconds().to_numpy()
    late = np.isin(np.array([f.time for f in fixes]) + 1.0, gp_times).mean()
    assert late > 0.9  # dated one second behind the GPRMC clock: the repeater's copies
    new = NmeaAssembler()  # the first-come rule of the stream: the same fixes as the batch survey
    assert [f.time for f in new.feed_many(lines)] == list(gp_times) and new.counts["stale"] == 0


def test_ais_target_takes_the_clock_of_the_rmc_sentences(mux):
    path, own, _ = mux
    log, rep = read_ais_nmea(path, TARGET)
    assert rep.dropped.get("no_time", 0) == 0 and len(log) == 300  # every 3 s over 900 s
    t_own = pd.to_datetime(own["time"]).dt.tz_convert("UTC")
    assert set(log["time"]) <= set(t_own)  # dated by the GPRMC clock of the same stream
    assert (rep.vessel.length, rep.vessel.beam, rep.vessel.draught, rep.vessel.ship_type) == (
        100,
        16,
        6.5,
        70,
    )
    auto, arep = read_log({"path": str(path), "mmsi": TARGET})
    assert arep.reader == "ais_nmea" and len(auto) == 300


# -- formats and sources ---------------------------------------------------------------------------------------
def test_a_named_talker_that_stays_silent_hands_over(mux):
    _, own, lines = mux
    asm = NmeaAssembler(sources={"pos": "XX"}, source_timeout_s=10.0)
    fixes = list(asm.feed_many(lines))
    assert asm.counts["source_switch"] == 1 and asm.sources["pos"] == "GP"
    assert len(own) - 13 <= len(fixes) <= len(own) - 10  # the first ~10 s waited for XX


def test_detects_a_csv_by_its_header_with_units(tmp_path):
    own = kinematic_log(120)
    table = pd.DataFrame(
        {
            "Timestamp": own["time"].dt.strftime("%Y-%m-%dT%H:%M:%SZ"),
            "Latitude": own["lat"],
            "Longitude": own["lon"],
            "SOG [m/s]": own["sog"] * 1852 / 3600,
            "Course": own["cog"],
            "heading_rad": np.radians(own["hdg"]),
            "Rudder Angle": own["rudder"],
        }
    )
    path = tmp_path / "mine.csv"
    table.to_csv(path, index=False)
    log, rep = read_log({"path": str(path)})
    assert rep.reader == "table" and "table" in rep.notes[0]
    np.testing.assert_allclose(log["sog"], own["sog"], rtol=1e-9)
    np.testing.assert_allclose(log["hdg"], own["hdg"], atol=1e-9)
    assert "rudder" in log and "rpm" not in log


def test_voyage_dt_auto_from_the_fix_interval():
    from pine.voyage.frames import sample_time_of

    for step, want in ((10.3, 10.0), (1.0, 1.0), (0.24, 0.25), (0.21, 0.2), (4.6, 5.0)):
        assert (
            sample_time_of(
                pd.Series(
                    pd.Timestamp("2025-01-01", tz="UTC") + pd.to_timedelta(np.arange(50) * step, unit="s")
                )
            )
            == want
        )
    states = log_to_states(kinematic_log(600, dt=0.25), {"dt": "auto", "min_segment": 60})
    assert states.attrs["dt"] == 0.25 and np.allclose(np.diff(states["t"]), 0.25)


def _n2k_lines(log: pd.DataFrame, encoder) -> list[str]:
    """NMEA 2000 records of a voyage log written by the nmea2000 package's encoder (two GNSS sources)."""
    from nmea2000.message import NMEA2000Field, NMEA2000Message

    def msg(pgn, pid, src, ts, **fields):
        return NMEA2000Message(
            PGN=pgn, id=pid, source=src, priority=2, timestamp=ts,
            fields=[NMEA2000Field(id=k, value=v) for k, v in fields.items()],
        )  # fmt: skip

    out = []
    for k, row in enumerate(log.itertuples()):
        ts = row.time.to_pydatetime().replace(tzinfo=None)
        msgs = [
            msg(126992, "systemTime", 1, ts, date=ts.date(), time=ts.time()),
            msg(129025, "positionRapidUpdate", 1, ts, latitude=row.lat, longitude=row.lon),
            msg(129025, "positionRapidUpdate", 2, ts, latitude=row.lat + 1e-4, longitude=row.lon),
            msg(129026, "cogSogRapidUpdate", 1, ts, cogReference="True", cog=math.radians(row.cog), sog=row.sog * 1852 / 3600),
            msg(127251, "rateOfTurn", 3, ts, rate=math.radians(row.rot / 60.0)),
            msg(127245, "rudder", 4, ts, instance=0, position=math.radians(row.rudder)),
            msg(127488, "engineParametersRapidUpdate", 5, ts, instance=0, speed=row.rpm),
            msg(127250, "vesselHeading", 3, ts, heading=math.radians(row.hdg), deviation=0.0, variation=0.0, reference="Magnetic"),
        ]  # fmt: skip
        if k % 2:  # the second GNSS reports half as often: the first one is chosen
            msgs.pop(2)
        for m in msgs:
            line = encoder.encode(m)
            out += line if isinstance(line, list) else [line]
    return [ln.decode() if isinstance(ln, bytes) else ln for ln in out]


@pytest.mark.parametrize("fmt", ["basic_string", "can_frame_ascii", "n2k_ascii"])
def test_n2k_round_trip_through_the_nmea2000_package(fmt, tmp_path):
    """canboat plain (Actisense serial text), YDRAW and Actisense N2K ASCII lines written by the package's own
    encoders read back to the log; YDRAW's time of day gets its date, N2K ASCII its whole clock, from PGN 126992."""
    from nmea2000.encoder_formats import BasicStringEncoder, CanFrameAsciiEncoder, N2kAsciiEncoder

    own = kinematic_log(60)
    encoder = {
        "basic_string": BasicStringEncoder,
        "can_frame_ascii": CanFrameAsciiEncoder,
        "n2k_ascii": N2kAsciiEncoder,
    }[fmt]()
    path = tmp_path / f"log.{fmt}"
    path.write_text("\n".join(ln.strip() for ln in _n2k_lines(own, encoder)) + "\n")
    log, rep = read_log({"path": str(path)})
    assert rep.reader == "n2k" and rep.sources["pos"] == "1" and rep.dropped["unused_source/pos/2"] == 30
    assert len(log) >= len(own) - 1
    k = len(own) - len(log)
    np.testing.assert_allclose(log["lat"], own["lat"][k:], atol=1e-6)
    np.testing.assert_allclose(
        log["hdg"], own["hdg"][k:], atol=0.01
    )  # magnetic + zero deviation and variation
    np.testing.assert_allclose(log["rudder"], own["rudder"][k:], atol=0.01)
    np.testing.assert_allclose(log["rpm"], own["rpm"][k:], atol=0.3)


def test_n2k_figure8_sources_and_high_rate_rot(shared_voyage):
    path = shared_voyage / "canboat_furuno-130842-figure8-fast.raw"
    log, rep = read_n2k(path)
    assert rep.sources == {"pos": "25", "vel": "52", "hdg": "52/yaw", "rot": "27", "stw": "35"}
    assert rep.dropped["unused_source/pos/52"] == 1786 and rep.dropped["unused_source/rot/52"] == 3571
    assert len(log) == 1429 and log["stw"].notna().mean() > 0.9
    dt = log["time"].diff().dt.total_seconds().dropna()
    assert 0.2 < np.median(dt) < 0.3  # the COG/SOG rate of the chosen device: 4 Hz
    assert log["rot"].abs().max() == pytest.approx(130, abs=15)  # deg/min, ROT of the 20 Hz gyro averaged


# -- ship from the log -----------------------------------------------------------------------------------------
def test_ship_from_ais_static_data_and_from_speed_alone():
    from pine.voyage.vessel import VesselInfo, ship_from_log

    sog = np.full(100, 12.0)
    ship, notes, params = ship_from_log(
        VesselInfo(1, "TANKER ONE", 80, 250.0, 44.0, None, "AIS type 5"), sog, source="log.nmea"
    )
    assert (ship.L, ship.B, ship.C_b) == (250.0, 44.0, 0.8) and ship.d == pytest.approx(44.0 / 2.8)
    assert ship.m == pytest.approx(1025 * 0.8 * 250 * 44 * 44 / 2.8) and ship.name == "tanker_one"
    assert any("d = B / 2.8" in n and "ASSUMED" in n for n in notes) and params["ship_from_log.C_b"] == 0.8
    guessed, notes, _ = ship_from_log(None, sog, source="log.nmea")
    assert guessed.L == pytest.approx((12 * 1852 / 3600) ** 2 / (0.25**2 * 9.81))
    assert "GUESSED" in notes[0] and "ship=<option>" in notes[0]


# -- windows and bad input -------------------------------------------------------------------------------------
def test_a_physics_window_longer_than_a_piece_is_shortened_or_the_piece_dropped(compose):
    """The user's `ValueError: savgol window 201 is longer than the signal (164 samples)`: now counted."""
    from pine.ship import Ship
    from pine.voyage.prepare import fit_windows

    cfg = compose("voyage", ["data=auto", "data.path=x.nmea", "physics.window=201", "physics.window_s=null"])
    piece = lambda n: pd.DataFrame({"u": np.full(n, 5.0), "v": 0.0})  # noqa: E731
    ship = Ship(name="s", L=50.0, m=1e6, I_zz=1e8, U0_kn=10.0)
    metrics, notes = {}, []
    kept = fit_windows(cfg, ship, 1.0, piece(150), [piece(164), piece(90), piece(400)], "log", metrics, notes)
    assert cfg.physics.window == 149 and metrics["physics/window_shortened_from"] == 201
    assert len(kept) == 2 and metrics["split/dropped/short_for_physics_window"] == 1


def _stage_line(compose, tracking_overrides, tmp_path, capsys, overrides) -> str:
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    cfg = compose("voyage", [*tracking_overrides, "figures=false", "trainer.epochs=20", *overrides])
    with pytest.raises(SystemExit) as exc:
        run_stage(stage_named("voyage"), cfg, tmp_path / "run")
    assert exc.value.code == 2
    err = capsys.readouterr().err
    said = [ln for ln in err.splitlines() if ln.startswith("pine voyage: ")]
    assert len(said) == 1 and "Traceback" not in err
    return said[0]


def test_bad_input_is_one_line_and_exit_2(compose, tracking_overrides, tmp_path, capsys, mux):
    """Through the stage wrapper: a file in no known format; a multi-vessel file without data.mmsi lists them."""
    from pyais.encode import encode_dict

    junk = tmp_path / "junk.bin"
    junk.write_bytes(b"\x00\x01binary\x00" * 50)
    line = _stage_line(compose, tracking_overrides, tmp_path, capsys, ["data=auto", f"data.path={junk}"])
    assert "junk.bin" in line and "no known format" in line
    ais = tmp_path / "ais.nmea"
    other = encode_dict({"type": 1, "mmsi": 111111111, "lat": 37.0, "lon": 126.0, "speed": 5.0, "course": 10.0}, talker_id="AI", sentence_type="VDM")  # fmt: skip
    ais.write_text("\n".join([*(ln for ln in mux[2] if ln.startswith("!")), *other]) + "\n")
    with pytest.raises(VoyageInputError) as exc:
        read_log({"path": str(ais)})
    line = str(exc.value)
    assert "ais.nmea" in line and "holds 2 vessels: set data.mmsi" in line
    assert f"{TARGET} (TARGET): 300 reports" in line and "111111111: 1 reports" in line


def test_dma_file_of_two_vessels_lists_them(shared_voyage, tmp_path):
    raw = pd.read_csv(shared_voyage / "dma_ais_ferry_ANE_LAESOE_2022-10-15.csv", dtype=str)
    other = raw.head(40).assign(MMSI="211000001", Name="OTHER")
    path = tmp_path / "two.csv"
    pd.concat([raw, other]).to_csv(path, index=False)
    with pytest.raises(
        VoyageInputError,
        match=r"two.csv.*holds 2 vessels.*219000734 \(ANE LAESOE\): 735 reports; 211000001 \(OTHER\): 40",
    ):
        read_log({"path": str(path)})
    log, rep = read_log({"path": str(path), "mmsi": 211000001})
    assert len(log) == 40 and rep.dropped["other_mmsi"] == 735 and rep.vessel.name == "OTHER"


def test_bad_logs_name_the_file_and_the_cause(compose, tmp_path, mux):
    """Input errors (one line and exit 2 at the stage wrapper): not a log, no heading, shorter than the model."""
    from pine.errors import InputError
    from pine.voyage.prepare import prepare_voyage

    cases = {
        "notes.txt": (["hello", "this is not a log"], "no known format"),
        "no_heading.nmea": ([ln for ln in mux[2] if ln.startswith("$GPRMC")], "no heading"),
        "short.nmea": (mux[2][:400], "too short for the model"),
        "shortish.nmea": (mux[2][:1500], "the model needs more"),
    }
    for name, (lines, cause) in cases.items():
        path = tmp_path / name
        path.write_text("\n".join(lines) + "\n")
        with pytest.raises(InputError, match=f"{name}.*{cause}"):
            prepare_voyage(compose("voyage", ["data=auto", f"data.path={path}"]))


def test_cli_reads_data_path_without_a_data_config():
    from pine.cli import _expand_path_shorthand, refusal

    assert _expand_path_shorthand("voyage", ["data.path=x.nmea"]) == ["data=auto", "data.path=x.nmea"]
    assert _expand_path_shorthand("voyage", ["data=../logs/x.raw", "data.mmsi=1"]) == [
        "data=auto",
        "data.path=../logs/x.raw",
        "data.mmsi=1",
    ]
    assert _expand_path_shorthand("voyage", ["data=ferry_ais", "data.path=y.csv"])[0] == "data=ferry_ais"
    assert refusal(["voyage", "data.path=x.nmea", "data.mmsi=219000734", "ship=kvlcc2"]) is None


def test_replay_writes_a_multiplexed_log(tmp_path):
    from pine.deploy.replay import main

    own = kinematic_log(120)
    own.to_parquet(tmp_path / "own.parquet")
    target = kinematic_log(120)
    target.to_parquet(tmp_path / "target.parquet")
    out = tmp_path / "mux.nmea"
    argv = [str(tmp_path / "own.parquet"), "--nmea", str(out), "--multiplex", "--ais-target", str(tmp_path / "target.parquet"), "--ais-mmsi", "123456789"]  # fmt: skip
    assert main(argv) == 0
    text = out.read_text().splitlines()
    assert (
        sum(ln.startswith("$GPRMC") for ln in text) == 120
        and sum(ln.startswith("$IIRMC") for ln in text) == 119
    )
    assert sum(ln.startswith("!AIVDM") for ln in text) == 12
    log, rep = read_log({"path": str(out), "mmsi": 123456789})
    assert len(log) == 12


# -- end to end: pine voyage data.path=... without a data config ---------------------------------------------
@pytest.mark.slow
@pytest.mark.parametrize(
    "name,extra,reader",
    [
        ("dma_ais_ferry_ANE_LAESOE_2022-10-15.csv", [], "dma_ais"),
        ("openrvdas_NBP1406_s330-2014-08-01.nmea", [], "nmea"),
        ("canboat_furuno-130842-figure8-fast.raw", [], "n2k"),
        ("mux", [], "nmea"),
        ("mux", [f"data.mmsi={TARGET}"], "ais_nmea"),
    ],
)
def test_pine_voyage_on_any_log(name, extra, reader, compose, tracking_overrides, tmp_path, mux, request):
    from pine.cli import _expand_path_shorthand
    from pine.stages.report import reported
    from pine.stages.voyage import run_voyage

    run_voyage = reported(run_voyage)

    path = mux[0] if name == "mux" else request.getfixturevalue("shared_voyage") / name
    args = _expand_path_shorthand("voyage", [f"data.path={path}", *extra])
    cfg = compose(
        "voyage", [*args, *tracking_overrides, "figures=false", "trainer.epochs=60", "trainer.val_every=30"]
    )
    out = tmp_path / "run"
    metrics = run_voyage(cfg, out)
    notes = (out / "voyage_notes.txt").read_text()
    assert f"-> reader {reader}" in notes and "voyage.dt=auto" in notes and "train_fraction=0.5" in notes
    assert "ship from AIS static data" in notes or "SHIP UNKNOWN" in notes
    assert metrics["split/train_samples"] >= 100 and math.isfinite(metrics["val/loss"])
    saved = json.loads((out / "metrics.json").read_text())
    assert saved["ingest/kept"] > 0 and "transform/duplicate_time" in saved and saved["transform/dt_s"] > 0
    if reader == "nmea" and name == "mux":
        assert "pos: talker GP" in notes and "optional quantities read: ['stw', 'rudder', 'rpm']" in notes
