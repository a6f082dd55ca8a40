"""A voyage log -> NMEA 0183 lines: RMC/ROT/HDT per fix, or a VDR's multiplexed stream with AIS in it."""

from __future__ import annotations

import math

import pynmea2


def _ddmm(value: float, width: int) -> str:
    a = abs(float(value))
    deg = int(a)
    minutes = (a - deg) * 60.0
    if minutes >= 59.9999995:  # rounding would print 60.000000
        deg, minutes = deg + 1, 0.0
    return f"{deg:0{width}d}{minutes:09.6f}"


def log_to_nmea(log, talker: str = "GP", heading_talker: str = "HE") -> list[str]:
    """NMEA 0183 lines of a voyage log (time UTC, lat, lon [deg], sog [kn], cog, hdg [deg], rot [deg/min]):
    per fix RMC, ROT (where ``rot`` is finite), RSA and RPM (where the log has a finite ``rudder`` [deg] / ``rpm``
    [rev/min], to 0.1) and HDT, rendered with checksums by pynmea2. :class:`NmeaAssembler` reads them back to one
    fix per row (positions to 1e-8 deg, speeds and angles to 0.01)."""
    import numpy as np
    import pandas as pd

    times = pd.to_datetime(log["time"], utc=True)
    nan = np.full(len(log), np.nan)
    rot, rudder, rpm = (log[c].to_numpy(float) if c in log.columns else nan for c in ("rot", "rudder", "rpm"))
    lines = []
    for ts, lat, lon, sog, cog, hdg, r, rud, rev in zip(
        times,
        log["lat"].to_numpy(float),
        log["lon"].to_numpy(float),
        log["sog"].to_numpy(float),
        log["cog"].to_numpy(float),
        log["hdg"].to_numpy(float),
        rot,
        rudder,
        rpm,
    ):
        hms = f"{ts.hour:02d}{ts.minute:02d}{ts.second:02d}.{ts.microsecond // 10000:02d}"
        dmy = f"{ts.day:02d}{ts.month:02d}{ts.year % 100:02d}"
        rmc = [hms, "A", _ddmm(lat, 2), "N" if lat >= 0 else "S", _ddmm(lon, 3), "E" if lon >= 0 else "W"]
        rmc += [f"{sog:.2f}", f"{cog % 360.0:.2f}", dmy, "", "", "A"]
        lines.append(pynmea2.RMC(talker, "RMC", rmc).render())
        if math.isfinite(r):
            lines.append(pynmea2.ROT(heading_talker, "ROT", [f"{r:.2f}", "A"]).render())
        if math.isfinite(rud):
            lines.append(pynmea2.RSA("II", "RSA", [f"{rud:.1f}", "A", "", ""]).render())
        if math.isfinite(rev):
            lines.append(pynmea2.RPM("II", "RPM", ["S", "1", f"{rev:.1f}", "", "A"]).render())
        lines.append(pynmea2.HDT(heading_talker, "HDT", [f"{hdg % 360.0:.2f}", "T"]).render())
    return lines


def _hms(ts) -> str:
    return f"{ts.hour:02d}{ts.minute:02d}{ts.second:02d}.{ts.microsecond // 10000:02d}"


def _rmc_fields(ts, lat, lon, sog, cog, dated: bool) -> list[str]:
    dmy = f"{ts.day:02d}{ts.month:02d}{ts.year % 100:02d}" if dated else ""
    return [
        _hms(ts),
        "A",
        _ddmm(lat, 2),
        "N" if lat >= 0 else "S",
        _ddmm(lon, 3),
        "E" if lon >= 0 else "W",
        f"{sog:.2f}",
        f"{cog % 360.0:.2f}",
        dmy,
        "",
        "",
        "A",
    ]


def _signed_field(value: float) -> list[str]:
    return [f"{abs(value):.1f}", "E" if value >= 0 else "W"]


def _ais_lines(report: dict, sentence_type: str = "VDM") -> list[str]:
    from pyais.encode import encode_dict

    return encode_dict(report, talker_id="AI", sentence_type=sentence_type, radio_channel="A")


