"""Voyage logs in, body-frame states out (paper sec. 2.2, 4): readers, frames (eq. 4-5), segments, synthetic voyage.

``read_log(data_cfg) -> (log, ReadReport)``; ``log_to_states(log, voyage_cfg) -> states``;
``project``, ``body_velocities`` (eq. 4-5); ``simulate_voyage`` (pine.voyage.synthetic) for a log with true forces.
"""

from pine.errors import VoyageInputError
from pine.voyage.frames import (
    LogToStates,
    body_velocities,
    heading_to_psi,
    log_to_states,
    project,
    unproject,
    utm_crs,
)
from pine.voyage.readers.ais import read_ais_nmea
from pine.voyage.readers.dispatch import read_log
from pine.voyage.readers.nmea import read_nmea
from pine.voyage.readers.report import ReadReport
from pine.voyage.readers.table import read_dma_ais, read_table

__all__ = [
    "ReadReport",
    "VoyageInputError",
    "read_log",
    "read_table",
    "read_dma_ais",
    "read_nmea",
    "read_ais_nmea",
    "project",
    "unproject",
    "utm_crs",
    "body_velocities",
    "heading_to_psi",
    "log_to_states",
    "LogToStates",
]
