"""run_ekf: a contract table in, filtered (and smoothed) forces, covariances and innovation statistics out."""

from __future__ import annotations

import math
from collections.abc import Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd

from pine.data import DatasetError, check_time_axis, numeric_column, validate_dataset
from pine.ekf import model
from pine.ekf.hull import controls_of
from pine.ekf.kernel import (
    NO_CONTROLS,
    STATUS_NONFINITE_STATE,
    STATUS_NOT_PD,
    STATUS_OK,
    STATUS_S_NOT_PD,
    FilterArrays,
    ekf_chunked,
    filter_arrays,
    rts_chunked,
)
from pine.ekf.warmup import WarmUp
from pine.progress import Progress
from pine.schema import (
    EKF,
    EKF_VALID,
    FORCES,
    GROUND,
    RAW,
    RTS,
    STATE_COLUMNS,
    STD,
    TIME,
    TIMED_STATE_COLUMNS,
    VELOCITIES,
)

CHUNK_STEPS = 25_000  # steps per kernel call of the fast engine (x, P carried between calls: bit-identical)
PROGRESS_STEPS = 100_000  # a pass over more steps draws a progress line (at a terminal only)


class EKFDivergedError(RuntimeError):
    """The filter produced a non-finite state or lost positive definiteness (the message names the step)."""


@dataclass
class EKFResult:
    """Output of :func:`run_ekf` for T samples and n = 6 + 3 order states.

    ``forces``: "X", "Y" [N], "N" [N m] -> (T,) filtered estimates; ``smoothed_forces``: same from the RTS
    smoother or None; ``x``, ``P_diag``: (T, n) filtered state and covariance diagonal (``state_names``
    orders the columns); ``x_smooth``, ``P_diag_smooth`` likewise or None; ``innovations`` (T, 6)
    (NaN where the update was skipped), ``nis`` (T,); ``metrics``: innovation statistics and counts (and
    ``ekf/warmup_s``); ``valid`` (T,) bool: false while the filter warms up (its force std not yet settled,
    :mod:`pine.ekf.warmup`), ``warmup_s`` [s] the time from the first sample to the first valid one (NaN if
    the covariance never settled). With ``ekf.ship_model`` the forces are the model's plus the filter's
    residual (:mod:`pine.ekf.hull`).
    """

    forces: dict[str, np.ndarray]
    smoothed_forces: dict[str, np.ndarray] | None
    x: np.ndarray
    P_diag: np.ndarray
    state_names: list[str]
    innovations: np.ndarray
    nis: np.ndarray
    nll: np.ndarray
    metrics: dict[str, float]
    x_smooth: np.ndarray | None = None
    P_diag_smooth: np.ndarray | None = None
    r_sigma: np.ndarray | None = None
    q_density: np.ndarray | None = None
    info: dict[str, Any] = field(default_factory=dict)
    # the forward pass with P_k|k, F_k, x_k|k-1 and the step lengths dts (T,) [s], kept by run_ekf(keep_filtered=True)
    # for the fixed-lag smoother (pine.ekf.fixed_lag)
    filtered: FilterArrays | None = None
    dts: np.ndarray | None = None
    valid: np.ndarray | None = None
    warmup_s: float = math.nan
    # the model-based filter (ekf.ship_model): its model, the controls (T, 2) [delta rad, n rps] and the mass
    # properties; ``x``, ``P_diag`` (and the smoothed ones) then hold the total forces, ``filtered`` the residual
    hull: Any = None
    controls: np.ndarray | None = None
    mass: tuple[float, float, float] | None = None

    def force_std(self, smoothed: bool = False) -> dict[str, np.ndarray]:
        """Standard deviation [N, N, N m] of each filtered (or RTS-smoothed) force: sqrt of P's diagonal."""
        Pd = self.P_diag_smooth if smoothed else self.P_diag
        if Pd is None:
            raise ValueError("no smoothed covariance: run the EKF with ekf.smoother=rts")
        return {f: np.sqrt(np.maximum(Pd[:, 6 + i], 0.0)) for i, f in enumerate(FORCES)}

    def label(self, table: pd.DataFrame) -> pd.DataFrame:
        """Copy of ``table`` with pseudo-label columns X_ekf, Y_ekf, N_ekf (+ X_rts, Y_rts, N_rts), each with its
        standard deviation beside it (X_ekf_std, ..., X_rts_std, ...: sqrt of the covariance's diagonal), and
        ``ekf_valid`` (bool): false on the forward filter's warm-up rows, which a trainer should not fit."""
        if len(table) != len(self.x):
            raise ValueError(f"table has {len(table)} rows, the EKF ran on {len(self.x)}")
        out = table.copy()
        std = self.force_std()
        for f in FORCES:
            out[f + EKF] = self.forces[f]
            out[f + EKF + STD] = std[f]
        if self.valid is not None:
            out[EKF_VALID] = self.valid
        if self.smoothed_forces is not None:
            std = self.force_std(smoothed=True)
            for f in FORCES:
                out[f + RTS] = self.smoothed_forces[f]
                out[f + RTS + STD] = std[f]
        return out


