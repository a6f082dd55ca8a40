"""Schemas of the stage configs (the top-level ``conf/<stage>.yaml``): every key a stage reads, with its default.

Group nodes (ship, ekf, model, ...) are typed by their group's schema and filled by the group option the stage's
defaults list chooses (MISSING here). Nodes whose shape depends on the option (a maneuver kind, a data source)
are typed by the option's own schema (``defaults: [<kind>_schema, _self_]`` in the option file), and so is
``tracking``: the search assigns a plain mapping to each trial's tracking node, which a typed field refuses.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

from omegaconf import MISSING

from pine.config.deploy import (
    EstimateOutput,
    FrameConfig,
    ModelSource,
    NmeaStreamConfig,
    OnnxConfig,
    StreamCheckConfig,
    StreamSource,
)
from pine.config.ekf import EKFConfig
from pine.config.identify import IdentifyConfig, PredictConfig
from pine.config.model import LossConfig, ModelConfig, PhysicsConfig, TrainerConfig
from pine.config.search import SearchConfig
from pine.config.ship import ShipConfig
from pine.config.simulator import SensorsConfig, SimulatorConfig
from pine.config.voyage import (
    DatasetPath,
    SimulatedData,
    SyntheticConfig,
    VoyageConfig,
    VoyageLog,
    smoothing,
)


@dataclass
class _Stage:
    """What every stage has: its MLflow tracking node."""

    tracking: Any = MISSING


@dataclass
class _ShipStage(_Stage):
    ship: ShipConfig = MISSING  # every stage but search, export and estimate works on one ship


@dataclass
class _OneManeuver(_ShipStage):
    """The nodes of a stage that simulates one maneuver (or reads a dataset instead)."""

    simulator: SimulatorConfig = MISSING
    maneuver: Any = MISSING
    sensors: SensorsConfig = MISSING


@dataclass
class SimulateStage(_OneManeuver):
    """pine simulate-maneuver: one maneuver with exact ground-truth forces -> a contract dataset."""

    output: str = "dataset.parquet"  # file name in the run dir (.parquet or .csv)
    figure: bool = True  # Fig. 3-like time series, logged to MLflow


@dataclass
class _Filtered(_OneManeuver):
    """A stage that runs the EKF on a dataset (data.path) or on the simulated maneuver."""

    ekf: EKFConfig = MISSING
    data: DatasetPath = field(default_factory=DatasetPath)


@dataclass
class EKFStage(_Filtered):
    """pine ekf: EKF (+ RTS smoother) force estimates and pseudo-labels on a dataset (or a simulated maneuver)."""

    output: str = "dataset_ekf.parquet"  # labelled dataset in the run dir (.parquet or .csv)
    figure: bool = True  # Fig. 4-like X, Y, N against the truth, logged to MLflow


@dataclass
class TuneConfig:
    n_trials: int = 150  # finished trials the study should hold (a rerun with the same study resumes to this)
    # None = every Q entry (+ every R sigma when tune_R); or a list like [Q.u, Q.X.2, R.psi]
    params: list[str] | None = None
    tune_R: bool = False
    # search each value log-uniformly within 10^-decades .. 10^decades of its config value
    decades: float = 2.0
    seed: int = 0
    # None = ekf-tune-<ship>-<data file stem, or maneuver-sensors when simulated>
    study_name: str | None = None
    # None = sqlite optuna.db next to the MLflow SQLite DB (mlruns/optuna.db by default)
    storage: str | None = None


@dataclass
class EKFTuneStage(_Filtered):
    """pine ekf-tune: Optuna over log-scaled diagonal Q (optionally R), minimising the innovation NLL."""

    train_fraction: float = 0.75  # tune on the first 75 % in time (pine.data.chronological_split)
    tune: TuneConfig = field(default_factory=TuneConfig)
    # <run dir>/ekf/<output>.yaml: use with hydra.searchpath=[file://<run dir>] ekf=<output>
    output: str = "tuned"


@dataclass
class _Training(_ShipStage):
    """The nodes of a stage that trains PINE on EKF labels (fit_pine)."""

    ekf: EKFConfig = MISSING
    physics: PhysicsConfig = MISSING
    model: ModelConfig = MISSING
    loss: LossConfig = MISSING
    trainer: TrainerConfig = MISSING
    seed: int = 0


@dataclass
class _Study(_Training):
    """Training on the simulation study's runs (pine.simulated.prepare_simulation): a training and a test
    maneuver simulated (or datasets), optionally smoothed, with EKF or RTS labels."""

    simulator: SimulatorConfig = MISSING
    train_maneuver: Any = MISSING
    test_maneuver: Any = MISSING
    sensors: SensorsConfig = MISSING
    data: SimulatedData = MISSING
    smooth: Any = smoothing("smoothing of PINE's u, v, r after the EKF: an offline estimator then")
    labels: str = "ekf"  # ekf (forward filter, the paper) | rts (RTS-smoothed EKF forces as L_d labels)


@dataclass
class CompareCase:
    """One more study run by the same ``pine simulation-study`` command (``compare.<name>``): the stage config
    composed with ``overrides``; what that changes against the stage's default config is applied to the
    command's own config (pine.stages.simulation.compare_config)."""

    overrides: list[str] = field(default_factory=list)  # e.g. [experiment=paper_sim]
    # the printed table (and figure) it joins: main (the command's own study) or its own name (a new table)
    table: str = "main"
    methods: list[str] = field(default_factory=lambda: ["pine_lp", "pine_lp_ld"])  # PINE trainings it runs
    label: str = ""  # column prefix in a joined table, e.g. "paper cfg" -> "paper cfg PINE(L_p+L_d)"
    title: str = ""  # heading of the case's own table (table = its name)


