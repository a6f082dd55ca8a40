"""Voyage log readers: every format becomes one table, the *voyage log*.

Voyage log columns (one row per fix, in file order):

========  ======================  ==========================================
time      datetime64[ns, UTC]     time of the fix
lat, lon  float [deg]             WGS84 latitude (+N), longitude (+E)
sog       float [kn]              speed over ground
cog       float [deg]             course over ground, true, 0-360
hdg       float [deg]             heading, true, 0-360
rot       float [deg/min]         rate of turn (+ to starboard), NaN if absent
stw       float [kn]              speed through water (optional column)
rudder    float [deg]             rudder angle, + turns the bow to starboard (optional)
rpm       float [rev/min]         propeller / shaft speed, - astern (optional)
awa       float [deg]             apparent wind angle off the bow, + from starboard, -180..180 (optional)
aws       float [kn]              apparent wind speed (optional; NMEA MWV, N2K 130306; no wind model yet)
========  ======================  ==========================================

Missing values are NaN, never numbers: the AIS "not available" codes (heading 511, SOG 102.3,
COG 360, ROT -128 and +-127 "turning, no sensor", lat 91, lon 181) become NaN in every reader.

Readers (``data.reader``; ``auto``, the default, detects it from the file: :mod:`pine.voyage.detect`):

* ``table``: any CSV or Parquet, with a column map and units in the config, or (no ``data.columns``) the
  header map of :func:`pine.voyage.detect.header_map` (``Latitude``, ``sog_kn``, ``heading [rad]`` ...);
* ``dma_ais``: Danish Maritime Authority AIS CSV (``# Timestamp``, ``MMSI``, ``Latitude`` ...), MMSI filter;
* ``nmea``: NMEA 0183 (RMC, GGA, GLL, VTG, HDT/THS/HDG, ROT, VHW, RSA, RPM, MWV, ZDA) through
  :mod:`pine.voyage.nmea`, the one parser of batch and stream (its docstring has the clock, HDG and source
  rules), checksums verified; one talker per quantity, chosen by a survey of the file;
* ``ais_nmea``: raw AIS ``!AIVDM``/``!AIVDO`` position reports (types 1/2/3 and class B 18/19) of one MMSI and
  its static data (types 5 and 24); the time is the stream's clock as :class:`pine.voyage.nmea.NmeaAssembler`
  keeps it (logger stamp, tag block ``c:``, else the RMC/ZDA sentences of the same stream), since the AIS
  sentence carries only the second;
* ``n2k``: NMEA 2000 text logs through the ``nmea2000`` package (:mod:`pine.voyage.n2k`).

``data.mmsi`` selects a vessel in every reader that can hold AIS: the AIS readers (``dma_ais``, ``ais_nmea``, a
table with an MMSI column), an NMEA 0183 stream with ``!AIVDM`` in it (read by ``ais_nmea``) and an NMEA 2000
log (position reports PGN 129038/129039, static data 129794/129809/129810); a reader or a file that holds no
report of that MMSI refuses it in one line naming the file and the MMSI. Without ``data.mmsi`` an AIS file is
read as its own ship when it carries ``!AIVDO`` own-vessel reports (noted); other files with several vessels
need ``data.mmsi``, and the error lists the vessels and their report counts. The static data of the chosen vessel (AIS types 5/24, the DMA columns) is kept in
:attr:`ReadReport.vessel` for a ship derived from the log (:mod:`pine.voyage.vessel`).

Each reader returns ``(log, report)``; :class:`ReadReport` counts what was read, kept and dropped, per reason.
Bad input raises :class:`VoyageInputError`, whose message names the file and the cause.

Modules, one job each: :mod:`~pine.voyage.readers.report` (the read report),
:mod:`~pine.voyage.readers.finish` (the last step of every reader), :mod:`~pine.voyage.readers.text` (a text
log's lines and times), :mod:`~pine.voyage.readers.table`, :mod:`~pine.voyage.readers.nmea`,
:mod:`~pine.voyage.readers.n2k`, :mod:`~pine.voyage.readers.ais` (one reader each) and
:mod:`~pine.voyage.readers.dispatch` (:func:`read_log`).
"""

from pine.errors import VoyageInputError
from pine.voyage.readers.ais import AIS_POSITION_TYPES, AIS_STATIC_TYPES, ais_vessels, read_ais_nmea
from pine.voyage.readers.dispatch import NMEA_OPTIONS, READERS, read_log
from pine.voyage.readers.finish import AIS_SENTINELS
from pine.voyage.readers.n2k import read_n2k
from pine.voyage.readers.nmea import read_nmea
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.table import DMA_COLUMNS, DMA_TIME_FORMAT, read_dma_ais, read_table

__all__ = [
    "AIS_POSITION_TYPES",
    "AIS_SENTINELS",
    "AIS_STATIC_TYPES",
    "DMA_COLUMNS",
    "DMA_TIME_FORMAT",
    "NMEA_OPTIONS",
    "READERS",
    "ReadReport",
    "VoyageInputError",
    "ais_vessels",
    "read_ais_nmea",
    "read_dma_ais",
    "read_log",
    "read_n2k",
    "read_nmea",
    "read_table",
]
