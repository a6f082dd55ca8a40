"""The one voyage data preparation: ingest -> states -> split -> EKF labels -> smoothing -> pseudo-labels -> train/val.

``prepare_voyage(cfg)`` is everything before training for a voyage data config (``data=synthetic_voyage``,
``data=ferry_ais``, ...; groups ``voyage``, ``ekf``, ``ship``): ``pine voyage``, ``pine finetune`` with a voyage
data config and ``pine search search=voyage_grid`` all call it, so they train on the same tables. It logs nothing
to MLflow. The steps:

1. ``ingest``: read the log (``data`` group; the synthetic scenario ``data.synthetic`` is sailed first when
   ``data.generate_if_missing`` finds no log) and the optional truth file; without a ship config (``data=auto``
   chooses none) the ship comes from the log (:func:`pine.voyage.vessel.ship_from_log`, every assumption noted),
   after the checks that need no ship (speed, heading, duration: steps 2-3), so a log that cannot be used says
   why before it asks for a ship;
2. :func:`pine.voyage.frames.log_to_states` (eq. 4-5; ``voyage.dt=auto`` takes the sample time from the fixes)
   and the truth forces at the state times; with STW and ``voyage.current`` (auto | on | off) the sea current
   and the speed log's error (:func:`pine.voyage.current.with_current`, before the force EKF);
3. the train/test ranges (``voyage.train``/``voyage.test``, else ``voyage.train_fraction`` of the duration),
   contiguous pieces, the longest train piece; windows that do not fit (:func:`fit_windows`): the physics
   Savitzky-Golay window is shortened to the training stretch, test pieces shorter than it are dropped (counted);
4. the EKF (+ RTS) on each piece with the measured states (:func:`label_piece`); a test piece on which the filter
   diverges is dropped (counted), a diverging training stretch is an input error naming the cause;
5. with the current, PINE's u, v become water-relative (:func:`pine.voyage.current.water_relative`; the EKF
   labels stay over ground); ``voyage.smooth``: PINE's u, v, r smoothed after the EKF; ``voyage.labels``: ekf or rts pseudo-labels
   (:func:`pine.data.labels.with_labels`);
6. the chronological split, the last ``voyage.val_fraction`` validating (steps 5-6: :func:`training_tables`).
"""

from __future__ import annotations

import dataclasses
import logging
import time
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

from pine.config import typed
from pine.config.model import PhysicsConfig
from pine.config.voyage import VoyageConfig, VoyageLog
from pine.data import chronological_split, has_forces
from pine.data.labels import with_labels
from pine.ekf import run_ekf
from pine.ekf.filter import EKFDivergedError, filter_table
from pine.ekf.model import resolve
from pine.ekf.smoothing import smooth_config, smooth_states, with_rts_states
from pine.ekf.tune import auto_tune
from pine.errors import VoyageInputError
from pine.paths import resolve_path
from pine.schema import FORCES, KNOT, RTS, TRUE
from pine.voyage import segments as seg
from pine.voyage.current import CURRENT, score_current, water_relative, with_current
from pine.voyage.frames import log_to_states
from pine.voyage.readers.dispatch import read_log
from pine.voyage.scenario import synthetic_voyage, write_synthetic
from pine.voyage.vessel import ship_from_log

log = logging.getLogger("pine.voyage")


def load_ship(cfg):
    """The ship of the stage; a ship config without m/I_zz is estimated from L, B, d, C_b (assumption logged).
    None when the stage has no ship config (``data=auto`` without ``ship=``): the ship then comes from the log."""
    if cfg.get("ship") is None:
        return None
    return instantiate(cfg.ship)  # pine.ship.Ship logs the estimate and its assumption


def ship_for_log(log_df: pd.DataFrame, report, vcfg: VoyageConfig, notes: list, info: dict):
    """The ship of a stage without a ship config: the one :func:`pine.voyage.vessel.ship_from_log` derives from the
    log's AIS static data and speeds; its notes go to ``notes`` and its values to ``info['ship_from_log']``."""
    ship, ship_notes, params = ship_from_log(
        report.vessel,
        log_df["sog"].to_numpy(float),
        vcfg.min_speed_kn,
        source=report.source,
        given=vcfg.ship_given,
    )
    for n in ship_notes:
        log.warning("%s: %s", report.source, n)
    notes.extend(ship_notes)
    info["ship_from_log"] = params
    return ship


