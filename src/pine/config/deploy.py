"""Schemas of the deployment stages' nodes (:mod:`pine.deploy`): the stream frame, the export source, the
NMEA stream."""

from __future__ import annotations

from dataclasses import dataclass

from pine.config.voyage import NmeaOptions


@dataclass
class FrameConfig:
    """Raw voyage fields -> states for a stream (pine.deploy.frame.FrameSpec); None = from the training run."""

    # auto | absolute (UTM-trained models) | first (x, y relative to the first fix); None: auto
    origin: str | None = None
    # projection of the training log; None = the run's voyage crs, else the first fix's zone
    crs: str | None = None
    psi0_deg: float | None = None  # heading branch reference [deg]; None = the training mean of psi
    # true_north | grid; None = the training run's voyage.heading (true_north: simulations)
    heading: str | None = None
    # field | heading; None = the training run's r source (pine.r_source tag), else field
    rot: str | None = None
    # stream heading rate (rot=heading or no ROT): polynomial fit of order rate_order over the last rate_window
    # fixes; None = the run's voyage.heading_rate (savgol window/order), else 2/1 (backward difference)
    rate_window: int | None = None
    rate_order: int | None = None
    # newest (slope at the newest fix, no delay) | center (as the voyage stage's savgol: (window-1)/2 fixes late);
    # None = center for a savgol-trained voyage model, else newest
    rate_at: str | None = None


@dataclass
class ModelSource:
    """Which trained model ``pine export`` registers: a saved model dir, a run id, or the latest run of a stage."""

    # a saved model dir (model.json + weights.pt), e.g. outputs/simulation/<date>/models/pine_lp_ld
    path: str | None = None
    run_id: str | None = None  # an MLflow run holding the model (a stage run or its nested training run)
    stage: str = "simulation"  # else: the latest FINISHED run of this stage (simulation | voyage | finetune)
    experiment: str | None = None  # restrict the search to this experiment (None: all)
    model_key: str = "pine_lp_ld"  # which model of a stage run: pine_lp_ld (PINE(L_p+L_d)) or pine_lp


@dataclass
class OnnxConfig:
    enabled: bool = True
    opset: int = 17
    # export fails if onnxruntime differs from torch by more (relative to each force's scale)
    rtol: float = 1.0e-6


@dataclass
class StreamSource:
    kind: str = "stdin"  # stdin | file | udp
    # kind=file: the NMEA file (an optional logger time stamp before each sentence is fine)
    path: str | None = None
    pace: str = "fast"  # kind=file: fast (as fast as possible) | realtime (the stream's own time stamps)
    speed: float = 1.0  # pace=realtime: playback speed factor
    host: str = "127.0.0.1"  # kind=udp: address to bind (onboard NMEA over UDP, IEC 61162-450 style)
    port: int = 10110  # kind=udp: the usual NMEA-over-UDP port
    # kind=udp: stop after this many seconds without a datagram; None = until Ctrl-C
    idle_timeout: float | None = None


@dataclass
class EstimateOutput:
    path: str = "-"  # "-" = stdout; else a file (relative paths go into the run dir)
    format: str = "csv"  # csv | jsonl
    time_format: str = "iso"  # iso (UTC, ms) | posix [s]


@dataclass
class NmeaStreamConfig(NmeaOptions):
    """``pine estimate``'s NMEA parser: the options of the batch reader (pine.config.voyage.NmeaOptions)."""


@dataclass
class StreamCheckConfig:
    """``pine estimate`` compares the model's record (deploy.json: ship, frame, sample time) with the stream."""

    # refuse: stop with one line and exit 2 | warn: one warning line, go on | off: no comparison
    on_mismatch: str = "refuse"
    # the stream's ship (a conf/ship name, e.g. nb_palmer); None = unknown, not compared
    ship: str | None = None
    # a mismatch when the stream's median fix interval is longer than rate_tolerance x the model's dt (the
    # stream would interpolate dynamics the model was trained to see); faster streams are resampled
    rate_tolerance: float = 2.0
    fixes: int = 3  # fix intervals measured before the rate is compared (estimates flow meanwhile)
