"""Magnetic declination from IGRF: the published value at a known date and place (the assembler's use of it:
tests/test_logs_as_they_are.py)."""

from __future__ import annotations

import datetime as dt

from pine.voyage.declination import declination_deg


def test_declination_at_known_places_and_dates():
    """The declinations that charts of these waters print for these years, to their half-degree: Skagerrak 2020
    about 3.7 E, off Busan 2024 about 8.4 W, Bass Strait 2014 about 12.6 E (a sign or frame error is tens of
    degrees off)."""
    when = dt.datetime(2020, 6, 1)
    assert abs(float(declination_deg(57.7, 10.5, when)[0]) - 3.67) < 0.2
    assert abs(float(declination_deg(35.1, 129.0, dt.datetime(2024, 1, 1))[0]) + 8.4) < 0.5
    assert abs(float(declination_deg(-39.5, 146.0, dt.datetime(2014, 1, 1))[0]) - 12.6) < 0.6