@dataclass
class SimulationStage(_Study):
    """pine simulation-study: paper sec. 3 (simulate, EKF, PINE(L_p) and PINE(L_p+L_d), Table 3)."""

    figures: bool = True  # Fig. 4, 5, 6 and parity plots as MLflow artifacts (and PNGs in the run dir)
    log_models: bool = True  # each trained model logged to MLflow with a signature
    # more studies in the same command, each a nested MLflow run and a table (experiment=sim_story sets three)
    compare: dict[str, CompareCase] = field(default_factory=dict)
    # processes that run the compare cases beside the command's own study (0: one after another, in process)
    workers: int = 2


@dataclass
class VoyageStage(_Training):
    """pine voyage: paper sec. 4, a voyage log in, forces out."""

    voyage: VoyageConfig = MISSING
    data: VoyageLog = MISSING
    # None (data=auto chooses no ship option): the ship's particulars come from the log's AIS static data, else
    # they are estimated from its speeds (pine.voyage.vessel; every assumption in voyage_notes.txt)
    ship: ShipConfig | None = None
    figures: bool = True  # Fig. 7 (states), Fig. 8 (loss), Fig. 9 (test forces) and parity (with truth)


@dataclass
class SyntheticOutput:
    log: str = "voyage_log.parquet"  # in the run dir (.parquet or .csv)
    truth: str = "voyage_truth.parquet"


@dataclass
class SimulateVoyageStage(_ShipStage):
    """pine simulate-voyage: a synthetic voyage log (1 Hz) and its true forces in a separate file."""

    synthetic: SyntheticConfig = MISSING
    output: SyntheticOutput = field(default_factory=SyntheticOutput)
    # also copied here (relative to the project root; None = run dir only), where data=synthetic_voyage looks
    export_dir: str | None = "outputs/synthetic_voyage"
    figure: bool = True


@dataclass
class SearchStage(_Stage):
    """pine search: an Optuna study over the config of another stage."""

    search: SearchConfig = MISSING


@dataclass
class ExportStage(_Stage):
    """pine export: a trained model -> the MLflow model registry (pyfunc) and model.onnx."""

    source: ModelSource = field(default_factory=ModelSource)
    # registered model name; None = pine-<ship> (simulation runs, paths), pine-<ship>-<stage> otherwise
    name: str | None = None
    alias: str | None = "champion"  # alias set on the new version (None: none)
    # model sample time [s] for the stream; None = the training run's (voyage.dt / simulator.dt)
    dt: float | None = None
    frame: FrameConfig = field(default_factory=FrameConfig)
    onnx: OnnxConfig = field(default_factory=OnnxConfig)
    verify: bool = True  # load models:/<name>@<alias> back with mlflow.pyfunc and compare


