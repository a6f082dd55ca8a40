"""Schemas of the ``voyage``, ``data`` and ``synthetic`` groups (:mod:`pine.voyage`), and of the smoothing
option that ``voyage.smooth`` and the simulation stage's ``smooth`` share (:mod:`pine.ekf.smoothing`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING


def smoothing(doc: str):
    """The ``smooth`` option: None (off) or a SmoothConfig mapping. Typed as Any with the schema in its metadata,
    because OmegaConf cannot set a null typed node from the command line (``smooth={sigma_s: 4}``);
    :func:`pine.config.check` checks it against SmoothConfig."""
    return field(default=None, metadata={"schema": SmoothConfig, "doc": doc})


@dataclass
class SmoothConfig:
    """Zero-phase smoothing of PINE's u, v, r after the EKF (pine.ekf.smoothing.smooth_states): (1 - w) x a
    Gaussian of the measured states + w x the EKF's RTS-smoothed states (w > 0 needs ekf.smoother=rts)."""

    sigma_s: Any = MISSING  # [s] one number or {u, v, r}
    rts_weight: Any = 0.0  # w in [0, 1], one number or {u, v, r} (a state it does not name: 0)


@dataclass
class HeadingRate:
    """r from the heading: derivative of the unwrapped psi on the resampled grid."""

    method: str = "savgol"  # central | savgol
    window: int = 11  # [samples]
    order: int = 2


@dataclass
class TimeRange:
    start: str | None = None  # UTC, ISO 8601
    end: str | None = None


@dataclass
class CurrentFilter:
    """The sea-current filter (pine.ekf.current.run_current_filter): earth-frame current c_N, c_E as first-order
    Gauss-Markov processes, the speed log's scale error k and offset b as slow random walks; the measurements
    are STW = (1 + k) (u_ground - c_u(psi)) + b and, on steady legs, the drift v_ground = c_v(psi)."""

    tau_s: float = 21600.0  # [s] Gauss-Markov time constant of each current component (a tide turns in ~6 h)
    sigma_kn: float = 1.0  # [kn] stationary std per component: the prior, where an unseen one stays
    scale_sigma: float = 0.05  # [-] prior std of the log scale error k
    scale_drift: float = 1.0e-4  # [-] random-walk std of k per hour
    offset_sigma_kn: float = 0.1  # [kn] prior std of the log offset b
    offset_drift_kn: float = 0.01  # [kn] random-walk std of b per hour
    stw_sigma_kn: float = 0.03  # [kn] 1 sigma noise of one STW update (a block mean)
    # [kn] the drift reading: on a steady leg the sway through the water is ~0, so the over-ground sway is the
    # cross-heading current; its sigma is the leeway the reading allows (wind pushes a ship sideways: raise it
    # for a windy log; 0: no drift reading, the cross-heading current then only from heading changes)
    drift_sigma_kn: float = 0.1
    steady_rot_deg_min: float = 3.0  # [deg/min] a block is a steady leg while |ROT| stays below this
    average_s: float = 120.0  # [s] readings per update (u is a noisy regressor of k); 0: every sample
    smoother: str = "rts"  # rts: RTS-smoothed (offline, continuous) | none: the forward filter


@dataclass
class VoyageConfig:
    """Log -> body-frame states (pine.voyage.frames.log_to_states) and the train/test choice of pine voyage."""

    # projected CRS for x (North), y (East); None = UTM zone of the first fix (one zone)
    crs: str | None = None
    # grid: psi = HDG + meridian convergence, so dx/dt = u cos psi - v sin psi holds in the UTM grid |
    # true_north: psi = HDG (the paper)
    heading: str = "grid"
    # [s] resample step inside a segment (paper: 1 s); auto = from the fixes' median interval
    # (pine.voyage.frames.sample_time_of); None = the log's own times. Typed Any for the word auto.
    dt: Any = 1.0
    max_gap: float = 60.0  # [s] a longer gap between fixes ends a segment; never interpolated across
    min_segment: float = 300.0  # [s] shorter segments are dropped (warned, counted)
    min_speed_kn: float = 2.0  # [kn] below: COG undefined, samples flagged low_speed and kept out of training
    rot: str = "auto"  # field | heading | auto (field unless it carries no information, then heading rate)
    heading_rate: HeadingRate = field(default_factory=HeadingRate)
    train: TimeRange = field(
        default_factory=TimeRange
    )  # UTC range of the training stretch (none: train_fraction)
    test: TimeRange = field(default_factory=TimeRange)
    # without ranges: the first half of the voyage's duration trains, the rest tests
    train_fraction: float = 0.5
    # PINE pseudo-labels: ekf (forward filter, the paper) | rts (RTS-smoothed; ekf.smoother=rts)
    labels: str = "ekf"
    val_fraction: float = 0.25  # last 25 % of the training stretch (chronological) validates (paper sec. 4)
    min_train_samples: int = 600  # a training stretch shorter than this is an error (the model needs more)
    min_test_samples: int = 20
    smooth: Any = smoothing("offline smoothing of PINE's inputs (README 'PINE on 1 Hz logs')")
    # what is known of a ship otherwise derived from the log (no ship config: pine.voyage.vessel.ship_from_log):
    # {L: 40} [m] (also B, d [m], C_b); the rest is scaled from it by the hull form, flagged as guessed.
    # `pine voyage data.path=LOG ship.L=40` (no ship=) sets it
    ship_given: Any = None  # typed Any: OmegaConf cannot set a null typed dict from the command line
    # sea current from the speed through water (pine.ekf.current): auto = when the log has STW | on (a log without
    # STW is refused) | off. With it, PINE's u, v are water-relative; the EKF labels stay over ground
    current: str = "auto"
    current_filter: CurrentFilter = field(default_factory=CurrentFilter)


