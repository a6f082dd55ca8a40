"""Magnetic declination (variation) from the International Geomagnetic Reference Field, for logs that give
magnetic headings without a variation.

A compass reads magnetic north; true heading = magnetic heading + deviation + declination (E positive). Chart
plotters take the declination from a geomagnetic model at the fix's position and date; so does PINE, with IGRF
(:mod:`ppigrf`, the IAGA coefficients shipped with the package, valid 1900 to the model's last epoch + 5 years).
The declination changes by about 0.1 deg per year and by a degree over some tens of nautical miles: the NMEA
assembler evaluates it once per 0.1 deg of position and day (:mod:`pine.voyage.nmea.assemble`).
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import ppigrf


def declination_deg(lat_deg, lon_deg, when: dt.datetime) -> np.ndarray:
    """IGRF declination [deg, E positive] at positions ``lat_deg``, ``lon_deg`` (N,) [deg] on the date ``when``
    (UTC), at sea level."""
    lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
    lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
    east, north, _ = ppigrf.igrf(lon, lat, 0.0, when.replace(tzinfo=None))
    return np.degrees(np.arctan2(np.ravel(east), np.ravel(north)))