@dataclass
class EstimateStage(_Stage):
    """pine estimate: real-time force estimates from an NMEA 0183 stream, one line per estimate."""

    model_uri: str = "models:/pine-kass@champion"  # a registered model URI, or a saved model / export run dir
    source: StreamSource = field(default_factory=StreamSource)
    output: EstimateOutput = field(default_factory=EstimateOutput)
    # one estimate per model time step (linear interpolation between fixes); false: per fix
    resample: bool = True
    dt: float | None = None  # grid step [s]; None = the model's (exported with it)
    # a longer gap between fixes restarts the grid and the history; None = 10 dt
    max_gap_s: float | None = None
    backend: str = "onnx"  # onnx (the exported graph, onnxruntime) | torch (PineModel.export_module)
    # overrides of the exported frame (None = as exported)
    frame: FrameConfig = field(default_factory=FrameConfig)
    nmea: NmeaStreamConfig = field(default_factory=NmeaStreamConfig)
    check: StreamCheckConfig = field(default_factory=StreamCheckConfig)
    log_run: bool = True  # record the stream's counts and latency as an MLflow run (pine-estimate)


@dataclass
class RegisterConfig:
    name: str | None = None  # e.g. pine-kvlcc2: register the fine-tuned model (pyfunc) under this name
    alias: str | None = "champion"


@dataclass
class FinetuneStage(_Study):
    """pine finetune: a registered model trained further on another ship, against an equal-budget scratch run.
    The simulated data path is pine simulation-study's (smooth and labels included); a voyage data config is
    read with the voyage group."""

    voyage: VoyageConfig = MISSING
    data: Any = MISSING  # data=simulated (SimulatedData) or a voyage log config (VoyageLog)
    # registered model URI (pine export) or a saved model directory
    base_model: str = "models:/pine-kass@champion"
    # input standardization: base | refit (on the target data) | auto (refit when a target feature lies > 10
    # base std away, e.g. UTM x, y vs. a simulation frame)
    inputs: str = "auto"
    register: RegisterConfig = field(default_factory=RegisterConfig)


@dataclass
class LagStudyStage(_Study):
    """pine lag-study: window models (real-time PINE) at each lag against the forward EKF, the fixed-lag
    smoother of the same lag and the batch RTS smoother, on simulated runs or a voyage data config."""

    voyage: VoyageConfig = MISSING
    data: Any = MISSING  # data=simulated (SimulatedData) or a voyage log config (VoyageLog) with a truth
    lags_s: list[float] = field(default_factory=lambda: [0.0, 1.0, 2.0, 5.0, 10.0, 30.0])  # [s]; batch = RTS
    figures: bool = True  # tradeoff.png (R^2, NRMSE vs lag) and bands_lag_<l>.png, logged to MLflow
    band_lags_s: list[float] = field(default_factory=lambda: [0.0, 5.0])  # lags drawn with their 95 % bands
    band_samples: int = 3000  # samples of the test stretch drawn in the band figures (the start of it)


@dataclass
class IdentifyStage(_Filtered, _Training):
    """pine identify: MMG coefficients from a labelled run (data.path, or the training maneuver simulated), with
    bootstrap intervals, and the validation maneuvers predicted by the identified model. ``physics``, ``model``,
    ``loss``, ``trainer``, ``seed`` and ``smooth``: the PINE trained on the run for ``identify.labels=pine``
    (pine.identify.labels.with_pine_labels; unused with the other label sources)."""

    identify: IdentifyConfig = MISSING
    # data=runs (IdentifyData: contract datasets, or none = simulate the maneuvers) or a voyage log config with the
    # rudder and revolutions (VoyageLog): its training range identifies, its test range is predicted open loop
    data: Any = MISSING
    voyage: VoyageConfig = MISSING  # how a voyage log is read and split (data=<voyage log config>)
    smooth: Any = smoothing("smoothing of PINE's u, v, r after the EKF (identify.labels=pine only)")
    # chronological train / validation split of the run for the PINE training (identify.labels=pine)
    pine_train_fraction: float = 0.75
    # more label sources (rts, ekf, pine, truth) identified from the same run and compared by the models they
    # yield: one row each in estimators.csv (metrics compare/<source>/...); the outputs are identify.labels'
    compare_labels: list[str] = field(default_factory=list)
    # validation maneuvers (maneuver configs) simulated with the ship config's reference model and the sensors;
    # without a reference model (mmg: null) give measured runs in validation_data instead
    validation: dict[str, Any] = field(default_factory=dict)
    # measured runs (contract datasets) predicted as well, named by their file stem
    validation_data: list[str] = field(default_factory=list)
    predict: PredictConfig = field(default_factory=PredictConfig)
    figures: bool = True