def log_to_multiplexed(
    log,
    target=None,
    target_mmsi: int = 219000734,
    target_static: dict | None = None,
    ais_interval_s: float = 10.0,
    static_interval_s: float = 360.0,
    variation_deg: float = 0.0,
    deviation_deg: float = 0.0,
    repeater_lag: int = 1,
) -> list[str]:
    """A multiplexed NMEA 0183 stream of a voyage log as a VDR or an OpenCPN recording writes it: no line time
    stamps, the clock only in the RMC sentences. Per fix of ``log``: ``$IIHDG`` (magnetic heading = true -
    ``deviation_deg`` - ``variation_deg``, both written even when zero), ``$IIROT`` (where ``rot`` is finite),
    ``$IIVHW`` (the log's ``stw`` [kn], else its SOG), ``$IIRSA`` / ``$IIRPM`` when the log has ``rudder`` [deg] /
    ``rpm`` [rev/min], ``$GPRMC`` (with the date; the fix completes on it), then ``$IIRMC`` without a date
    repeating the fix ``repeater_lag`` rows earlier and the ``$IIHDG`` again (a delayed repeater on a second
    talker: read with every talker accepted, it makes a second fix per second dated one second late).

    ``target``: a second voyage log, re-timed to start with ``log``: its position reports (AIS type 1, encoded by
    pyais) as ``!AIVDM`` every ``ais_interval_s`` of the stream and its static data (type 5, two fragments:
    ``target_static`` with shipname, ship_type, to_bow, to_stern, to_port, to_starboard, draught) every
    ``static_interval_s``. The AIS message carries only the UTC second: a reader dates it with the stream's clock.
    """
    import numpy as np
    import pandas as pd

    times = pd.to_datetime(log["time"], utc=True)
    cols = {c: log[c].to_numpy(float) for c in ("lat", "lon", "sog", "cog", "hdg")}
    opt = {c: (log[c].to_numpy(float) if c in log.columns else None) for c in ("rot", "stw", "rudder", "rpm")}
    tgt = None
    if target is not None and len(target):
        ttimes = pd.to_datetime(target["time"], utc=True)
        t_rel = (ttimes - ttimes.iloc[0]).dt.total_seconds().to_numpy()
        tgt = {c: target[c].to_numpy(float) for c in ("lat", "lon", "sog", "cog", "hdg")}
        tgt["t"] = t_rel
    t0 = times.iloc[0]
    next_ais, next_static = 0.0, 0.0
    lines: list[str] = []
    for i, ts in enumerate(times):
        lat, lon, sog, cog, hdg = (cols[c][i] for c in ("lat", "lon", "sog", "cog", "hdg"))
        magnetic = (hdg - deviation_deg - variation_deg) % 360.0
        hdg_fields = [f"{magnetic:.1f}", *_signed_field(deviation_deg), *_signed_field(variation_deg)]
        heading = pynmea2.HDG("II", "HDG", hdg_fields).render()
        lines.append(heading)
        if opt["rot"] is not None and math.isfinite(opt["rot"][i]):
            lines.append(pynmea2.ROT("II", "ROT", [f"{opt['rot'][i]:.2f}", "A"]).render())
        stw = opt["stw"][i] if opt["stw"] is not None else sog
        if math.isfinite(stw):
            lines.append(pynmea2.VHW("II", "VHW", ["", "T", "", "M", f"{stw:.2f}", "N", "", "K"]).render())
        if opt["rudder"] is not None and math.isfinite(opt["rudder"][i]):
            lines.append(pynmea2.RSA("II", "RSA", [f"{opt['rudder'][i]:.1f}", "A", "", ""]).render())
        if opt["rpm"] is not None and math.isfinite(opt["rpm"][i]):
            lines.append(pynmea2.RPM("II", "RPM", ["S", "1", f"{opt['rpm'][i]:.1f}", "", "A"]).render())
        lines.append(pynmea2.RMC("GP", "RMC", _rmc_fields(ts, lat, lon, sog, cog, True)).render())
        j = i - repeater_lag
        if (
            j >= 0
        ):  # the repeater's late copy with its heading: a second fix, one second late, if every talker counted
            rep = _rmc_fields(
                times.iloc[j], cols["lat"][j], cols["lon"][j], cols["sog"][j], cols["cog"][j], False
            )
            lines += [pynmea2.RMC("II", "RMC", rep).render(), heading]
        elapsed = (ts - t0).total_seconds()
        if tgt is not None and elapsed >= next_ais and elapsed <= tgt["t"][-1]:
            k = int(np.searchsorted(tgt["t"], elapsed, side="right")) - 1
            report = {
                "type": 1,
                "mmsi": int(target_mmsi),
                "lat": float(tgt["lat"][k]),
                "lon": float(tgt["lon"][k]),
                "speed": float(round(tgt["sog"][k], 1)),
                "course": float(round(tgt["cog"][k] % 360.0, 1)),
                "heading": int(round(tgt["hdg"][k])) % 360,
                "second": int(ts.second),
                "status": 0,
            }
            lines += _ais_lines(report)
            next_ais = elapsed + ais_interval_s
        if tgt is not None and target_static and elapsed >= next_static:
            lines += _ais_lines({"type": 5, "mmsi": int(target_mmsi), "ais_version": 0, **target_static})
            next_static = elapsed + static_interval_s
    return lines
