"""NMEA 0183: the one parser and the one assembler of PINE, for batch, stream and replay.

``pine voyage`` (:func:`pine.voyage.readers.read_nmea`), ``pine estimate`` (:mod:`pine.deploy.streaming`,
:mod:`pine.deploy.sources`) and the replay tool (:mod:`pine.deploy.replay`) all read NMEA through
:class:`NmeaAssembler`: one line in, zero or one :class:`Fix` out. The batch reader feeds every line of a file
and collects the fixes, so a model trained by ``pine voyage`` sees, fix for fix, the inputs ``pine estimate``
streams to it.

Modules, one job each: :mod:`~pine.voyage.nmea.records` (the fix, the reading, the errors and count names),
:mod:`~pine.voyage.nmea.parse` (a line and its sentence), :mod:`~pine.voyage.nmea.decode` (a sentence ->
readings), :mod:`~pine.voyage.nmea.survey` (the talker per quantity), :mod:`~pine.voyage.nmea.assemble`
(readings -> fixes) and :mod:`~pine.voyage.nmea.write` (a voyage log -> NMEA lines).

Layers (each usable alone):

1. :func:`split_line`: a log line -> its logger time stamp (an ISO 8601 time before the sentence, e.g.
   ``2014-08-01T00:00:00.285Z $INZDA,...``), its NMEA 4 tag-block time (``\\s:...,c:<unix time>*hh\\``, read with
   pyais' ``TagBlock``; milliseconds are recognised) and the sentence (``$...`` or ``!...``).
2. :func:`parse_sentence` (pynmea2, checksum verified) and :func:`decode`: a sentence -> :class:`Reading` s,
   each one quantity with the talker id that sent it. Sentences and quantities:

   - position ``pos`` (lat, lon): RMC (status A), GGA (fix quality > 0), GLL (status A);
   - velocity over ground ``vel`` (SOG [kn], COG [deg]): RMC, VTG (mode not N);
   - true heading ``hdg`` [deg]: HDT, THS (mode not V), HDG (magnetic, see below);
   - rate of turn ``rot`` [deg/min, + to starboard]: ROT (status A, or none given);
   - optional, carried into the voyage log when present: speed through water ``stw`` [kn]: VHW; rudder angle
     ``rudder`` [deg, + turns the bow to starboard]: RSA (starboard sensor, status A); propeller / shaft speed
     ``rpm`` [rev/min, - astern]: RPM (status A; the talker of an RPM reading is ``<talker>/<S|E><number>``, so
     one shaft is chosen like one sensor); apparent wind ``awa`` [deg off the bow, + from starboard, -180..180]
     and ``aws`` [kn]: MWV (reference R, status A; the latest reading, not averaged);
   - clock: ``date`` from RMC, ZDA; ``tod`` (UTC time of day) from RMC, GGA, GLL, ZDA.

3. :class:`NmeaAssembler`: keeps the latest reading of each quantity and emits a fix as soon as position,
   velocity and heading have each been refreshed since the previous fix (a Seapath burst ``ZDA GGA VTG RMC
   HDT`` gives its fix on the HDT line, without waiting for the next second).

**Clock** (``time_source``, the same in batch and stream). ``auto`` (default): the logger time stamp when the
lines carry one, else the NMEA 4 tag-block time, else the UTC carried in the sentences (the latest RMC/ZDA
date + the latest RMC/GGA/GLL/ZDA time of day; a time of day that steps back by more than 12 h without a new
date is the next day). A line clock, once seen, holds for the following lines until the next one of its kind
(so a tag block on the first sentence of a group dates the whole group); once any line has carried a logger
stamp, tag blocks no longer set the clock. ``logger``: the line clock only (logger stamp, else tag block), never the sentences.
``sentence``: the sentences' UTC only (the date from the line clock when no RMC/ZDA date came). A fix is
dated by the clock at the line that delivered its position; one fix per clock time (a complete fix at the
same time as the previous one is dropped and counted, ``repeated_time``).

**HDG** (magnetic heading, deviation, variation): true heading = heading + deviation + variation, E positive,
W negative; a zero deviation or variation is a value like any other (pynmea2 returns ``Decimal('0.0')``,
which is falsy: presence is tested with ``is not None`` everywhere in this module); an empty deviation counts
as 0. Without its variation field the HDG takes, in this order, the magnetic variation of the latest RMC (the
field present wins), else the assembler's ``declination`` (``data.declination``): ``auto``, the IGRF
declination at the latest position and the clock's date (:mod:`pine.voyage.declination`), or a number of
degrees; with neither (``declination=None``, or no position or date yet) the sentence is ignored
(``hdg_without_variation``). The same holds for NMEA 2000 PGN 127250 with a magnetic reference.

**Ages.** A fix is emitted only when its velocity and heading are within ``max_age_s`` of its position time
(else ``stale``); the optional rate of turn is attached only within ``max_age_s``, else ``rot`` is None. A
fix at SOG < 0.05 kn without COG (a ship at rest) gets COG = heading (v = 0), counted ``cog_from_heading``.

**Counting.** No line is fatal. Each unusable line is counted under one reason of :data:`BAD_REASONS`
(``checksum``, ``no_checksum``, ``parse``, ``missing`` field, ``sentinel`` value such as SOG 102.3 or HDG 511,
``invalid`` status, ``no_time``, ``stamp``: a logger time stamp or tag-block time that cannot be read, or, in
a log whose lines carry logger stamps, a line whose prefix is not one: its time is unknown); valid sentences
without use here (AIS ``!AIVDM``, proprietary ``$PSXN``, GSV, ...) are counted as ``ignored`` per sentence type
in :attr:`NmeaAssembler.ignored`. A sentence is used whole or not at all. Every line read is exactly one of
``blank``, ``used``, ``ignored`` or bad (:meth:`NmeaAssembler.report`: the counts add up to ``lines``).

**Sources** (:meth:`NmeaAssembler.accept`). When several talkers report one quantity (a GPRMC and an IIRMC
repeater, two gyros, several NMEA 2000 sources), one of them is used and the readings of the others are
counted, not mixed (:meth:`NmeaAssembler.source_report`). ``sources`` names the talker per quantity (``pos``,
``vel``, ``hdg``, ``rot``, ``stw``, ``rudder``, ``rpm``, and ``clock`` for the date and time of day); a
quantity it does not name takes the first talker that reports it. The clock's talker is the first one whose
sentence carries the date (RMC with a date, ZDA), so an RMC repeater without a date never moves the clock. A
chosen talker silent for more than ``source_timeout_s`` of stream time hands over to the next one that reports
(counted ``source_switch``). The batch reader surveys the file first (:func:`survey`) and names the talker
with the most readings of each quantity; ``pine estimate`` streams with the first-come rule.

**Optional quantities** (ROT, STW, rudder, rpm) arriving faster than the fixes are averaged since the previous
fix (a boxcar that brings a 10-20 Hz gyro ROT to a 4-5 Hz fix rate without aliasing); a single reading is
attached when it is within ``max_age_s``, else the field is None.

**NMEA 2000** and other decoded streams enter through :meth:`NmeaAssembler.feed_readings` (readings of one
record plus its time stamp, which acts as the line clock), so fixes, ages, sources and counts follow the rules
of this module (:mod:`pine.voyage.n2k`). AIS lines reach :meth:`NmeaAssembler.feed` intact, set the line
clock of tag blocks and are counted there; :func:`pine.voyage.readers.read_ais_nmea` dates them with
:meth:`NmeaAssembler.now`, the clock of the same stream (RMC/ZDA or tag blocks).

**Writing.** :func:`log_to_nmea` turns a voyage log into RMC, ROT and HDT sentences (rendered by pynmea2)
that this parser reads back to the same fixes (the replay tool, tests, benchmarks); :func:`log_to_multiplexed`
writes the stream a VDR or chart plotter records: no line time stamps, the clock only in the RMC sentences, two
talkers (GPRMC and a delayed IIRMC repeater without a date, IIHDG, IIVHW, IIRSA, IIRPM) and the ``!AIVDM``
reports of another vessel (encoded by pyais) interleaved.
"""

from pine.voyage.nmea.assemble import NmeaAssembler
from pine.voyage.nmea.decode import DECODERS, Limits, decode
from pine.voyage.nmea.parse import THS, LogLine, checksum, parse_sentence, split_line, with_checksum
from pine.voyage.nmea.records import BAD_REASONS, BadSentence, Fix, Ignored, Reading
from pine.voyage.nmea.survey import survey, survey_lines
from pine.voyage.nmea.write import log_to_multiplexed, log_to_nmea

__all__ = [
    "BAD_REASONS",
    "DECODERS",
    "THS",
    "BadSentence",
    "Fix",
    "Ignored",
    "Limits",
    "LogLine",
    "NmeaAssembler",
    "Reading",
    "checksum",
    "decode",
    "log_to_multiplexed",
    "log_to_nmea",
    "parse_sentence",
    "split_line",
    "survey",
    "survey_lines",
    "with_checksum",
]