@dataclass(frozen=True)
class Stage:
    """One stage, its one record: the CLI ``name`` (and old ``aliases``), its ``config`` (conf/<config>.yaml, the
    entry point pipelines/<config>.py and the run dir outputs/<config>/), the ``schema`` of that config, the
    library's ``run`` as ``module:function`` and the one-line ``help``. The CLI, the entry points, the schema
    registration and the MLflow experiment description all read :data:`STAGES`."""

    name: str
    config: str
    schema: type
    run: str
    help: str
    aliases: tuple[str, ...] = ()
    tracking: str | None = None  # the name its MLflow runs carry (pine.tracking.stage_run), if not ``config``

    @property
    def tracking_name(self) -> str:
        """The stage name of its MLflow runs: experiment ``pine-<tracking_name>`` unless tracking.experiment."""
        return self.tracking or self.config

    def load(self) -> Callable:
        """The stage's ``run(cfg, out)`` -> its result (a :class:`pine.stages.report.StageResult`) or metrics
        (imported only when the stage runs)."""
        module, func = self.run.split(":")
        return getattr(importlib.import_module(module), func)


# `simulate` and `simulation` were easy to mix up: the one-maneuver stage is simulate-maneuver and the paper's
# study simulation-study; the old names stay aliases for one release (pine --help says so).
STAGES: tuple[Stage, ...] = (
    Stage(
        "simulate-maneuver",
        "simulate",
        SimulateStage,
        "pine.stages.simulate:run",
        "one MMG maneuver: dataset with exact forces, zigzag figures, Fig. 3",
        aliases=("simulate",),
    ),
    Stage(
        "ekf",
        "ekf",
        EKFStage,
        "pine.stages.ekf:run",
        "EKF (+ RTS smoother) force estimates, pseudo-labels X_ekf, Y_ekf, N_ekf",
    ),
    Stage(
        "ekf-tune",
        "ekf_tune",
        EKFTuneStage,
        "pine.stages.ekf_tune:run",
        "Optuna tuning of the EKF noise (innovation likelihood)",
        tracking="ekf-tune",
    ),
    Stage(
        "simulation-study",
        "simulation",
        SimulationStage,
        "pine.stages.simulation:run",
        "paper sec. 3: simulate, EKF, train PINE(L_p) and PINE(L_p+L_d), Table 3",
        aliases=("simulation",),
    ),
    Stage(
        "search",
        "search",
        SearchStage,
        "pine.search:run_search",
        "Optuna architecture search (paper grid, voyage grid, TPE)",
    ),
    Stage(
        "voyage",
        "voyage",
        VoyageStage,
        "pine.stages.voyage:run_voyage",
        "paper sec. 4: voyage log in, forces out",
    ),
    Stage(
        "simulate-voyage",
        "simulate_voyage",
        SimulateVoyageStage,
        "pine.stages.simulate_voyage:run",
        "synthetic 66 h voyage log with true forces",
    ),
    Stage(
        "export",
        "export",
        ExportStage,
        "pine.stages.export:run",
        "register a trained model in the MLflow registry, write ONNX",
    ),
    Stage(
        "estimate",
        "estimate",
        EstimateStage,
        "pine.stages.estimate:run",
        "real-time force estimates from an NMEA stream",
    ),
    Stage(
        "finetune",
        "finetune",
        FinetuneStage,
        "pine.stages.finetune:run",
        "fine-tune a registered model on another ship's data",
    ),
    Stage(
        "lag-study",
        "lag_study",
        LagStudyStage,
        "pine.stages.lag_study:run",
        "real-time PINE vs the fixed-lag smoother at each lag: R^2, NRMSE, 95 % coverage",
    ),
    Stage(
        "identify",
        "identify",
        IdentifyStage,
        "pine.stages.identify:run",
        "MMG coefficients from force labels of maneuvers or a voyage log (prior, bootstrap), held-out runs predicted",
    ),
)

# config name (conf/<name>.yaml) -> schema, stored as <name>_schema
STAGE_SCHEMAS = {s.config: s.schema for s in STAGES}


def stage_named(name: str) -> Stage | None:
    """The stage a CLI name, an alias or a config name refers to."""
    for s in STAGES:
        if name in (s.name, s.config, *s.aliases):
            return s
    return None
