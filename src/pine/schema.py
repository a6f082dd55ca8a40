"""The names used everywhere, in one place: forces, state and log columns, label suffixes, unit factors.

SI inside the library (m, s, kg, rad, m/s, rad/s, N, N m); the unit factors convert at the edges only
(configs and voyage logs carry knots and degrees). Column lists are tuples: index a DataFrame with
``list(...)`` (pandas reads a tuple as one MultiIndex key).
"""

from __future__ import annotations

import math

# --- dataset contract (README, "Dataset contract") ------------------------------------------------------
TIME = "t"  # [s], strictly increasing
STATE_COLUMNS = ("u", "v", "r", "x", "y", "psi")  # m/s, m/s, rad/s, m (North), m (East), rad (unwrapped)
TIMED_STATE_COLUMNS = (TIME, *STATE_COLUMNS)
VELOCITIES = STATE_COLUMNS[:3]  # u, v, r: the body-frame motion that eq. 1-3 relate to the forces
FORCES = ("X", "Y", "N")  # total hydrodynamic forces of eq. 1-3: X, Y [N], N [N m]
RUDDER = "delta"  # [rad], positive turns to starboard
PROPELLER = "n"  # [rps]

# --- suffixes of derived columns: f"{name}{suffix}" ---------------------------------------------------
EKF = "_ekf"  # EKF pseudo-labels (pine ekf)
RTS = "_rts"  # RTS-smoothed EKF estimates (ekf.smoother=rts)
TRUE = "_true"  # exact states kept next to the measured ones (simulator)
RAW = "_raw"  # measured states kept next to the smoothed ones (voyage.smooth / simulation.smooth)
GROUND = "_ground"  # over-ground u, v kept where the current made a voyage's u, v water-relative (pine.voyage.current)
PINE = "_pine"  # PINE's force estimates (pine voyage's predictions_test.parquet)
PHYS = "_phys"  # eq. 1-3 by finite differences of the states (the L_p targets)
STD = "_std"  # standard deviation of an estimate, beside it: X_std, X_ekf_std, X_pine_std (same unit)


def suffixed(names: tuple[str, ...], suffix: str) -> tuple[str, ...]:
    """``names`` with ``suffix`` appended to each: ``suffixed(FORCES, EKF)`` = ("X_ekf", "Y_ekf", "N_ekf")."""
    return tuple(f"{name}{suffix}" for name in names)


EKF_COLUMNS = suffixed(FORCES, EKF)
# bool beside the forward EKF's labels: false while the filter warms up (pine.ekf.warmup), rows a trainer drops
EKF_VALID = "ekf_valid"
# a deployed model's output column (served table, streamed line): false while a window model's in-model EKF warms up
VALID = "valid"
OPTIONAL_COLUMNS = (RUDDER, PROPELLER, *FORCES, *EKF_COLUMNS)

# --- voyage log (pine.voyage.readers output, a deployed model's voyage input) ------------------------------
LOG_COLUMNS = ("time", "lat", "lon", "sog", "cog", "hdg", "rot")
LOG_REQUIRED = LOG_COLUMNS[:-1]  # rot may be absent (NaN): the yaw rate then comes from the heading
# optional log columns, read when a log has them (later work: maneuvering-model identification, currents):
# speed through water, rudder angle (+ turns the bow to starboard), propeller / shaft speed (- astern)
# and apparent wind, read for a later wind model (none yet): angle off the bow (+ from starboard, -180..180], speed
LOG_OPTIONAL = ("stw", "rudder", "rpm", "awa", "aws")
# the unit of each log column (time: UTC); a table log in other units names them in data.units
LOG_UNITS = {
    "lat": "deg",
    "lon": "deg",
    "sog": "kn",
    "cog": "deg",
    "hdg": "deg",
    "rot": "deg/min",
    "stw": "kn",
    "rudder": "deg",
    "rpm": "rev/min",
    "awa": "deg",
    "aws": "kn",
}
# the states table's names of the optional log columns (dataset contract units: m/s, rad, rps)
STW = "stw"
AWA = "awa"  # [rad] apparent wind angle off the bow, + wind from starboard, in (-pi, pi]
AWS = "aws"  # [m/s] apparent wind speed

# --- unit factors: SI value = edge value * factor ----------------------------------------------------------
KNOT = 1852.0 / 3600.0  # m/s per knot (one nautical mile, 1852 m, per hour)
DEG = math.pi / 180.0  # rad per degree
DEG_PER_MIN = DEG / 60.0  # rad/s per deg/min (rate of turn)
RPS_PER_RPM = 1.0 / 60.0  # rev/s per rev/min (propeller speed n)


def lag_key(lag_s: float) -> str:
    """The name of a lag in metric keys and columns: ``lag_2`` for 2 s, ``lag_0.5`` for 0.5 s."""
    return f"lag_{float(lag_s):g}"