def _measurements(table: pd.DataFrame, source: str) -> tuple[np.ndarray, np.ndarray, int]:
    """(t, z, n_missing_rows). NaN in a state column means "no measurement" (counted, update skipped);
    anything else non-finite or a broken time axis is a DatasetError."""
    if not isinstance(table, pd.DataFrame):
        raise DatasetError(source, f"expected a pandas DataFrame, got {type(table).__name__}")
    for col in TIMED_STATE_COLUMNS:
        if col not in table.columns:
            raise DatasetError(source, f"required column is missing (have {list(table.columns)})", column=col)
    z = np.column_stack([numeric_column(table, col, source, missing_ok=True) for col in STATE_COLUMNS])
    missing = ~np.isfinite(z).all(axis=1)
    # the contract check (angle units, time axis) on the rows that have measurements, then the whole time axis
    validate_dataset(table.loc[~missing].reset_index(drop=True) if missing.any() else table, source)
    t = numeric_column(table, TIME, source)
    check_time_axis(t, source)
    if missing[0]:
        raise DatasetError(source, "the first row must have all measurements (the EKF starts from it)", row=0)
    return t, z, int(missing.sum())


def run_ekf(
    table: pd.DataFrame,
    ekf: Any,
    cfg: Any = None,
    dt: float | None = None,
    sensor_sigmas: Mapping | None = None,
    source: str = "<table>",
    keep_filtered: bool = False,
    progress: Any = "auto",
) -> EKFResult:
    """Estimate X, Y, N along a contract table with the EKF of paper sec. 2.3 (+ RTS smoother if configured).

    Args:
        table: contract DataFrame, columns t [s], u, v [m/s], r [rad/s], x, y [m], psi [rad] (T rows);
            NaN in a state column = missing measurement (update skipped and counted).
        ekf: the EKF's settings resolved for its ship and sensors (:func:`pine.ekf.model.resolve`), as the
            library passes them. For scripts and tests also a :class:`pine.ship.Ship`, or a mapping {"m" [kg],
            "I_zz" [kg m^2], "x_G" [m]} (with "L", "d" [m], "rho" [kg/m^3] and "U0" [m/s] for
            ``ekf.units=prime``), with ``cfg`` and ``sensor_sigmas``: resolved here, once.
        cfg: only with a ship: the ``ekf`` config node (dict or DictConfig), see ``conf/ekf/default.yaml``.
            ``ekf.tune`` is not applied here: a stage tunes first (:func:`pine.ekf.tune.auto_tune`).
        dt: constant step [s]; None = the steps of ``t``.
        sensor_sigmas: only with a ship: dataset metadata ``sensor_sigmas`` (per channel, SI) for
            ``R.source=auto|sensors``.
        keep_filtered: keep the whole forward pass (P_k|k, F_k, x_k|k-1: two (T, n, n) arrays) in the result's
            ``filtered`` for :func:`pine.ekf.fixed_lag.fixed_lag_smooth`.
        progress: a progress line on stderr for each pass (fast engine) over more than ``PROGRESS_STEPS``
            samples: "auto" (when stderr is a terminal, as :class:`pine.progress.Progress`), True or False.
    """
    s = _settings_of(ekf, cfg, sensor_sigmas)
    order, n = s.order, s.n
    t, z, n_missing = _measurements(table, source)
    T = len(t)
    if dt is None:
        dts = np.concatenate([[0.0], np.diff(t)])
    else:
        dt = model._positive(dt, "dt")
        dts = np.full(T, dt)
    q = s.q
    rs, r_source = s.r_for(z)
    hull = s.hull
    controls = NO_CONTROLS if hull is None else controls_of(table, source)
    x0, p0 = s.start(z, t, rs, controls)
    P0 = np.diag(p0**2)
    smooth = s.smoother == "rts"
    check_pd = bool(s["check_pd"])
    mass, scale = s.mass, s.scale

    out = filter_arrays(T, n, store_full=smooth or keep_filtered)
    show = progress if T > PROGRESS_STEPS else False
    if s.engine == "fast":
        with _progress(f"EKF ({T} samples)", T, show) as report:
            kernel_model = (q, rs, mass, order, s.hull_kernel, controls, check_pd, smooth or keep_filtered)
            status, step = ekf_chunked(z, dts, x0, P0, kernel_model, out, CHUNK_STEPS, report)
    else:
        from pine.ekf.reference import filterpy_filter  # imports filterpy

        status, step = filterpy_filter(
            z, dts, x0, P0, q, rs, mass, order, check_pd, smooth or keep_filtered, out
        )
    _raise_on(status, step, t, "EKF")

    x_sm = Pd_sm = None
    smoothed = None
    if smooth:
        x_sm = np.empty((T, n))
        Pd_sm = np.empty((T, n))
        with _progress(f"RTS smoother ({T} samples)", T, show) as report:
            status, step = rts_chunked(out, dts, q, x_sm, Pd_sm, CHUNK_STEPS, report)
        _raise_on(status, step, t, "RTS smoother")
        if hull is not None:
            x_sm, Pd_sm = hull.with_totals(mass, x_sm, Pd_sm, controls)
        smoothed = {f: x_sm[:, 6 + i].copy() for i, f in enumerate(FORCES)}

    metrics = innovation_metrics(out.innov, out.nis, out.nll, out.updated, rs, prefix="ekf")
    metrics["ekf/steps"] = float(T)
    metrics["ekf/missing_updates"] = float(n_missing)
    warm = WarmUp(s["warmup"])
    valid = warm.update(t, out.Pd[:, 6:9])
    metrics["ekf/warmup_s"] = warm.warmup_s
    metrics.update(r_metrics(rs, r_source))
    xs, Pd = (out.xs, out.Pd) if hull is None else hull.with_totals(mass, out.xs, out.Pd, controls)
    return EKFResult(
        forces={f: xs[:, 6 + i].copy() for i, f in enumerate(FORCES)},
        smoothed_forces=smoothed,
        x=xs,
        P_diag=Pd,
        state_names=model.state_names(order),
        innovations=out.innov,
        nis=out.nis,
        nll=out.nll,
        metrics=metrics,
        x_smooth=x_sm,
        P_diag_smooth=Pd_sm,
        r_sigma=rs,
        q_density=q,
        info={
            "R_source": r_source,
            "units": s.units,
            "prime_scale": None if scale is None else vars(scale),
            "engine": s.engine,
            "order": order,
            "x0": x0,
            "P0_sigma": p0,
        },
        filtered=out if keep_filtered else None,
        dts=dts,
        valid=valid,
        warmup_s=warm.warmup_s,
        hull=hull,
        controls=None if hull is None else controls,
        mass=mass,
    )