@dataclass
class SimulatedData:
    """Datasets of the simulation stage (``data=simulated``): None = simulate the train_maneuver / test_maneuver
    runs; a path = a contract dataset (.parquet/.csv) instead."""

    # training run (paper: 10/10 zigzag), split chronologically into train/validation
    train: str | None = None
    test: str | None = None  # unseen test run (paper: 20/20 zigzag)
    train_fraction: float = 0.75


@dataclass
class NmeaOptions:
    """The NMEA parser's options (pine.voyage.nmea.NmeaAssembler) that the batch reader (``data``) and the
    stream (``pine estimate``, ``nmea``) share: one home, so that a log trains and streams alike."""

    require_checksum: bool = True  # a sentence without *hh counts as bad
    max_sog_kn: float = 60.0  # sentinel limits: larger values count as bad
    max_rot_deg_min: float = 720.0
    # auto: the logger time stamp before each sentence when present, else the sentences' UTC | sentence: always
    # the NMEA UTC (RMC/ZDA date, RMC/GGA time) | logger: always the prefix
    time_source: str = "auto"
    # nmea, n2k: a magnetic heading without variation (HDG without it when no RMC carries one; PGN 127250
    # magnetic without it) made true with: auto = the IGRF declination at the fix's date and position
    # (pine.voyage.declination; the range goes into the notes) | a number [deg, E positive]. A variation field
    # (HDG, RMC) present wins. Typed Any for the word auto.
    declination: Any = "auto"


@dataclass
class VoyageLog(NmeaOptions):
    """A voyage log (``data=<log>``, pine.voyage.readers.read_log): the keys of every reader in one schema, so a
    config for your own log sets ``reader`` and the reader's own keys (and a typo in any key is refused)."""

    name: str = "voyage"
    # auto (detected from the file, pine.voyage.detect) | table (CSV/Parquet) | dma_ais | nmea | ais_nmea | n2k
    reader: str = "auto"
    path: str = MISSING  # absolute or relative to the project root
    truth: str | None = None  # a file with time, X, Y, N (+ exact states): scores against the truth
    # the AIS vessel to read (dma_ais, ais_nmea, table with an MMSI column; needed when the file holds several
    # and no !AIVDO names the own ship: the error lists them); with an NMEA 0183 or NMEA 2000 log that also
    # carries AIS, data.mmsi reads that AIS target instead of the own ship; refused where the file has none of it
    mmsi: int | None = None
    # nmea: the options of pine.voyage.nmea.NmeaAssembler (readers.NMEA_OPTIONS), the parser pine estimate streams with
    max_age_s: float = 1.5  # HDT/VTG/ROT within this many seconds of the position fix
    # nmea, n2k: the talker / NMEA 2000 source per quantity ({pos: GP, hdg: "52/yaw", clock: GP, ...}); a quantity
    # not named takes the talker with the most readings in the file (the others are counted, not mixed)
    sources: dict[str, str] | None = None
    # table: log column -> file column (time, lat, lon, sog, cog, hdg, rot; rot may be None), units and time format
    columns: dict[str, str | None] | None = None
    units: dict[str, str] | None = None  # sog kn|m/s|km/h, cog/hdg deg|rad, rot deg/min|deg/s|rad/s
    time_format: str | None = None  # None: ISO 8601 / datetime column
    time_zone: str = "UTC"
    mmsi_column: str | None = None
    # a missing file is simulated first (pine simulate-voyage) with the synthetic scenario ``synthetic``
    generate_if_missing: bool = False
    # the scenario, composed from the synthetic group (``- /synthetic@data.synthetic: korea`` in the data config)
    synthetic: SyntheticConfig | None = None


