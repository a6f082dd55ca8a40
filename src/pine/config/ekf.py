"""Schema of the ``ekf`` group (``conf/ekf/``, :func:`pine.ekf.run_ekf`): paper sec. 2.3, eq. 6-8.

State [u v r x y psi X Y N X' Y' N' X'' Y'' N''] (eq. 6). Process noise diagonal: Q_k = diag(q^2) dt_k with q a
density per sqrt(time), so one config serves 10 Hz simulation and 1 Hz voyage data. Forces: one value per level
[F, F', F''] (length = order). Measurement noise diagonal R = diag(sigma^2), z = [u v r x y psi] (eq. 8).

**Units** (``units``). ``prime`` (default): Q, P0 and the R floor are in the MMG prime system of the ship at its
speed U0 (Yasukawa & Yoshimura 2015): forces by 1/2 rho L d U0^2, the moment by 1/2 rho L^2 d U0^2, time by
L/U0 (so force level j by F/(L/U0)^j and a density per sqrt(L/U0)), u, v by U0, r by U0/L, x, y by L, psi in
rad. :class:`pine.ekf.model.PrimeScale` converts them per ship, so one config serves a 7 m model and a 320 m
tanker. ``si``: every value in SI units, for EKF files written before prime units existed (``pine ekf-tune``
output in old run dirs) and for a user who knows the noise in SI. The R sigmas (``R.sigma``, a dataset's
``sensor_sigmas``) are always SI: they describe sensors, not the ship.
"""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class ProcessNoise:
    """q per state, in ``ekf.units``: kinematics per sqrt(time); forces one value per Gauss-Markov level.

    The prime defaults are the noise ``pine ekf-tune`` found on the KASS-proxy 10/10 zigzag with realistic
    sensors (innovation likelihood, no ground truth; ``conf/ekf/tuned_realistic.yaml``), converted to the prime
    system at the KASS-proxy's scale; the kinematic entries, to which the forces are insensitive (eq. 1-3 are
    exact given the forces), rounded to one value per kind. The same numbers serve every ship of the cross-ship
    benchmark (README "Cross-ship benchmark")."""

    u: float = 3.0e-6
    v: float = 3.0e-6
    r: float = 5.0e-6
    x: float = 1.0e-5
    y: float = 1.0e-5
    psi: float = 1.0e-6
    X: list[float] = field(default_factory=lambda: [4.0e-5, 3.0e-6, 2.4e-3])
    Y: list[float] = field(default_factory=lambda: [3.0e-4, 1.7e-2, 2.7e-3])
    N: list[float] = field(default_factory=lambda: [2.0e-5, 3.0e-6, 3.4e-2])


@dataclass
class Channels:
    """One value per measured channel: u, v, r, x, y, psi."""

    u: float
    v: float
    r: float
    x: float
    y: float
    psi: float


@dataclass
class MeasurementNoise:
    """R = diag(sigma^2). ``source``:

    - ``auto`` (default): the dataset's ``sensor_sigmas`` for the channels it gives, the rest estimated from
      the measurements (:func:`pine.ekf.model.estimate_sigmas`): never a preset the data did not choose;
    - ``sensors``: the dataset's sigmas, ``sigma`` for the channels it lacks (an error-prone fallback: a
      preset of sea-going sensors on clean data costs N R^2 0.9 on KVLCC2);
    - ``data``: estimated from the measurements; ``config``: ``sigma``.

    Every channel is then floored at ``floor`` (ideal sensors have sigma 0, and R = 0 makes the EKF
    differentiate round-off). The source used goes to the metrics (``ekf/R/source/<source>``) and metadata."""

    source: str = "auto"
    # SI [m/s, m/s, rad/s, m, m, rad], for source=config (and sensors' fallback): merchant-ship sensors
    # (SOG-derived speed 0.05 m/s, ROT 0.05 deg/s, GNSS 1.5 m, gyro 0.2 deg)
    sigma: Channels = field(
        default_factory=lambda: Channels(u=0.05, v=0.05, r=8.7e-4, x=1.5, y=1.5, psi=3.5e-3)
    )
    # smallest sigma, in ekf.units (prime: u, v / U0, r L / U0, x, y / L, psi rad)
    floor: Channels = field(
        default_factory=lambda: Channels(u=1.25e-4, v=1.25e-4, r=2.0e-4, x=6.0e-5, y=6.0e-5, psi=1.0e-4)
    )


