"""Magnetic declination (variation) from the International Geomagnetic Reference Field, for logs that give
magnetic headings without a variation.

A compass reads magnetic north; true heading = magnetic heading + deviation + declination (E positive). Chart
plotters take the declination from a geomagnetic model at the fix's position and date; so does PINE, with IGRF
(:mod:`ppigrf`, the IAGA coefficients shipped with the package, valid 1900 to the model's last epoch + 5 years).
The declination changes by about 0.1 deg per year and by a degree over some tens of nautical miles, so it is
evaluated at the log's middle date along positions sampled every ``spacing_s`` and interpolated in time.
"""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd
import ppigrf

# evaluation spacing along the track [s]: a ship at 20 kn covers 3.3 nmi in 10 min, where the declination
# changes by hundredths of a degree
SPACING_S = 600.0


def declination_deg(lat_deg, lon_deg, when: dt.datetime) -> np.ndarray:
    """IGRF declination [deg, E positive] at positions ``lat_deg``, ``lon_deg`` (N,) [deg] on the date ``when``
    (UTC), at sea level."""
    lat = np.atleast_1d(np.asarray(lat_deg, dtype=float))
    lon = np.atleast_1d(np.asarray(lon_deg, dtype=float))
    east, north, _ = ppigrf.igrf(lon, lat, 0.0, when.replace(tzinfo=None))
    return np.degrees(np.arctan2(np.ravel(east), np.ravel(north)))


def track_declination_deg(times: pd.Series, lat_deg, lon_deg, spacing_s: float = SPACING_S) -> np.ndarray:
    """Declination [deg, E positive] at every fix of a track (times: UTC datetimes (N,); lat, lon [deg] (N,)):
    evaluated at the log's middle date on fixes ``spacing_s`` apart (and the last), linearly interpolated in time
    between them. Fixes without a finite position take the nearest evaluated value."""
    t = pd.to_datetime(times, utc=True)
    seconds = (t - t.iloc[0]).dt.total_seconds().to_numpy(float)
    lat, lon = np.asarray(lat_deg, dtype=float), np.asarray(lon_deg, dtype=float)
    ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(seconds)
    if not ok.any():
        raise ValueError("no fix with a finite position: the declination needs one")
    idx = np.flatnonzero(ok)
    picks = [idx[0]]
    for i in idx[1:]:
        if seconds[i] - seconds[picks[-1]] >= spacing_s:
            picks.append(i)
    if picks[-1] != idx[-1]:
        picks.append(idx[-1])
    picks = np.array(picks)
    middle = t.iloc[0] + (t.iloc[-1] - t.iloc[0]) / 2
    values = declination_deg(lat[picks], lon[picks], middle.to_pydatetime())
    return np.interp(seconds, seconds[picks], values)
