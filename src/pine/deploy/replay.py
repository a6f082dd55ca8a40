"""NMEA for trying ``pine estimate``: turn a voyage log into NMEA 0183, or replay an NMEA file over UDP.

    python -m pine.deploy.replay outputs/synthetic_voyage/voyage_log.parquet --nmea voyage.nmea [--hours 1]
    python -m pine.deploy.replay voyage.nmea --udp 127.0.0.1:10110 [--speed 10]   # paced by the stream's time
    python -m pine.deploy.replay own_log --nmea mux.nmea --multiplex --ais-target ../shared/data/voyage/dma_ais_ferry_ANE_LAESOE_2022-10-15.csv

A voyage log is any log ``pine voyage`` reads (its format detected: a table with time, lat, lon, sog [kn], cog,
hdg [deg], rot [deg/min] as ``pine simulate-voyage`` writes, an AIS CSV, NMEA 0183 / 2000); the NMEA has RMC, ROT
and HDT per fix with checksums (:func:`pine.voyage.nmea.log_to_nmea`, read back by the same parser as ``pine
voyage`` and ``pine estimate``). ``--multiplex`` writes the stream a VDR or chart plotter records instead
(:func:`pine.voyage.nmea.log_to_multiplexed`): no line time stamps, the clock only in the RMC sentences, two
talkers (GPRMC and a delayed IIRMC without a date, IIHDG with variation 0.0, IIVHW) and, with ``--ais-target``,
the ``!AIVDM`` position and static reports (pyais) of that second log's vessel, re-timed to sail alongside.
"""

from __future__ import annotations

import argparse
import socket
import sys
from pathlib import Path

from pine.deploy.sources import file_lines
from pine.voyage.nmea.write import log_to_multiplexed, log_to_nmea
from pine.voyage.readers.dispatch import read_log


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        prog="python -m pine.deploy.replay",
        description=__doc__,
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    ap.add_argument("source", help="voyage log (.parquet/.csv) or NMEA file")
    ap.add_argument("--nmea", help="write the log as NMEA to this file ('-' = stdout)")
    ap.add_argument("--hours", type=float, default=None, help="only the first H hours of the log")
    ap.add_argument("--udp", help="send the NMEA file as UDP datagrams to HOST:PORT")
    ap.add_argument(
        "--speed",
        type=float,
        default=1.0,
        help="UDP replay speed factor (pace of the stream's own time stamps)",
    )
    ap.add_argument("--fast", action="store_true", help="UDP: no pacing")
    ap.add_argument(
        "--multiplex", action="store_true", help="write a multiplexed VDR-style stream (see above)"
    )
    ap.add_argument("--ais-target", help="--multiplex: a second voyage log whose vessel is sent as !AIVDM")
    ap.add_argument(
        "--ais-mmsi", type=int, default=None, help="its MMSI (default: the log's, else 219000734)"
    )
    ap.add_argument("--ais-interval", type=float, default=10.0, help="seconds between its position reports")
    args = ap.parse_args(argv)
    src = Path(args.source)
    if args.nmea:
        import pandas as pd

        log, _ = _read(src)
        if args.hours:
            log = log[log["time"] < log["time"].iloc[0] + pd.Timedelta(hours=args.hours)]
        if args.multiplex:
            target, mmsi, static = None, args.ais_mmsi, None
            if args.ais_target:
                target, report = _read(Path(args.ais_target))
                mmsi, static = _ais_identity(report.vessel, args.ais_mmsi)
            lines = log_to_multiplexed(log, target, mmsi or 219000734, static, args.ais_interval)
        else:
            lines = log_to_nmea(log)
        text = "\n".join(lines) + "\n"
        if args.nmea == "-":
            sys.stdout.write(text)
        else:
            Path(args.nmea).write_text(text, encoding="ascii")
            print(f"wrote {args.nmea}: {len(log)} fixes, {len(lines)} lines", file=sys.stderr)
        return 0
    if args.udp:
        host, port = args.udp.rsplit(":", 1)
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        n = 0
        for line in file_lines(src, pace="fast" if args.fast else "realtime", speed=args.speed):
            sock.sendto((line + "\r\n").encode("ascii", errors="replace"), (host, int(port)))
            n += 1
        sock.close()
        print(f"sent {n} lines to {args.udp}", file=sys.stderr)
        return 0
    ap.error("give --nmea FILE or --udp HOST:PORT")
    return 2


def _read(path: Path):
    """(voyage log, read report) of any log ``pine voyage`` reads, its format detected."""
    return read_log({"path": str(path.resolve()), "reader": "auto"})


def _ais_identity(vessel, mmsi: int | None) -> tuple[int | None, dict | None]:
    """(MMSI, AIS type 5 fields) of a target vessel from its log's static data (VesselInfo or None)."""
    if vessel is None:
        return mmsi, None
    static = {"shipname": (vessel.name or "")[:20], "ship_type": vessel.ship_type or 0}
    if vessel.length:
        static.update(
            to_bow=int(round(vessel.length / 2)),
            to_stern=int(round(vessel.length - round(vessel.length / 2))),
        )
    if vessel.beam:
        static.update(
            to_port=int(round(vessel.beam / 2)), to_starboard=int(round(vessel.beam - round(vessel.beam / 2)))
        )
    if vessel.draught:
        static["draught"] = float(vessel.draught)
    return mmsi or vessel.mmsi, static


if __name__ == "__main__":
    sys.exit(main())