def _generate(scenario, ship, path, truth_path) -> float:
    """Sail ``scenario`` (``data.synthetic``) with ``ship`` into ``path`` (and ``truth_path``); the wall time [s]."""
    if scenario is None:
        raise VoyageInputError(
            str(path), "no such file, and data.generate_if_missing has no scenario data.synthetic to sail"
        )
    log.warning(
        "%s does not exist: simulating the synthetic voyage %r first (pine simulate-voyage)",
        path,
        scenario.name,
    )
    t0 = time.perf_counter()
    log_df, truth, info = synthetic_voyage(ship, scenario)
    write_synthetic(log_df, truth, info, path, truth_path or path.with_name("voyage_truth.parquet"))
    return time.perf_counter() - t0


def ingest(cfg: DictConfig, ship=None) -> tuple[pd.DataFrame, Any, pd.DataFrame | None, dict]:
    """(log, read report, truth table or None, metrics). Generates the synthetic voyage ``data.synthetic`` first
    when the data config asks for it (``data.generate_if_missing``) and the file is not there."""
    data = typed(VoyageLog, cfg.data)  # every reader key, with the schema's defaults
    path = resolve_path(data.path)
    truth_path = resolve_path(data.truth) if data.truth else None
    metrics: dict[str, float] = {}
    if not path.exists() and data.generate_if_missing:
        metrics["simulate_voyage/wall_s"] = _generate(data.synthetic, ship, path, truth_path)
    if not path.exists():
        hint = " (run `pine simulate-voyage` first)" if "synthetic" in data.name else ""
        raise VoyageInputError(str(path), f"no such file{hint}")
    t0 = time.perf_counter()
    log_df, report = read_log(dataclasses.replace(data, path=str(path)))
    metrics["time/read_s"] = time.perf_counter() - t0
    metrics.update(report.metrics("ingest"))
    truth = None
    if truth_path is not None:
        if not truth_path.exists():
            raise VoyageInputError(str(truth_path), "the truth file named by data.truth does not exist")
        truth = (
            pd.read_parquet(truth_path)
            if truth_path.suffix.lower() == ".parquet"
            else pd.read_csv(truth_path, parse_dates=["time"])
        )
        truth["time"] = pd.to_datetime(truth["time"], utc=True).astype("datetime64[ns, UTC]")
    return log_df, report, truth, metrics


def attach_truth(table: pd.DataFrame, truth: pd.DataFrame | None, tol_s: float = 0.01) -> pd.DataFrame:
    """Truth X, Y, N at the table's times (nearest within ``tol_s``), and the true current as c_north_true,
    c_east_true when the truth has it; rows without truth get NaN."""
    if truth is None:
        return table
    extra = [c for c in CURRENT if c in truth]
    side = truth[["time", *FORCES, *extra]].rename(columns={c: c + TRUE for c in extra}).sort_values("time")
    side["time"] = pd.to_datetime(side["time"], utc=True).astype("datetime64[ns, UTC]")
    left = table[["time"]].reset_index()
    left["time"] = left["time"].astype("datetime64[ns, UTC]")
    merged = pd.merge_asof(
        left, side, on="time", direction="nearest", tolerance=pd.Timedelta(seconds=tol_s)
    ).set_index("index")
    out = table.copy()
    for f in [*FORCES, *(c + TRUE for c in extra)]:
        out[f] = merged[f].to_numpy()
    return out


def label_piece(piece: pd.DataFrame, ekf, dt: float, source: str) -> pd.DataFrame:
    """One contiguous piece with the EKF pseudo-labels X_ekf, ... (and, with ekf.smoother=rts, X_rts, ... and
    the RTS-smoothed states u_rts, v_rts, r_rts: one of the two smoothers voyage.smooth can average)."""

    res = run_ekf(filter_table(piece, ekf), ekf, dt=dt, source=source)
    return with_rts_states(res.label(piece.reset_index(drop=True)), res)


@dataclass
class VoyageData:
    """What :func:`prepare_voyage` makes of a voyage, once per process: everything before training.

    ``train``/``val``: the chronological split of the labelled (and, with voyage.smooth, smoothed) longest
    training stretch, as fit_pine reads it; ``test_pieces``: the labelled contiguous test stretches;
    ``metrics``/``notes``: ingestion, transform and split counts and the plain-words notes."""

    ship: Any
    states: pd.DataFrame
    train_piece: pd.DataFrame
    train_lab: pd.DataFrame
    test_pieces: list
    train: pd.DataFrame
    val: pd.DataFrame
    truth: Any
    has_rts: bool
    smooth: Any
    dt: float
    metrics: dict = field(default_factory=dict)
    notes: list = field(default_factory=list)
    info: dict = field(default_factory=dict)  # sources used per quantity; ship_from_log parameters
    # the settings every piece was filtered with: the ekf config resolved for the ship (pine.ekf.model.resolve),
    # the ship model's form chosen and ekf.tune applied; later filters (the lag study's, a window model's) use them
    ekf_settings: Any = None