@dataclass
class ForceLevels:
    """Prior sigma of X, Y, N and their derivatives, in ``ekf.units``, one value per level (length = order);
    the kinematic states take their R sigma."""

    X: list[float] = field(default_factory=lambda: [2.0e-3, 4.0e-4, 8.0e-4])
    Y: list[float] = field(default_factory=lambda: [2.0e-2, 4.0e-3, 8.0e-3])
    N: list[float] = field(default_factory=lambda: [1.2e-3, 2.5e-4, 5.0e-4])


@dataclass
class InitialForces:
    """The filter's start (pine.ekf.model.start_up) from its first samples (a stream buffers them).

    ``method``: ``fit`` = least-squares lines through u, v, r over the first ``fit_s`` seconds, whose slopes
    give the forces (eq. 1-3) and whose standard errors the start's own force std; ``savgol`` | ``central`` =
    the mean of eq. 1-3 on derivatives of ``window`` and ``order`` over the first ``samples`` samples, with no
    std of its own (the start before ``fit``). ``std_factor``: the force P0 is sqrt(P0^2 + (std_factor std)^2),
    so a noisy start is not trusted (0 = ``P0`` alone)."""

    method: str = "fit"  # fit | savgol | central
    # 10 s: on the 20/20 zigzag of four ships at 1x and 3x the realistic sensor noise (10 Hz), lines over 10 s
    # halve the first-100 s force error of 2 s, where 20 s gains little more and the manoeuvre bends the lines
    # (benchmarks/bench_startup.py); in seconds, so a 1 Hz log fits the same stretch as a 10 Hz simulation
    fit_s: float = 10.0
    std_factor: float = 1.0
    samples: int = 21  # savgol | central only
    window: int = 21  # savgol only
    order: int = 2  # savgol only


@dataclass
class WarmUpRule:
    """``ekf.warmup``: an estimate is valid once the filter's force std has settled (pine.ekf.warmup.WarmUp):
    at least ``window_s`` seconds after the start, and over the last ``window_s`` seconds the largest std of
    each of X, Y, N within ``ratio`` times its smallest. Valid rows are the headline metrics' rows, and
    the warm-up rows are left out where the forward filter's output trains a model. The defaults flag
    25-47 s of the 20/20 zigzag at 10 Hz on four ships at 1x and 3x the realistic noise, after which the
    std stays within 1 % of its settled value (benchmarks/bench_startup.py)."""

    window_s: float = 10.0
    ratio: float = 1.1
    # [s] valid at the latest this long after the start: the model-based filter's std follows the state through
    # the model (ekf.ship_model) and on a fast model ship never stayed within ratio (KVLCC2 L7, 20/20 zigzag)
    max_s: float = 120.0


@dataclass
class AutoTune:
    """``ekf.tune``: automatic noise tuning inside every stage that runs the EKF (pine.ekf.tune.auto_tune).

    ``mode: auto`` runs an Optuna TPE study (in memory) over log-scaled Q within +-``decades`` of the config,
    minimising the mean innovation negative log-likelihood (no ground truth) on the stage's training data, then
    filters every run with the best Q. Bounded by ``n_trials`` (deterministic with ``seed``) and by
    ``timeout_s`` (a cap: when it is hit, the result depends on the machine's speed)."""

    # off | auto: Optuna over Q by ``objective`` | em: expectation-maximisation of the diagonal Q on the RTS
    # smoother (Shumway-Stoffer; pine.ekf.tune.em_tune), the entries of ``params``, up to ``em_iterations``
    mode: str = "off"
    n_trials: int = 40
    timeout_s: float = 60.0
    decades: float = 1.0
    seed: int = 0
    # None = the force chains' top levels and the kinematic q (pine.ekf.tune.auto_params); or names like Q.X.2
    params: list[str] | None = None
    # innovation: the one-step innovation NLL | prediction: the error of horizon_s-ahead predictions of u, v, r
    # from the filtered state (pine.ekf.tune.prediction_score)
    objective: str = "innovation"
    horizon_s: float = 10.0
    em_iterations: int = 20
    # mode=em stops when no tuned q changes by more than this factor's log in one iteration
    em_tolerance: float = 0.01


