"""Issue 23 "Voyage logs as they are", the readers part: each problem measured on a log, reproduced on a small
synthetic log written by the project's own writers (pine.voyage.nmea.write) or the pyais / nmea2000 encoders."""

from __future__ import annotations

import math

import numpy as np
import pandas as pd
import pytest

from pine.errors import InputError, VoyageInputError
from pine.voyage.nmea import log_to_nmea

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