@dataclass
class DatasetPath:
    """``data`` of the EKF stages: a contract dataset, or None = simulate ship / maneuver / sensors."""

    path: str | None = None  # .parquet / .csv; `pine ekf data=PATH` passes it on as data.path=PATH


@dataclass
class IdentifyData(DatasetPath):
    """``data`` of pine identify: one contract dataset (``path``), several (``paths``: each filtered on its own,
    identified together), or None = simulate the maneuver(s)."""

    paths: list[str] = field(default_factory=list)


@dataclass
class Autopilot:
    Kp: float = 1.5  # rudder [rad] per heading error [rad]
    Kd: float = 40.0  # rudder [rad] per yaw rate [rad/s]
    max_rudder_deg: float = 20.0  # the rudder rate is the ship's (rudder_rate_deg_s)
    lookahead_m: float = 3000.0  # line-of-sight guidance on each leg
    accept_m: float = 1500.0  # next waypoint inside this distance
    servo_s: float = 2.0  # steering gear time constant [s]
    filter_s: float = 10.0  # low-pass of the measured heading and ROT the autopilot steers on [s]


@dataclass
class TidalCurrent:
    """Uniform current: a tidal ellipse (major axis ``amplitude_kn`` along ``direction_deg``, minor axis
    ``minor_kn`` 90 deg clockwise from it, a quarter period later: a rotating tide) plus a steady current."""

    amplitude_kn: float = 0.3
    direction_deg: float = 20.0
    period_h: float = 12.42  # M2 tide
    mean_kn: float = 0.1
    mean_direction_deg: float = 60.0
    minor_kn: float = 0.0  # 0: a rectilinear tide; > 0: the vector turns clockwise, < 0 anticlockwise


@dataclass
class SpeedLog:
    """The synthetic speed log (STW, column ``stw`` [kn]): (1 + scale_error) u_water + offset + noise, u_water
    the true surge through the water. Off: the log has no STW."""

    enabled: bool = False
    scale_error: float = 0.0  # [-] e.g. 0.03: the log reads 3 % high
    offset_kn: float = 0.0
    noise_kn: float = 0.05  # 1 sigma white noise
    resolution_kn: float = 0.01  # rounding step; 0: none


@dataclass
class Recorder:
    """The synthetic voyage data recorder's rudder and engine response (columns ``rudder`` [deg, + starboard] and
    ``rpm`` [1/min]), as a VDR records them by regulation: the true rudder angle and revolutions, rounded to the
    indicator's step, no noise. Off: the log has neither (an AIS or GNSS log)."""

    enabled: bool = False
    rudder_resolution_deg: float = 0.1
    rpm_resolution: float = 0.1


@dataclass
class VoyageSensors:
    """1 sigma white noise of the synthetic log (pine.voyage.synthetic.VoyageSensors) and its resolution."""

    position_m: float = 1.0
    velocity_kn: float = 0.05  # per axis; SOG and COG derive from the noisy velocity
    heading_deg: float = 0.1
    rot_deg_min: float = 0.5
    # the log's rounding step {lat, lon [deg], sog [kn], cog, hdg [deg], rot [deg/min]}; None: no rounding
    resolution: dict[str, float] | None = field(
        default_factory=lambda: {
            "lat": 1.0e-7,
            "lon": 1.0e-7,
            "sog": 0.01,
            "cog": 0.01,
            "hdg": 0.01,
            "rot": 0.1,
        }
    )
    seed: int = 0


@dataclass
class SyntheticConfig:
    """A synthetic voyage (pine.voyage.synthetic.simulate_voyage); defaults are the library's."""

    name: str = MISSING
    start: str = "2025-05-17T12:00:00Z"
    duration_h: float = 66.0
    dt: float = 1.0  # [s] RK4 step = log interval
    # None = pine.voyage.synthetic.KOREA_ROUTE; else [[lat, lon], ...] [deg]
    waypoints: list[Any] | None = None
    speed_kn: Any = "auto"  # auto: the mean speed that sails the route in duration_h; or a number [kn]
    leg_speed_factors: list[float] = field(default_factory=lambda: [1.0])  # per leg (cycled)
    rps_rate: float = 0.005  # [1/s^2] propeller revolution change rate at a speed change
    autopilot: Autopilot = field(default_factory=Autopilot)
    current: TidalCurrent = field(default_factory=TidalCurrent)
    sensors: VoyageSensors = field(default_factory=VoyageSensors)
    log: SpeedLog = field(default_factory=SpeedLog)  # the speed log (STW); off by default
    recorder: Recorder = field(default_factory=Recorder)  # rudder and rpm in the log; off by default
    gaps: list[Any] = field(default_factory=list)  # [{start: UTC, hours: h}]: logging interruptions
