"""Magnetic declination from IGRF: the published value at a known date and place, and along a track."""

from __future__ import annotations

import datetime as dt

import numpy as np
import pandas as pd

from pine.voyage.declination import declination_deg, track_declination_deg


def test_declination_at_known_places_and_dates():
    """The declinations that charts of these waters print for these years, to their half-degree: Skagerrak 2020
    about 3.7 E, off Busan 2024 about 8.4 W, Bass Strait 2014 about 12.6 E (a sign or frame error is tens of
    degrees off)."""
    when = dt.datetime(2020, 6, 1)
    assert abs(float(declination_deg(57.7, 10.5, when)[0]) - 3.67) < 0.2
    assert abs(float(declination_deg(35.1, 129.0, dt.datetime(2024, 1, 1))[0]) + 8.4) < 0.5
    assert abs(float(declination_deg(-39.5, 146.0, dt.datetime(2014, 1, 1))[0]) - 12.6) < 0.6


def test_track_declination_interpolates_and_follows_the_position():
    times = pd.Series(pd.date_range("2020-06-01", periods=3601, freq="s", tz="UTC"))
    lat = np.linspace(57.0, 58.0, 3601)
    lon = np.linspace(10.0, 12.0, 3601)
    d = track_declination_deg(times, lat, lon)
    exact = declination_deg(lat[::300], lon[::300], dt.datetime(2020, 6, 1, 0, 30))
    assert d.shape == (3601,) and np.isfinite(d).all()
    np.testing.assert_allclose(d[::300], exact, atol=0.01)
    assert d[-1] > d[0] + 0.3  # eastward, the declination grows here