def _states(cfg: DictConfig, vcfg: VoyageConfig, ship) -> tuple:
    """Steps 1-2: (states with truth, truth table, source, metrics, notes, info: the sources used, for MLflow
    tags; the log and its read report, for the ship derived from the log once the checks that need no ship
    have passed)."""
    log_df, report, truth, metrics = ingest(cfg, ship)
    source = report.source
    info: dict = {"sources": dict(report.sources)}
    t0 = time.perf_counter()
    states = log_to_states(log_df, vcfg, source)
    metrics["time/transform_s"] = time.perf_counter() - t0
    rep = states.attrs["report"]
    for k, v in rep["counts"].items():
        metrics[f"transform/{k}"] = float(v)
    metrics["transform/segments"] = float(rep["segments"])
    metrics["transform/samples"] = float(len(states))
    for i, s in enumerate(rep["segment_seconds"][:20]):
        metrics[f"transform/segment_{i}_h"] = s / 3600.0
    metrics["transform/r_from_field"] = 1.0 if states.attrs["r_source"] == "field" else 0.0
    metrics["transform/dt_s"] = float(states.attrs["dt"] or np.median(np.diff(states["t"].to_numpy())))
    notes = list(report.notes) + list(rep["notes"])
    t0 = time.perf_counter()
    states = attach_truth(with_current(states, vcfg, source, metrics, notes), truth)
    score_current(states, metrics)
    metrics["time/current_s"] = time.perf_counter() - t0
    return states, truth, source, metrics, notes, info, (log_df, report)


def _pieces(states, vcfg: VoyageConfig, source: str, metrics: dict, notes: list) -> tuple[pd.DataFrame, list]:
    """Step 3: (the longest contiguous train piece, the contiguous test pieces)."""
    train_all, test_all, split_info = seg.split_train_test(states, vcfg, source)
    if split_info["rule"] != "time ranges":
        notes.append(
            f"no voyage.train/test ranges: split by {split_info['rule']} (train {split_info['train']}, test {split_info['test']})"
        )
    min_len = vcfg.min_train_samples
    dt = float(vcfg.dt)
    train_pieces = seg.contiguous_pieces(train_all, min_len)
    test_pieces = seg.contiguous_pieces(test_all, max(vcfg.min_test_samples, 3))
    if not train_pieces:
        raise VoyageInputError(
            source,
            f"the train range {split_info['train']} has no contiguous stretch of >= voyage.min_train_samples={min_len} samples above "
            f"{vcfg.min_speed_kn} kn ({len(train_all)} samples, {int(train_all['low_speed'].sum())} low-speed): the model needs more",
        )
    if not test_pieces:
        raise VoyageInputError(
            source,
            f"the test range {split_info['test']} has no contiguous stretch above the speed threshold (voyage.min_test_samples)",
        )
    train_piece = max(train_pieces, key=len)
    if len(train_pieces) > 1:
        left = sum(len(p) for p in train_pieces) - len(train_piece)
        notes.append(
            f"train range has {len(train_pieces)} contiguous stretches: the longest ({len(train_piece)} samples) is used, {left} samples of the others are not"
        )
    metrics.update(
        {
            "split/train_samples": float(len(train_piece)),
            "split/test_samples": float(sum(len(p) for p in test_pieces)),
            "split/test_pieces": float(len(test_pieces)),
            "split/train_h": len(train_piece) * dt / 3600.0,
            "split/test_h": sum(len(p) for p in test_pieces) * dt / 3600.0,
        }
    )
    return train_piece, test_pieces


def _odd_at_most(n: int) -> int:
    return n if n % 2 else n - 1


