"""A synthetic voyage with ground truth: the KASS-proxy sails a waypoint route under a heading autopilot.

Dynamics: :class:`pine.simulator.MMGModel` (water-relative u_w, v_w, r) and the rudder angle, fixed-step RK4 at
``dt``; the rudder command and the propeller revolutions are held over each step (a digital autopilot).
Environment: a uniform tidal current c(t) (North, East) [m/s], rectilinear or rotating (a tidal ellipse), so COG
differs from HDG and the ship drifts; optionally a speed log (STW, ``log``) with a scale error and an offset.
Guidance: line-of-sight on the leg between waypoints (look-ahead ``lookahead_m``), waypoint switch inside
``accept_m``; autopilot PD on the measured (noisy) heading and yaw rate, low-passed (``filter_s``), its command
held over a step; the steering gear is a first-order servo (``servo_s``) limited in angle and rate, integrated
with the states, so the rudder angle and the forces are continuous in time.
Speed: the propeller revolutions of each leg give its speed through the water (self-propulsion point),
ramped at ``rps_rate`` [1/s^2], so the voyage has accelerations as well as turns.

The simulation frame is flat: UTM (one zone, the first waypoint's) with x North(grid), y East.
The log is written in true angles, as a ship's sensors give them: lat/lon by the inverse projection, and
HDG, COG referred to true north (grid angle minus the meridian convergence).

Ground truth X, Y, N are eq. 1-3 (pine.physics.forces_from_motion) applied to the exact over-ground
body velocities and their exact time derivatives, i.e. the total force that eq. 1-3 attribute to the motion
the log records; for a slowly varying current this equals the MMG hull+propeller+rudder force to within
m dc/dt.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any, NamedTuple

import numba
import numpy as np
import pandas as pd

from pine.config import ConfigError, typed
from pine.config.voyage import Autopilot as AutopilotConfig
from pine.config.voyage import Recorder, SpeedLog, SyntheticConfig, TidalCurrent, VoyageSensors
from pine.physics import forces_from_motion
from pine.schema import DEG_PER_MIN, KNOT, LOG_COLUMNS, STW
from pine.ship import Ship
from pine.simulator import MMGModel
from pine.simulator.mmg import state_derivative
from pine.voyage.frames import body_to_earth, earth_to_body, grid_convergence, project, unproject

log = logging.getLogger("pine.voyage")

# Off Incheon, out to the offshore lane of the Yellow Sea, down the west coast, south of Jeju, then along the
# south coast to off Busan (about 980 km; the track crosses from UTM zone 52 into 51 and back).
KOREA_ROUTE = [
    (37.30, 126.40),
    (37.00, 125.90),
    (36.50, 125.25),
    (35.80, 124.90),
    (35.00, 124.80),
    (34.20, 125.00),
    (33.50, 125.40),
    (33.00, 126.00),
    (32.90, 126.60),
    (33.10, 127.30),
    (33.60, 127.90),
    (34.10, 128.40),
    (34.60, 128.90),
    (35.02, 129.10),
]


# The scenario's defaults are the schema's (pine.config.voyage.SyntheticConfig); its nodes autopilot, current and
# sensors are read through their schemas (a mapping lacking a key takes the schema's value).
_SCENARIO = SyntheticConfig()


def simulate_voyage(
    ship: Ship,
    waypoints: Sequence[Sequence[float]] = KOREA_ROUTE,
    duration_s: float = _SCENARIO.duration_h * 3600.0,
    dt: float = _SCENARIO.dt,
    start_time: str = _SCENARIO.start,
    speed_kn: float | str = _SCENARIO.speed_kn,
    leg_speed_factors: Sequence[float] = tuple(_SCENARIO.leg_speed_factors),
    autopilot: AutopilotConfig | Mapping[str, float] | None = None,
    current: TidalCurrent | Mapping[str, float] | None = None,
    sensors: VoyageSensors | Mapping | None = None,
    gaps: Sequence[Mapping[str, Any]] = (),
    rps_rate: float = _SCENARIO.rps_rate,
    speed_log: SpeedLog | Mapping | None = None,
    recorder: Recorder | Mapping | None = None,
) -> tuple[pd.DataFrame, pd.DataFrame, dict]:
    """Sail ``waypoints`` (lat, lon [deg]) for ``duration_s`` seconds; returns (log, truth, info).

    ``log``: the voyage log (time UTC, lat, lon [deg], sog [kn], cog, hdg [deg true], rot [deg/min]) at ``dt``,
    without the samples inside ``gaps`` ([{start: UTC, hours: h}]), and ``stw`` [kn] when the speed log
    is enabled (``speed_log``: the scenario's ``log``), ``rudder`` [deg] and ``rpm`` when the voyage data recorder
    is (``recorder``). ``truth``: time, X, Y [N], N [N m] and the exact states u, v [m/s over ground], r [rad/s], x, y
    [m], psi [rad, grid], delta [rad], n [rps], u_water, v_water [m/s] and the current c_north, c_east [m/s,
    grid frame] at the same times. ``speed_kn='auto'`` chooses the mean speed that reaches the last waypoint at ``duration_s``.
    """
    t_wall = time.perf_counter()
    ap, cur = typed(AutopilotConfig, autopilot), typed(TidalCurrent, current)
    sens, speed_log = typed(VoyageSensors, sensors), typed(SpeedLog, speed_log)
    vdr = typed(Recorder, recorder)
    model = MMGModel(ship)
    route = _route(waypoints)
    U_mean, U_leg, n_leg = _leg_speeds(model, route.legs, leg_speed_factors, speed_kn, duration_s)
    n_steps = int(round(duration_s / dt))
    rng = np.random.default_rng(sens.seed)
    noise = rng.standard_normal((n_steps + 1, 2))  # the autopilot's gyro and ROT noise, drawn first
    pilot, tide = _autopilot(ship, ap, sens, rps_rate), _tide(cur)
    S, D, NN, C, LEG = _sail_route(model, route, U_leg, n_leg, pilot, tide, noise, float(dt), n_steps)
    sim_wall = time.perf_counter() - t_wall

    kin = _ground_truth(ship, model, S, D, NN, C)
    epoch, times = _sample_times(start_time, n_steps + 1, dt)
    logdf = _sensor_log(kin, sens, rng, route.crs, times)
    if speed_log.enabled:  # drawn after the other sensors: a log without STW keeps its noise
        logdf[STW] = _speed_log(kin["u_w"], speed_log, rng)
    if vdr.enabled:  # no noise drawn: the other columns keep theirs
        logdf["rudder"] = _rounded(np.degrees(kin["delta"]), vdr.rudder_resolution_deg)
        logdf["rpm"] = _rounded(60.0 * kin["n"], vdr.rpm_resolution)
    truth = _truth_frame(times, kin)
    keep, gap_info = _outside_gaps(times, gaps)
    logdf, truth = logdf[keep].reset_index(drop=True), truth[keep].reset_index(drop=True)
    info = _voyage_info(ship, route, kin, LEG, keep, gap_info, duration_s, dt, epoch, U_mean, sim_wall)
    log.info(
        "synthetic voyage: %.0f h, %d samples, route %.0f km at %.1f kn mean, %d legs reached, %.1f km short of the last waypoint, RK4 %.1f s",
        duration_s / 3600,
        info["samples"],
        info["route_km"],
        info["mean_speed_kn"],
        info["legs_reached"],
        info["distance_to_last_waypoint_km"],
        sim_wall,
    )
    return logdf, truth, info


class _Route(NamedTuple):
    """The waypoints in the flat grid frame: X, Y (n_wp,) [m North, East], legs (n_wp - 1,) [m], the CRS."""

    X: np.ndarray
    Y: np.ndarray
    legs: np.ndarray
    crs: str


def _route(waypoints: Sequence[Sequence[float]]) -> _Route:
    """Waypoints (n_wp, 2) (lat, lon) [deg] projected into the UTM zone of the first one, with the leg lengths [m]."""
    wp = np.asarray(waypoints, float)
    X_wp, Y_wp, crs = project(wp[:, 0], wp[:, 1])  # grid frame of the first waypoint's zone
    return _Route(X_wp, Y_wp, np.hypot(np.diff(X_wp), np.diff(Y_wp)), crs)


def _leg_speeds(
    model: MMGModel,
    legs: np.ndarray,
    leg_speed_factors: Sequence[float],
    speed_kn: float | str,
    duration_s: float,
) -> tuple[float, np.ndarray, np.ndarray]:
    """(U_mean [m/s], U_leg (n_legs,) [m/s through the water], n_leg (n_legs,) [rps, self-propulsion point]).

    ``leg_speed_factors`` repeat over the legs; ``speed_kn='auto'``: the mean speed that sails the route in
    ``duration_s`` [s] (current ignored, 1 % margin), refused above twice the ship's design speed.
    """
    ship = model.ship
    factors = np.resize(np.asarray(leg_speed_factors, float), len(legs))
    if speed_kn == "auto":
        # sail the route in the duration: sum(leg / (U f_leg)) = duration (current ignored)
        U_mean = float(np.sum(legs / factors)) / duration_s * 1.01
        if U_mean * factors.max() > 2.0 * ship.U0:
            raise ConfigError(
                f"speed_kn=auto: the synthetic route ({legs.sum() / 1000:.0f} km) needs {U_mean / KNOT:.1f} kn mean in "
                f"{duration_s / 3600:g} h, far above the ship's design speed {ship.U0_kn} kn: give speed_kn or a "
                "longer duration_h"
            )
    else:
        U_mean = float(speed_kn) * KNOT
    U_leg = U_mean * factors
    n_leg = np.array([model.self_propulsion_rps(U) for U in U_leg])
    return U_mean, U_leg, n_leg


def _autopilot(ship: Ship, ap: AutopilotConfig, sens: VoyageSensors, rps_rate: float) -> Autopilot:
    """The compiled loop's guidance and autopilot settings in SI (rad, m, s) from the config's deg, kn, m, s;
    the sensor noise it steers on is that of the log (``sens``)."""
    return Autopilot(
        Kp=ap.Kp,
        Kd=ap.Kd,
        max_rudder=math.radians(ap.max_rudder_deg),
        lookahead=ap.lookahead_m,
        accept=ap.accept_m,
        rate=ship.rudder_rate,
        rps_rate=float(rps_rate),
        hdg_noise=math.radians(sens.heading_deg),
        rot_noise=sens.rot_deg_min * DEG_PER_MIN,
        servo_s=ap.servo_s,
        filter_s=ap.filter_s,
    )


def _tide(cur: TidalCurrent) -> Current:
    """The current of the config (kn, deg, h) in SI: m/s, rad, s."""
    return Current(
        amplitude=cur.amplitude_kn * KNOT,
        direction=math.radians(cur.direction_deg),
        period=cur.period_h * 3600.0,
        mean=cur.mean_kn * KNOT,
        mean_direction=math.radians(cur.mean_direction_deg),
        minor=cur.minor_kn * KNOT,
    )


def _sail_route(
    model: MMGModel,
    route: _Route,
    U_leg: np.ndarray,
    n_leg: np.ndarray,
    pilot: Autopilot,
    tide: Current,
    noise: np.ndarray,
    dt: float,
    n_steps: int,
) -> tuple[np.ndarray, ...]:
    """The compiled loop :func:`_sail` from the first waypoint, on the first leg's course at its speed.

    Returns S (T, 6) [u_w, v_w, r, x, y, psi] (m/s, rad/s, m, rad), delta (T,) [rad], n (T,) [rps],
    current (T, 4) [m/s, m/s^2], leg (T,) with T = n_steps + 1; raises if the states diverge.
    """
    X_wp, Y_wp = route.X, route.Y
    alpha0 = math.atan2(Y_wp[1] - Y_wp[0], X_wp[1] - X_wp[0])
    s0 = np.array([U_leg[0], 0.0, 0.0, X_wp[0], Y_wp[0], alpha0])
    S, D, NN, C, LEG = _sail(
        model.params, s0, float(n_leg[0]), X_wp, Y_wp, route.legs, n_leg, pilot, tide, noise, dt, n_steps
    )
    if not np.all(np.isfinite(S)):
        bad = int(np.flatnonzero(~np.isfinite(S).all(axis=1))[0])
        raise RuntimeError(f"synthetic voyage diverged at t={bad * dt:.0f} s")
    return S, D, NN, C, LEG


def _ground_truth(
    ship: Ship, model: MMGModel, S: np.ndarray, D: np.ndarray, NN: np.ndarray, C: np.ndarray
) -> dict[str, np.ndarray]:
    """Exact over-ground kinematics and eq. 1-3 forces at the sample times, arrays (T,).

    From the water-relative states S (T, 6), the rudder D [rad], revolutions NN [rps] and current C (T, 4):
    u_g, v_g [m/s over ground], u_w, v_w [m/s through the water], r [rad/s], x, y [m], psi [rad, grid],
    X, Y [N], N [N m], delta [rad], n [rps], cN, cE [m/s, the current].
    """
    u_w, v_w, r, x, y, psi = S.T
    du_w, dv_w, dr = model.accelerations(u_w, v_w, r, D, NN)
    cN, cE, dcN, dcE = C.T
    cu, cv = earth_to_body(cN, cE, psi)  # current in body axes
    dcu, dcv = earth_to_body(dcN, dcE, psi)  # its own change, in body axes
    u_g, v_g = u_w + cu, v_w + cv
    du_g = du_w + r * cv + dcu  # d/dt of the body-axis current: the axes' rotation + its own change
    dv_g = dv_w - r * cu + dcv
    X, Y, N = forces_from_motion(ship.m, ship.I_zz, ship.x_G, u_g, v_g, r, du_g, dv_g, dr)
    return dict(
        u_g=u_g, v_g=v_g, u_w=u_w, v_w=v_w, r=r, x=x, y=y, psi=psi, X=X, Y=Y, N=N, delta=D, n=NN, cN=cN, cE=cE
    )


def _utc(stamp: Any) -> pd.Timestamp:
    """A time stamp in UTC (a naive one is taken as UTC)."""
    ts = pd.Timestamp(stamp)
    return ts.tz_localize("UTC") if ts.tzinfo is None else ts.tz_convert("UTC")


def _sample_times(start_time: str, T: int, dt: float) -> tuple[pd.Timestamp, pd.DatetimeIndex]:
    """(epoch, times (T,)): the UTC start and the UTC times of the T samples, ``dt`` [s] apart."""
    epoch = _utc(start_time)
    return epoch, epoch + pd.to_timedelta(np.arange(T) * dt, unit="s")


def _sensor_log(
    kin: Mapping[str, np.ndarray], sens: VoyageSensors, rng: np.random.Generator, crs: str, times
) -> pd.DataFrame:
    """The sensors' voyage log (T rows): the true states of ``kin`` with the sensor noise of ``sens`` drawn from
    ``rng`` (position [m], velocity [kn], heading [deg], ROT [deg/min], in that order), as lat/lon [deg], sog [kn],
    cog, hdg [deg true, grid angle minus the meridian convergence], rot [deg/min], rounded to ``sens.resolution``."""
    T = len(times)
    u_g, v_g, psi = kin["u_g"], kin["v_g"], kin["psi"]
    lat, lon = unproject(
        kin["x"] + sens.position_m * rng.standard_normal(T),
        kin["y"] + sens.position_m * rng.standard_normal(T),
        crs,
    )
    gamma = grid_convergence(lat, lon, crs)
    VN, VE = body_to_earth(u_g, v_g, psi)
    VN = VN + sens.velocity_kn * KNOT * rng.standard_normal(T)
    VE = VE + sens.velocity_kn * KNOT * rng.standard_normal(T)
    sog = np.hypot(VN, VE) / KNOT
    cog = np.degrees(np.arctan2(VE, VN) - gamma) % 360.0
    hdg = np.degrees(psi - gamma + math.radians(sens.heading_deg) * rng.standard_normal(T)) % 360.0
    rot = kin["r"] / DEG_PER_MIN + sens.rot_deg_min * rng.standard_normal(T)
    res = dict.fromkeys(LOG_COLUMNS[1:]) | dict(sens.resolution or {})  # None: that column is not rounded
    return pd.DataFrame(
        {
            "time": times,
            "lat": _rounded(lat, res["lat"]),
            "lon": _rounded(lon, res["lon"]),
            "sog": _rounded(sog, res["sog"]),
            "cog": _rounded(cog, res["cog"]) % 360.0,
            "hdg": _rounded(hdg, res["hdg"]) % 360.0,
            "rot": _rounded(rot, res["rot"]),
        }
    )


def _rounded(values: np.ndarray, step: float) -> np.ndarray:
    """``values`` rounded to ``step`` (0: as they are)."""
    return np.round(values / step) * step if step else values


def _speed_log(u_w: np.ndarray, sl: SpeedLog, rng: np.random.Generator) -> np.ndarray:
    """STW [kn] (T,) of a speed log along the keel: (1 + scale_error) u_w + offset + white noise, rounded to its
    resolution; ``u_w`` (T,) the true surge through the water [m/s]."""
    stw = (1.0 + sl.scale_error) * u_w / KNOT + sl.offset_kn + sl.noise_kn * rng.standard_normal(len(u_w))
    return _rounded(stw, sl.resolution_kn)


def _truth_frame(times, kin: Mapping[str, np.ndarray]) -> pd.DataFrame:
    """The truth table: time, X, Y [N], N [N m], u, v [m/s over ground], r [rad/s], x, y [m], psi [rad, grid],
    delta [rad], n [rps], u_water, v_water [m/s], c_north, c_east [m/s, grid frame]."""
    names = {"X": "X", "Y": "Y", "N": "N", "u": "u_g", "v": "v_g", "r": "r", "x": "x", "y": "y", "psi": "psi"}
    names |= {"delta": "delta", "n": "n", "u_water": "u_w", "v_water": "v_w", "c_north": "cN", "c_east": "cE"}
    return pd.DataFrame({"time": times, **{col: kin[key] for col, key in names.items()}})


def _outside_gaps(times, gaps: Sequence[Mapping[str, Any]]) -> tuple[np.ndarray, list[list[str]]]:
    """(keep (T,) bool: the samples outside every gap, [[start, end] UTC] of each gap ({start: UTC, hours: h}))."""
    keep = np.ones(len(times), bool)
    gap_info = []
    for g in gaps or ():
        g0 = _utc(str(g["start"]))
        g1 = g0 + pd.Timedelta(hours=float(g["hours"]))
        keep &= ~((times >= g0) & (times < g1))
        gap_info.append([str(g0), str(g1)])
    return keep, gap_info


def _voyage_info(
    ship: Ship,
    route: _Route,
    kin: Mapping[str, np.ndarray],
    LEG: np.ndarray,
    keep: np.ndarray,
    gap_info: list,
    duration_s: float,
    dt: float,
    epoch: pd.Timestamp,
    U_mean: float,
    sim_wall: float,
) -> dict:
    """The voyage's ``info``: samples kept, route [km], mean speed [kn], legs reached, waypoint switch times [s],
    distance short of the last waypoint [km], largest rudder and drift angles [deg], RK4 wall time [s], the ship."""
    switches = (np.flatnonzero(np.diff(LEG) > 0) * dt + dt).tolist()
    remaining = float(np.hypot(route.X[-1] - kin["x"][-1], route.Y[-1] - kin["y"][-1]))
    return {
        "crs": route.crs,
        "samples": int(keep.sum()),
        "duration_s": float(duration_s),
        "dt": float(dt),
        "start": str(epoch),
        "gaps": gap_info,
        "route_km": float(route.legs.sum() / 1000.0),
        "mean_speed_kn": U_mean / KNOT,
        "legs_reached": int(int(LEG[-1]) + 1),
        "waypoint_switch_s": [float(w) for w in switches],
        "distance_to_last_waypoint_km": remaining / 1000.0,
        "max_rudder_used_deg": float(np.degrees(np.abs(kin["delta"]).max())),
        "max_drift_deg": float(np.degrees(np.abs(np.arctan2(kin["v_g"], kin["u_g"])).max())),
        "simulate_wall_s": sim_wall,
        "ship": ship.name,
        "ship_label": ship.label or ship.name,
        "mass_properties": ship.mass_properties(),
    }


# --- compiled loop ----------------------------------------------------------------------------------
# A Python loop over 237,600 RK4 steps calling the numpy model took 95 s; compiled, with the MMG kernels of
# pine.simulator.mmg (the simulator's own), it takes about a second.
class Autopilot(NamedTuple):
    """LOS guidance and PD autopilot of :func:`_sail`, SI."""

    Kp: float  # [-] per rad of heading error
    Kd: float  # [s]
    max_rudder: float  # [rad]
    lookahead: float  # [m]
    accept: float  # [m], waypoint switch distance
    rate: float  # [rad/s], rudder rate
    rps_rate: float  # [1/s^2], propeller revolutions ramp
    hdg_noise: float  # [rad], gyro noise the autopilot sees
    rot_noise: float  # [rad/s], ROT sensor noise the autopilot sees
    servo_s: float  # [s], steering-gear time constant
    filter_s: float  # [s], low-pass of the measured heading and yaw rate


class Current(NamedTuple):
    """Uniform current: a tidal ellipse (major axis along ``direction``, minor 90 deg clockwise, a quarter
    period later) plus a steady one, SI."""

    amplitude: float  # [m/s]
    direction: float  # [rad]
    period: float  # [s]
    mean: float  # [m/s]
    mean_direction: float  # [rad]
    minor: float  # [m/s], 0 = rectilinear


@numba.njit(cache=True)
def _current(cp, t):
    """(c_N, c_E, dc_N/dt, dc_E/dt) [m/s, m/s^2] at time t [s]."""
    w = 2.0 * math.pi / cp.period
    ph = w * t
    a, b = (
        cp.amplitude * math.cos(ph),
        cp.minor * math.sin(ph),
    )  # along the major axis, 90 deg clockwise of it
    cd, sd = math.cos(cp.direction), math.sin(cp.direction)
    cN = a * cd - b * sd + cp.mean * math.cos(cp.mean_direction)
    cE = a * sd + b * cd + cp.mean * math.sin(cp.mean_direction)
    da, db = -cp.amplitude * math.sin(ph) * w, cp.minor * math.cos(ph) * w
    return cN, cE, da * cd - db * sd, da * sd + db * cd


@numba.njit(cache=True, inline="always")
def _rhs(p, s, cmd, T_servo, rate, n, cN, cE, out):
    """d/dt of s = [u_w, v_w, r, x, y, psi, delta] (7,) into ``out``: MMG in the water, the ship drifts with
    the current (cN, cE); the steering gear is a first-order servo towards the command, rate-limited, so the
    rudder angle is continuous."""
    du, dv, dr, dx, dy, dpsi = state_derivative(p, s[0], s[1], s[2], s[5], s[6], n)
    out[0], out[1], out[2], out[3], out[4], out[5] = du, dv, dr, dx + cN, dy + cE, dpsi
    out[6] = min(rate, max(-rate, (cmd - s[6]) / T_servo))


@numba.njit(cache=True, inline="always")
def _rk4_step(p, s, dt, cmd, T_servo, rate, n, cN, cE, k, tmp):
    """s (7,) advanced in place by one classical RK4 step, the inputs held; k (4, 7) and tmp (7,) scratch."""
    _rhs(p, s, cmd, T_servo, rate, n, cN, cE, k[0])
    for stage in range(1, 4):
        h = dt if stage == 3 else 0.5 * dt
        for i in range(7):
            tmp[i] = s[i] + h * k[stage - 1, i]
        _rhs(p, tmp, cmd, T_servo, rate, n, cN, cE, k[stage])
    w = dt / 6.0
    for i in range(7):
        s[i] += w * (k[0, i] + 2.0 * k[1, i] + 2.0 * k[2, i] + k[3, i])


@numba.njit(cache=True)
def _sail(p, s0, n0, X_wp, Y_wp, legs, n_leg, ap, cp, noise, dt, n_steps):
    """LOS guidance + PD autopilot + RK4 (rudder command, propeller, current held over a step).

    Returns S (T, 6) [u_w, v_w, r, x, y, psi], delta (T,), n (T,), current (T, 4), leg (T,)."""
    T = n_steps + 1
    S = np.empty((T, 6))
    D = np.empty(T)
    NN = np.empty(T)
    C = np.empty((T, 4))
    LEG = np.empty(T, np.int64)
    a_f = min(1.0, dt / ap.filter_s)
    s = np.zeros(7)  # [u_w, v_w, r, x, y, psi, delta]
    s[:6] = s0
    k = np.empty((4, 7))
    tmp = np.empty(7)
    psi_f, r_f = s[5], s[2]
    n, leg = n0, 0
    for step in range(T):
        cN, cE, dcN, dcE = _current(cp, step * dt)
        S[step] = s[:6]
        D[step], NN[step], LEG[step] = s[6], n, leg
        C[step, 0], C[step, 1], C[step, 2], C[step, 3] = cN, cE, dcN, dcE
        if step == n_steps:
            break
        x, y, psi, r = s[3], s[4], s[5], s[2]
        xa, ya = X_wp[leg], Y_wp[leg]
        alpha = math.atan2(Y_wp[leg + 1] - ya, X_wp[leg + 1] - xa)
        dx, dy = x - xa, y - ya
        along = dx * math.cos(alpha) + dy * math.sin(alpha)
        cross = -dx * math.sin(alpha) + dy * math.cos(alpha)  # > 0: right of the leg
        if legs[leg] - along < ap.accept and leg < len(legs) - 1:
            leg += 1
            xa, ya = X_wp[leg], Y_wp[leg]
            alpha = math.atan2(Y_wp[leg + 1] - ya, X_wp[leg + 1] - xa)
            dx, dy = x - xa, y - ya
            cross = -dx * math.sin(alpha) + dy * math.cos(alpha)
        psi_cmd = alpha - math.atan2(cross, ap.lookahead)
        # the autopilot sees the gyro and ROT sensor, noise included, through a first-order filter (tau_f):
        # the rudder works continuously, as on a real ship, without chattering at the sample rate
        psi_f += a_f * (
            (((psi + ap.hdg_noise * noise[step, 0]) - psi_f) + math.pi) % (2.0 * math.pi) - math.pi
        )
        r_f += a_f * ((r + ap.rot_noise * noise[step, 1]) - r_f)
        err = (psi_cmd - psi_f + math.pi) % (2.0 * math.pi) - math.pi
        cmd = min(ap.max_rudder, max(-ap.max_rudder, ap.Kp * err - ap.Kd * r_f))
        n += min(ap.rps_rate * dt, max(-ap.rps_rate * dt, n_leg[leg] - n))
        _rk4_step(p, s, dt, cmd, ap.servo_s, ap.rate, n, cN, cE, k, tmp)
    return S, D, NN, C, LEG
