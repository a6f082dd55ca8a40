"""Issue 23 "Voyage logs as they are", the readers part: each problem measured on a log, reproduced on a small
synthetic log written by the project's own writers (pine.voyage.nmea.write) or the pyais / nmea2000 encoders."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from pine.errors import ConfigError, InputError, VoyageInputError
from pine.voyage import read_log
from pine.voyage.nmea import log_to_multiplexed, log_to_nmea

MMSI = 123456789


def own_log(n: int = 120, sog: float = 10.0, t0: str = "2025-05-17T12:00:00Z") -> pd.DataFrame:
    """A steady voyage log at ``sog`` kn, heading 45 +- 10 deg, near Busan."""
    t = np.arange(n, dtype=float)
    hdg = 45.0 + 10.0 * np.sin(2 * np.pi * t / 120.0)
    v = sog * 1852.0 / 3600.0
    north = np.cumsum(v * np.cos(np.radians(hdg)))
    east = np.cumsum(v * np.sin(np.radians(hdg)))
    return pd.DataFrame(
        {
            "time": pd.Timestamp(t0) + pd.to_timedelta(t, unit="s"),
            "lat": 35.0 + north / 111320.0,
            "lon": 129.0 + east / (111320.0 * math.cos(math.radians(35.0))),
            "sog": np.full(n, sog),
            "cog": hdg % 360.0,
            "hdg": hdg % 360.0,
            "rot": np.gradient(hdg, t) * 60.0,
        }
    )


def _write(path, lines) -> str:
    path.write_text("\n".join(lines) + "\n")
    return str(path)


# -- 4. every refusal names the file itself ----------------------------------------------------------------------
def test_ship_guess_refusal_names_the_file():
    from pine.voyage.vessel import ship_from_log

    with pytest.raises(VoyageInputError, match=r"^file /data/slow\.nmea: .*give ship="):
        ship_from_log(None, np.full(10, 0.5), 2.0, source="/data/slow.nmea")


def test_no_placeholder_file_names_in_voyage_messages():
    from pathlib import Path

    import pine.voyage

    root = Path(pine.voyage.__file__).parent
    hits = [
        f"{p.relative_to(root)}:{i}"
        for p in root.rglob("*.py")
        for i, line in enumerate(p.read_text().splitlines(), 1)
        if '"<log>"' in line or "'<log>'" in line
    ]
    assert hits == []


# -- 5. the checks that need no ship come before the ship guess ----------------------------------------------------
def test_a_log_below_min_speed_says_so_before_asking_for_a_ship(compose, tmp_path):
    from pine.voyage.prepare import prepare_voyage

    path = _write(tmp_path / "slow.nmea", log_to_nmea(own_log(900, sog=1.0)))
    with pytest.raises(InputError) as exc:
        prepare_voyage(compose("voyage", ["data=auto", f"data.path={path}"]))
    line = str(exc.value)
    assert "slow.nmea" in line and "min_speed_kn" in line and "ship=" not in line


# -- NMEA 2000 logs written by the nmea2000 package's own encoder ------------------------------------------------
def n2k_record(pgn: int, pid: str, src: int, ts, **fields):
    from nmea2000.message import NMEA2000Field, NMEA2000Message

    return NMEA2000Message(
        PGN=pgn, id=pid, source=src, priority=2, timestamp=ts,
        fields=[NMEA2000Field(id=k, value=v) for k, v in fields.items()],
    )  # fmt: skip


def n2k_file(path, records) -> str:
    """A canboat plain text log (Actisense's text) of ``records``."""
    from nmea2000.encoder_formats import BasicStringEncoder

    enc, out = BasicStringEncoder(), []
    for m in records:
        line = enc.encode(m)
        out += line if isinstance(line, list) else [line]
    return _write(path, [(ln.decode() if isinstance(ln, bytes) else ln).strip() for ln in out])


def own_n2k(log: pd.DataFrame, heading=True, extra=None) -> list:
    """Per fix of ``log``: position (source 1), COG/SOG (1), heading (127250 true, source 3) and ``extra(row, ts)``."""
    out = []
    for row in log.itertuples():
        ts = row.time.to_pydatetime().replace(tzinfo=None)
        out += [
            n2k_record(129025, "positionRapidUpdate", 1, ts, latitude=row.lat, longitude=row.lon),
            n2k_record(129026, "cogSogRapidUpdate", 1, ts, cogReference="True", cog=math.radians(row.cog), sog=row.sog * 1852 / 3600),
        ]  # fmt: skip
        if heading:
            out.append(
                n2k_record(127250, "vesselHeading", 3, ts, heading=math.radians(row.hdg), reference="True")
            )
        out += extra(row, ts) if extra else []
    return out


# -- 6. names for people, no 13/None -------------------------------------------------------------------------------
def test_detected_format_and_sources_read_for_people(tmp_path):
    own = own_log(30)

    def rudder(row, ts):  # no instance field: the device sends "not available"
        return [n2k_record(127245, "rudder", 13, ts, position=math.radians(5.0))]

    path = n2k_file(tmp_path / "rudder.raw", own_n2k(own, extra=rudder))
    log, rep = read_log({"path": path})
    assert "NMEA 2000, canboat plain text" in rep.notes[0] and "basic_string" not in " ".join(rep.notes)
    assert rep.sources["rudder"] == "13" and "None" not in " ".join(rep.notes)
    assert log["rudder"].dropna().to_numpy() == pytest.approx(5.0, abs=0.01)


# -- 7. Vessel Heading before the attitude yaw, by meaning -------------------------------------------------------
def test_vessel_heading_is_preferred_to_the_attitude_yaw_of_the_same_device(tmp_path):
    own = own_log(30)

    def yaw_first(row, ts):  # the attitude yaw (off by 3 deg) before, and twice as often as, Vessel Heading
        yaw = n2k_record(127257, "attitude", 3, ts, yaw=math.radians(row.hdg + 3.0), pitch=0.0, roll=0.0)
        return [yaw, yaw]

    records = own_n2k(own, heading=False, extra=yaw_first)
    for k, row in enumerate(own.itertuples()):  # 127250 after the yaw of each fix
        ts = row.time.to_pydatetime().replace(tzinfo=None)
        records.insert(4 * k + 4 + k, n2k_record(127250, "vesselHeading", 3, ts, heading=math.radians(row.hdg), reference="True"))  # fmt: skip
    log, rep = read_log({"path": n2k_file(tmp_path / "yaw.raw", records)})
    assert rep.sources["hdg"] == "3"
    np.testing.assert_allclose(log["hdg"], own["hdg"][-len(log) :], atol=0.01)


# -- 1. data.mmsi honoured by every reader that can hold AIS, refused by the others ------------------------------
def _ais(mmsi: int, row, sentence_type: str = "VDM") -> str:
    from pyais.encode import encode_dict

    report = {
        "type": 1, "mmsi": mmsi, "lat": float(row.lat), "lon": float(row.lon), "speed": round(float(row.sog), 1),
        "course": round(float(row.cog), 1), "heading": int(round(row.hdg)) % 360, "second": int(row.time.second),
    }  # fmt: skip
    return encode_dict(report, talker_id="AI", sentence_type=sentence_type)[0]


def test_mmsi_on_a_log_without_ais_is_refused_naming_the_file_and_the_mmsi(tmp_path):
    path = _write(tmp_path / "own.nmea", log_to_nmea(own_log(60)))
    with pytest.raises(VoyageInputError, match=rf"own\.nmea.*{MMSI}"):
        read_log({"path": path, "mmsi": MMSI})
    with pytest.raises(VoyageInputError, match=rf"own\.nmea.*{MMSI}"):
        read_log({"path": path, "reader": "nmea", "mmsi": MMSI})


def test_mmsi_reads_the_ais_target_of_a_multiplexed_log_whatever_the_reader(tmp_path):
    own, target = own_log(300), own_log(300, t0="2030-01-01T00:00:00Z")
    target["lat"] += 0.05
    path = _write(tmp_path / "mux.nmea", log_to_multiplexed(own, target, MMSI, ais_interval_s=3.0))
    for reader in ("auto", "nmea"):
        log, rep = read_log({"path": path, "reader": reader, "mmsi": MMSI})
        assert rep.reader == "ais_nmea" and rep.vessel.mmsi == MMSI
        assert log["lat"].min() > own["lat"].max() + 0.04  # the target, not the own ship


def test_mmsi_on_a_table_without_an_mmsi_column_is_refused(tmp_path):
    path = tmp_path / "own.csv"
    own_log(20).to_csv(path, index=False)
    with pytest.raises(VoyageInputError, match=rf"own\.csv.*data\.mmsi={MMSI}.*no MMSI column"):
        read_log({"path": str(path), "mmsi": MMSI})


def _class_a(mmsi: int, row, ts):
    return n2k_record(
        129038, "aisClassAPositionReport", 40, ts, messageId=1, repeatIndicator="Initial", userId=mmsi,
        longitude=float(row.lon), latitude=float(row.lat) + 0.05, positionAccuracy="High", raim="not in use",
        timeStamp=ts.second, cog=math.radians(row.cog), sog=row.sog * 1852 / 3600,
        communicationState=b"\x00\x00\x00", aisTransceiverInformation="Channel A VDL reception",
        heading=math.radians(row.hdg), rateOfTurn=math.radians(row.rot / 60.0), navStatus="Under way using engine",
    )  # fmt: skip


def test_mmsi_reads_the_class_a_reports_of_an_n2k_log(tmp_path):
    own = own_log(60)
    static = n2k_record(
        129794, "aisClassAStaticAndVoyageRelatedData", 40, own["time"][0].to_pydatetime().replace(tzinfo=None),
        userId=MMSI, name="TARGET", typeOfShip=70, length=80.0, beam=12.0, draft=4.5,
        positionReferenceFromBow=50.0, positionReferenceFromStarboard=6.0,
    )  # fmt: skip
    path = n2k_file(
        tmp_path / "ais.raw", [static, *own_n2k(own, extra=lambda row, ts: [_class_a(MMSI, row, ts)])]
    )
    log, rep = read_log({"path": path, "mmsi": MMSI})
    assert len(log) == len(own) and rep.vessel.mmsi == MMSI
    np.testing.assert_allclose(log["lat"], own["lat"] + 0.05, atol=1e-6)
    np.testing.assert_allclose(log["sog"], own["sog"], atol=0.05)
    np.testing.assert_allclose(log["hdg"], own["hdg"], atol=0.05)
    assert (rep.vessel.name, rep.vessel.length, rep.vessel.beam, rep.vessel.draught) == (
        "TARGET",
        80.0,
        12.0,
        4.5,
    )
    own_read, own_rep = read_log({"path": path})  # without data.mmsi: the own ship, the target noted
    np.testing.assert_allclose(own_read["lat"], own["lat"][-len(own_read) :], atol=1e-6)
    assert any(f"{MMSI}" in n and "data.mmsi" in n for n in own_rep.notes)
    with pytest.raises(VoyageInputError, match=rf"ais\.raw.*MMSI 987654321.*{MMSI}"):
        read_log({"path": path, "mmsi": 987654321})


# -- 2. !AIVDO is the own ship -------------------------------------------------------------------------------------
def test_aivdo_is_the_own_ship_of_a_bridge_ais_log(tmp_path):
    own, others = own_log(60), [own_log(60, t0="2030-01-01T00:00:00Z") for _ in range(3)]
    lines = []
    for k, row in enumerate(own.itertuples()):
        stamp = row.time.strftime("%Y-%m-%dT%H:%M:%S.%fZ")
        lines.append(f"{stamp} {_ais(MMSI, row, 'VDO')}")
        lines += [f"{stamp} {_ais(200000001 + j, o.iloc[k])}" for j, o in enumerate(others)]
    log, rep = read_log({"path": _write(tmp_path / "bridge.nmea", lines)})
    assert rep.vessel.mmsi == MMSI and len(log) == len(own)
    assert any("AIVDO" in n and str(MMSI) in n for n in rep.notes)
    log, rep = read_log({"path": str(tmp_path / "bridge.nmea"), "mmsi": 200000002})  # a target on request
    assert rep.vessel.mmsi == 200000002


# -- 3. a magnetic heading without variation: the declination ------------------------------------------------------
def _magnetic_log(own: pd.DataFrame, declination_deg: np.ndarray, rmc_variation: str = "") -> list[str]:
    """RMC (with ``rmc_variation`` as 'value,E|W' or empty) and HDG without variation (magnetic = true - D)."""
    import pynmea2

    lines = []
    for rmc, row, d in zip(
        (ln for ln in log_to_nmea(own) if ln.startswith("$GPRMC")), own.itertuples(), declination_deg
    ):
        fields = rmc.split("*")[0].split(",")[1:]
        if rmc_variation:
            fields[9:11] = rmc_variation.split(",")
        lines.append(pynmea2.RMC("GP", "RMC", fields).render())
        lines.append(pynmea2.HDG("II", "HDG", [f"{(row.hdg - d) % 360.0:.2f}", "", "", "", ""]).render())
    return lines  # fmt: skip


def test_hdg_without_variation_takes_the_igrf_declination_or_the_number_given(tmp_path):
    from pine.voyage.declination import declination_deg

    own = own_log(60)
    d = declination_deg(own["lat"], own["lon"], own["time"][0].to_pydatetime())  # about -8.3 deg off Busan
    path = _write(tmp_path / "hdg.nmea", _magnetic_log(own, d))
    log, rep = read_log({"path": path})
    np.testing.assert_allclose(log["hdg"], own["hdg"], atol=0.05)
    note = next(n for n in rep.notes if "IGRF" in n)
    assert "60 magnetic headings" in note and f"{d.min():+.2f}" in note
    log, rep = read_log({"path": path, "declination": 0})  # a number: that declination
    np.testing.assert_allclose(log["hdg"], (own["hdg"] - d) % 360.0, atol=0.05)
    assert any("data.declination=0 deg" in n for n in rep.notes)
    with pytest.raises(ConfigError, match=r"data\.declination='west'"):
        read_log({"path": path, "declination": "west"})


def test_the_rmc_variation_present_wins_over_the_declination(tmp_path):
    own = own_log(30)
    path = _write(tmp_path / "rmcvar.nmea", _magnetic_log(own, np.full(len(own), -3.0), "3.0,W"))
    log, rep = read_log({"path": path})
    np.testing.assert_allclose(log["hdg"], own["hdg"], atol=0.05)
    assert rep.repaired["magnetic_heading_rmc_variation"] == 30 and not any("IGRF" in n for n in rep.notes)


def test_n2k_magnetic_heading_without_variation_takes_the_igrf_declination(tmp_path):
    from pine.voyage.declination import declination_deg

    own = own_log(30)
    d = declination_deg(own["lat"], own["lon"], own["time"][0].to_pydatetime())

    def magnetic(row, ts):
        heading = math.radians((row.hdg - d[row.Index]) % 360.0)
        return [n2k_record(127250, "vesselHeading", 3, ts, heading=heading, reference="Magnetic")]

    log, rep = read_log({"path": n2k_file(tmp_path / "mag.raw", own_n2k(own, heading=False, extra=magnetic))})
    np.testing.assert_allclose(log["hdg"], own["hdg"][-len(log) :], atol=0.05)
    assert any("IGRF" in n for n in rep.notes)


# -- 9. apparent wind carried into the log and the states --------------------------------------------------------
def test_apparent_wind_of_mwv_reaches_the_log_and_the_states_in_si(tmp_path):
    import pynmea2

    from pine.voyage import log_to_states

    own = own_log(120)
    lines = []
    for line in log_to_nmea(own):
        lines.append(line)
        if line.startswith("$HEHDT"):  # apparent wind 30 deg off the port bow at 12 kn; a true wind too
            lines.append(pynmea2.MWV("WI", "MWV", ["330.0", "R", "12.0", "N", "A"]).render())
            lines.append(pynmea2.MWV("WI", "MWV", ["10.0", "T", "3.0", "M", "A"]).render())
    log, rep = read_log({"path": _write(tmp_path / "wind.nmea", lines)})
    # each fix completes on its HDT, before its MWV: the first fix has no wind yet, the others the last one
    assert log["awa"].iloc[1:].to_numpy() == pytest.approx(-30.0) and log["aws"].iloc[
        1:
    ].to_numpy() == pytest.approx(12.0)
    states = log_to_states(log, {"dt": 1.0, "min_segment": 0.0})
    assert (
        states["awa"].dropna().to_numpy() == pytest.approx(math.radians(-30.0))
        and len(states["awa"].dropna()) > 100
    )
    assert states["aws"].dropna().to_numpy() == pytest.approx(12.0 * 1852 / 3600)
    assert rep.dropped["ignored_mwv_true_wind"] == len(own)


def test_apparent_wind_of_n2k_130306_reaches_the_log(tmp_path):
    own = own_log(30)

    def wind(row, ts):
        return [n2k_record(130306, "windData", 7, ts, windSpeed=6.0, windAngle=math.radians(200.0), reference="Apparent")]  # fmt: skip

    log, rep = read_log({"path": n2k_file(tmp_path / "wind.raw", own_n2k(own, extra=wind))})
    assert rep.sources["awa"] == "7"
    assert log["awa"].dropna().to_numpy() == pytest.approx(-160.0, abs=0.01)
    assert log["aws"].dropna().to_numpy() == pytest.approx(6.0 * 3600 / 1852, abs=0.01)


# -- 8. ship.L alone is enough; the guess says how uncertain it is ----------------------------------------------
def test_a_given_length_alone_scales_the_rest_of_the_guessed_ship():
    from pine.voyage.vessel import ship_from_log

    ship, notes, params = ship_from_log(None, np.full(50, 10.0), 2.0, source="own.nmea", given={"L": 40.0})
    assert (ship.L, ship.B, ship.d) == pytest.approx((40.0, 8.0, 8.0 / 3.0))
    assert ship.m == pytest.approx(1025 * 0.6 * 40.0 * 8.0 * 8.0 / 3.0)
    text = "\n".join(notes)
    assert (
        "L = 40 m GIVEN" in text and "GUESSED, scaled from the given L" in text and "SHIP UNKNOWN" not in text
    )
    assert (
        params["ship_from_log.source"] == "ship.L given"
        and 0.3 < params["ship_from_log.m_rel_uncertainty"] < 1
    )
    _, guessed_notes, guessed = ship_from_log(None, np.full(50, 10.0), 2.0, source="own.nmea")
    assert guessed["ship_from_log.m_rel_uncertainty"] > params["ship_from_log.m_rel_uncertainty"]
    assert any(n.startswith("uncertainty: L could be") for n in guessed_notes)
    with pytest.raises(ConfigError, match=r"ship\.mass.*own\.nmea"):
        ship_from_log(None, np.full(50, 10.0), 2.0, source="own.nmea", given={"mass": 1e6})


def test_ship_L_on_the_command_line_without_a_ship_config(compose):
    from pine.cli import _expand_path_shorthand

    args = _expand_path_shorthand("voyage", ["data.path=x.nmea", "ship.L=40", "ship.d=2.5"])
    assert args == ["data=auto", "data.path=x.nmea", "+voyage.ship_given.L=40", "+voyage.ship_given.d=2.5"]
    assert compose("voyage", args).voyage.ship_given == {"L": 40, "d": 2.5}
    assert _expand_path_shorthand("voyage", ["data.path=x.nmea", "ship=kass", "ship.L=40"])[-1] == "ship.L=40"


def test_the_stream_parses_a_magnetic_heading_as_the_batch_reader_does(tmp_path, compose):
    """pine estimate's parser takes the batch reader's options (one schema, NmeaOptions): a log of HDG without
    variation streams the same true headings that `pine voyage` reads, not none."""
    from pine.config import plain
    from pine.voyage.declination import declination_deg
    from pine.voyage.nmea import NmeaAssembler

    own = own_log(30)
    d = declination_deg(own["lat"], own["lon"], own["time"][0].to_pydatetime())
    path = _write(tmp_path / "hdg.nmea", _magnetic_log(own, d))
    batch, _ = read_log({"path": path})
    stream = NmeaAssembler(**plain(compose("estimate", ["model_uri=m"]).nmea))
    fixes = list(stream.feed_many(Path(path).read_text().splitlines()))
    assert len(fixes) == len(batch)
    np.testing.assert_allclose([f.hdg for f in fixes], batch["hdg"], atol=1e-9)