def fit_windows(
    cfg: DictConfig, ship, dt: float, train_piece, test_pieces: list, source: str, metrics: dict, notes: list
):
    """Fit the physics Savitzky-Golay window (``physics.window`` [samples], or ``physics.window_s`` [s] or
    ``ship``: one ship length of travel L / U0) to the data: a window longer than the training stretch is
    shortened to it; test pieces shorter than the window are dropped (``split/dropped/short_for_physics_window``).
    Sets ``cfg.physics.window`` to the window used and returns the test pieces kept."""
    pc = typed(PhysicsConfig, cfg.physics)
    if pc.derivative != "savgol":
        return test_pieces
    window = pc.window
    if pc.window_s is not None:
        if pc.window_s == "ship":
            U0 = ship.U0_kn * KNOT if ship.U0_kn else None
            if not U0:
                U0 = float(np.median(np.hypot(train_piece["u"], train_piece["v"])))
            seconds, why = ship.L / U0, f"one ship length of travel, L/U0 = {ship.L:.3g} m / {U0:.3g} m/s"
        else:
            seconds, why = float(pc.window_s), "physics.window_s"
        window = max(int(round(seconds / dt)) // 2 * 2 + 1, 2 * (pc.order // 2) + 3)  # odd, > order
        notes.append(
            f"physics savgol window {window} samples = {window * dt:.3g} s ({why} = {seconds:.3g} s at dt {dt:g} s)"
        )
    if window > len(train_piece):
        short = _odd_at_most(len(train_piece))
        if short <= pc.order:
            raise VoyageInputError(
                source, f"the training stretch ({len(train_piece)} samples) is shorter than the model needs"
            )
        notes.append(
            f"physics savgol window {window} is longer than the training stretch: shortened to {short} samples"
        )
        metrics["physics/window_shortened_from"] = float(window)
        window = short
    metrics["physics/window"] = float(window)
    OmegaConf.update(cfg, "physics.window", int(window), merge=False)
    kept = [p for p in test_pieces if len(p) >= window]
    if len(kept) < len(test_pieces):
        lost = [p for p in test_pieces if len(p) < window]
        metrics["split/dropped/short_for_physics_window"] = float(len(lost))
        metrics["split/dropped/short_for_physics_window_samples"] = float(sum(len(p) for p in lost))
        notes.append(
            f"{len(lost)} test pieces ({sum(len(p) for p in lost)} samples) shorter than the physics window of {window} samples dropped"
        )
    if not kept:
        raise VoyageInputError(
            source,
            f"every test stretch is shorter than the physics window ({window} samples): the log is too short for the model",
        )
    return kept


def label_pieces(train_piece, test_pieces: list, ekf, dt: float, source: str, metrics: dict, notes: list):
    """The EKF labels of the training stretch and the test pieces (:func:`label_piece`); a test piece on which
    the filter diverges is dropped (``split/dropped/ekf_diverged``), a diverging training stretch is an error."""
    try:
        train_lab = label_piece(train_piece, ekf, dt, f"{source} (train)")
    except EKFDivergedError as exc:
        raise VoyageInputError(
            source,
            f"the EKF diverged on the training stretch ({exc}); check the ship (ship=...) and the noise "
            "(ekf.R.source=data|config, ekf=voyage)",
        ) from None
    test_lab = []
    for i, p in enumerate(test_pieces):
        try:
            test_lab.append(label_piece(p, ekf, dt, f"{source} (test piece {i})"))
        except EKFDivergedError as exc:
            metrics["split/dropped/ekf_diverged"] = metrics.get("split/dropped/ekf_diverged", 0.0) + 1.0
            notes.append(f"test piece {i} ({len(p)} samples) dropped: the EKF diverged there ({exc})")
    if not test_lab:
        raise VoyageInputError(source, "the EKF diverged on every test stretch")
    return train_lab, test_lab


def training_tables(
    train_lab: pd.DataFrame, test_lab: list, vcfg: VoyageConfig, notes: list | None = None
) -> tuple[pd.DataFrame, list, pd.DataFrame, pd.DataFrame]:
    """Steps 5-6 on the EKF-labelled train stretch and test pieces: ``voyage.smooth``, the ``voyage.labels``
    pseudo-labels and the chronological split (the last ``voyage.val_fraction`` validating). Returns (train
    stretch, test pieces, both smoothed as PINE sees them; train, val); ``notes`` gets what was done."""
    notes = [] if notes is None else notes
    smooth, dt = vcfg.smooth, float(vcfg.dt)
    psi_sigma = 0.0
    if smooth:  # the EKF ran on the measured states; PINE sees (and its L_p targets come from) smoothed ones
        sc = smooth_config(smooth)  # read once for every piece
        train_lab = smooth_states(train_lab, sc, dt)
        test_lab = [smooth_states(p, sc, dt) for p in test_lab]
        sig = sc.sigma_s
        psi_sigma = float(sig["r"] if isinstance(sig, Mapping) else sig) / dt  # the heading smoothed like r
        notes.append(
            f"voyage.smooth: PINE inputs u, v, r Gaussian-smoothed per contiguous piece ({smooth}); the EKF saw the measured states"
        )
    # with the current: u, v through the water, after the smoothing (pine.voyage.current.water_relative)
    train_lab = water_relative(train_lab, psi_sigma)
    test_lab = [water_relative(p, psi_sigma) for p in test_lab]
    fit_table = with_labels(train_lab, vcfg.labels, "voyage.labels")
    if vcfg.labels == "rts":
        notes.append("voyage.labels=rts: PINE pseudo-labels are the RTS-smoothed EKF forces")
    train, val = chronological_split(fit_table, 1.0 - vcfg.val_fraction)
    return train_lab, test_lab, train, val


@dataclass
class VoyagePieces:
    """Steps 1-3 of a voyage (:func:`voyage_pieces`): the states of the whole log (``states``, with the truth
    where the data config names one), the longest contiguous training stretch and the contiguous test pieces
    (contract tables: t, u, v, r, x, y, psi, and delta, n where the log has them), the ship, the voyage config
    with its sample time resolved, and the log's ``source`` name, metrics, notes and info."""

    ship: Any
    states: pd.DataFrame
    truth: Any  # the truth table of the data config, or None
    train_piece: pd.DataFrame
    test_pieces: list
    vcfg: VoyageConfig
    source: str
    metrics: dict
    notes: list
    info: dict

    @property
    def dt(self) -> float:
        return float(self.vcfg.dt)


def voyage_pieces(cfg: DictConfig, ship=None) -> VoyagePieces:
    """Ingest, transform and split the voyage of ``cfg`` (steps 1-3), then the ship (the stage's, or the one the
    log gives): what every stage that reads a voyage log starts from (``pine voyage``, ``pine identify``).
    ``ship``: the stage's ship when the stage has made it already (else made here from ``cfg.ship``)."""
    ship = ship if ship is not None else load_ship(cfg)
    vcfg = typed(VoyageConfig, cfg.voyage)  # each default from the schema (min_train_samples 600, ...)
    states, truth, source, metrics, notes, info, (log_df, report) = _states(cfg, vcfg, ship)
    # voyage.dt=auto resolved: every later step uses the number
    vcfg = dataclasses.replace(vcfg, dt=metrics["transform/dt_s"])
    train_piece, test_pieces = _pieces(states, vcfg, source, metrics, notes)
    # the checks that need no ship (speed, heading, duration: log_to_states, _pieces) passed: now the ship
    ship = ship if ship is not None else ship_for_log(log_df, report, vcfg, notes, info)
    return VoyagePieces(ship, states, truth, train_piece, test_pieces, vcfg, source, metrics, notes, info)


def prepare_voyage(cfg: DictConfig) -> VoyageData:
    """Ingest, transform, split, EKF-label, smooth and split for training the voyage of ``cfg`` (module doc)."""
    t_start = time.perf_counter()
    vp = voyage_pieces(cfg)
    ship, states, truth, vcfg, source = vp.ship, vp.states, vp.truth, vp.vcfg, vp.source
    metrics, notes, info = vp.metrics, vp.notes, vp.info
    dt = vp.dt
    train_piece = vp.train_piece
    test_pieces = fit_windows(cfg, ship, dt, train_piece, vp.test_pieces, source, metrics, notes)

    t0 = time.perf_counter()

    base = resolve(cfg.ekf, ship)  # the config read once
    states_train = filter_table(train_piece, base)
    ekf, tune_metrics = auto_tune(states_train, base, dt=dt)  # ekf.ship_model.select, then ekf.tune
    metrics.update(tune_metrics)
    train_lab, test_lab = label_pieces(train_piece, test_pieces, ekf, dt, source, metrics, notes)
    metrics["time/ekf_s"] = time.perf_counter() - t0
    metrics["time/ingest_transform_ekf_s"] = time.perf_counter() - t_start
    train_lab, test_lab, train, val = training_tables(train_lab, test_lab, vcfg, notes)
    smooth = vcfg.smooth
    return VoyageData(
        ship=ship,
        states=states,
        train_piece=train_piece,
        train_lab=train_lab,
        test_pieces=test_lab,
        train=train,
        val=val,
        truth=truth,
        has_rts=has_forces(train_lab, RTS),
        smooth=smooth,
        dt=dt,
        metrics=metrics,
        notes=notes,
        info=info,
        ekf_settings=ekf,
    )