@dataclass
class ShipModel:
    """``ekf.ship_model``: the ship's manoeuvring model inside the filter (pine.ekf.hull). With a model, the
    forces of eq. 1-3 are the model's f(u, v, r, delta, n) plus the force states, which become a Gauss-Markov
    residual of the same order and Q; the data need the rudder ``delta`` and revolutions ``n`` columns.

    ``source``: ``none`` (the paper's model-free filter) | ``ship`` (the stage's ship config's MMG
    coefficients) | ``file`` (a ship config YAML at ``path``, e.g. the ``ship/identified.yaml`` that
    ``pine identify`` writes) | ``train`` (``pine lag-study`` only: identified, as ``pine identify`` does, on the
    stage's own training run with its RTS labels; training may use the future). ``q_scale`` multiplies the q of the chains of the forces the model gives: the
    residual of a good model changes less than the force itself. ``forces``: the forces the model gives (the
    others keep the model-free chain of the paper)."""

    source: str = "none"  # none | ship | file | train
    path: str | None = None  # source=file: the ship YAML (relative paths from the project root)
    q_scale: float = 1.0
    # the forces the model gives: sway and yaw by default, where an identified model is strong; its surge
    # force extrapolates badly from zigzags (resistance and thrust need speed changes): add X for a trusted one
    forces: list[str] = field(default_factory=lambda: ["Y", "N"])
    # nll: q_scale (one of q_scales) chosen by the innovation likelihood on the stage's training data
    # (pine.ekf.tune.select_ship_model) | fixed: q_scale as given. The smallest is 0.1: on the run a model was
    # identified on the likelihood prefers ever smaller residual noise, and below 0.1 an identified model that
    # extrapolates badly ran away on the next manoeuvre (KVLCC2 L7, 3x noise: N R^2 0.88 at 0.1, -0.10 at 0.03)
    select: str = "nll"
    q_scales: list[float] = field(default_factory=lambda: [1.0, 0.3, 0.1])
    # source=train: the identified model enters the filter only if its force fit on the training run reaches this
    # R^2 for every force it gives; else the filter stays model-free (said in one line). The likelihood cannot
    # tell: a voyage model with Y, N fit 0.93, 0.84 won it on the training stretch and took the test's forward N
    # R^2 from -0.20 to -3.30 (pine lag-study data=synthetic_vdr experiment=voyage_realtime)
    min_fit_r2: float = 0.95


@dataclass
class EKFConfig:
    engine: str = "fast"  # fast (numba kernel) | filterpy (reference on filterpy's ExtendedKalmanFilter)
    smoother: str = "none"  # none | rts (extended Rauch-Tung-Striebel over the filtered run)
    order: int = 3  # Gauss-Markov order of each force: d^order F / dt^order = white noise (eq. 7)
    check_pd: bool = True  # stop with an error naming the step when P loses positive definiteness
    units: str = "prime"  # prime (per ship and speed: transfers between ships) | si (backward compatibility)
    Q: ProcessNoise = field(default_factory=ProcessNoise)
    R: MeasurementNoise = field(default_factory=MeasurementNoise)
    P0: ForceLevels = field(default_factory=ForceLevels)
    init: InitialForces = field(default_factory=InitialForces)
    warmup: WarmUpRule = field(default_factory=WarmUpRule)
    tune: AutoTune = field(default_factory=AutoTune)
    ship_model: ShipModel = field(default_factory=ShipModel)