def _settings_of(ekf: Any, cfg: Any, sensor_sigmas: Mapping | None) -> model.EKFSettings:
    """``ekf`` when it is resolved settings (then without ``cfg``, ``sensor_sigmas``), else the ``ekf`` config
    ``cfg`` resolved for the ship ``ekf`` and ``sensor_sigmas``."""
    if isinstance(ekf, model.EKFSettings):
        if cfg is not None or sensor_sigmas is not None:
            raise TypeError(
                "run_ekf: resolved EKFSettings carry the config and the sensor sigmas: pass neither"
            )
        return ekf
    if cfg is None:
        raise TypeError("run_ekf: give resolved EKFSettings, or a ship with the ekf config")
    return model.resolve(cfg, ekf, sensor_sigmas)


@contextmanager
def _progress(label: str, total: int, enabled: Any):
    """``report(done)`` for a chunked pass, drawing a :class:`pine.progress.Progress` line; the line ends with
    the pass (also when it fails)."""
    line = Progress(label, total, enabled=enabled)
    try:
        yield line.update
    finally:
        line.close()


def r_metrics(rs: np.ndarray, source: str, prefix: str = "ekf") -> dict[str, float]:
    """The R the filter used as metrics: ``{prefix}/R/sigma/<ch>`` [SI] and ``{prefix}/R/source/<source>`` = 1
    (a number, so that MLflow takes it; the key names where R came from)."""
    out = {f"{prefix}/R/sigma/{ch}": float(rs[i]) for i, ch in enumerate(STATE_COLUMNS)}
    out[f"{prefix}/R/source/{source.split(' ')[0]}"] = 1.0
    return out


def _raise_on(status: int, step: int, t: np.ndarray, what: str) -> None:
    if status == STATUS_OK:
        return
    when = f"step {step} (t = {t[step]:g} s)" if 0 <= step < len(t) else f"step {step}"
    reason = {
        STATUS_NONFINITE_STATE: "the state became non-finite",
        STATUS_NOT_PD: "the state covariance P lost positive definiteness",
        STATUS_S_NOT_PD: "the innovation covariance S = H P H^T + R is not positive definite",
    }.get(status, f"status {status}")
    raise EKFDivergedError(
        f"{what} diverged at {when}: {reason}; check ekf.Q / ekf.R (scale per channel) and the data there"
    )


def innovation_metrics(
    innov: np.ndarray,
    nis: np.ndarray,
    nll: np.ndarray,
    updated: np.ndarray,
    rs: np.ndarray,
    prefix: str = "ekf",
) -> dict[str, float]:
    """Innovation statistics over the updated steps after the first (step 0's innovation is 0 by construction).

    ``{prefix}/innovation/nll``: mean negative log-likelihood per update (the tuning objective);
    ``/nis``: mean normalised innovation squared (6 for a consistent filter); per channel ``/{ch}/rms``
    [SI] and ``/{ch}/rms_over_sigma`` (RMS / R sigma). Counts ``{prefix}/updates``, ``{prefix}/skipped_updates``.
    """
    sel = updated.astype(bool).copy()
    sel[0] = False
    out: dict[str, float] = {
        f"{prefix}/updates": float(updated.sum()),
        f"{prefix}/skipped_updates": float(len(updated) - updated.sum()),
    }
    if not sel.any():
        out[f"{prefix}/innovation/nll"] = math.nan
        return out
    out[f"{prefix}/innovation/nll"] = float(np.mean(nll[sel]))
    out[f"{prefix}/innovation/nis"] = float(np.mean(nis[sel]))
    for i, ch in enumerate(STATE_COLUMNS):
        rms = float(np.sqrt(np.mean(innov[sel, i] ** 2)))
        out[f"{prefix}/innovation/{ch}/rms"] = rms
        out[f"{prefix}/innovation/{ch}/rms_over_sigma"] = rms / float(rs[i])
    return out


def measured(table: pd.DataFrame, column: str) -> np.ndarray:
    """The measured over-ground values of ``column``, what a filter's kinematics need: ``<column>_raw`` where a
    smoothed table keeps them, else the column; where the current made a voyage's u, v water-relative
    (``<column>_ground`` kept, pine.voyage.current.water_relative) the over-ground ones: ``_ground``, or, beside
    a smoothed table's water-relative ``_raw``, ``_raw`` plus the current (``_ground`` - the column)."""
    if column not in VELOCITIES:
        return table[column].to_numpy(dtype=float)
    raw, ground = column + RAW in table.columns, column + GROUND in table.columns
    if ground and raw:
        return (table[column + RAW] + table[column + GROUND] - table[column]).to_numpy(dtype=float)
    if ground:
        return table[column + GROUND].to_numpy(dtype=float)
    return table[column + RAW if raw else column].to_numpy(dtype=float)


def filter_table(table: pd.DataFrame, ekf) -> pd.DataFrame:
    """What a filter of the settings ``ekf`` (:class:`pine.ekf.model.EKFSettings`) reads from ``table``: its
    columns (:attr:`~pine.ekf.model.EKFSettings.filter_columns`), the velocities as measured over ground
    (:func:`measured`), whatever smoothing or current the table carries for PINE."""
    return pd.DataFrame({c: measured(table, c) for c in ekf.filter_columns})
