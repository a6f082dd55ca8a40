"""Paper sec. 4 as a stage: ``pine voyage`` (log in, forces out).

Everything before training is the library's one voyage data preparation
(:func:`pine.voyage.prepare.prepare_voyage`: read the log, body-frame states, train/test stretches, EKF labels,
smoothing, 25 % chronological validation); this stage trains PINE(L_p+L_d) on the train stretch
(:func:`pine.model.train_model`) and applies it to the test stretch. Reports ingestion counts, segment lengths,
val L_d + L_p, agreement of PINE with the physics targets (eq. 1-3 from the measured states) and with the EKF on
the test stretch, the sea current when the log has STW (``current/*``, notes, ``current.png`` against the truth's
current when it has one), and R^2/NRMSE of EKF and PINE against the truth when the data config names a truth file.
"""

from __future__ import annotations

import logging
import time
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig

from pine import plots, tracking
from pine.data import forces_of, has_forces
from pine.metrics import force_metrics
from pine.model import train_model
from pine.progress import Progress
from pine.schema import EKF, FORCES, PHYS, PINE, RAW, RTS, STATE_COLUMNS, TIME, TRUE, VELOCITIES, suffixed
from pine.stages.report import StageResult
from pine.targets import physics_forces
from pine.voyage.current import COLUMNS as CURRENT_COLUMNS
from pine.voyage.current import CURRENT
from pine.voyage.prepare import prepare_voyage

log = logging.getLogger("pine.voyage")


def _agreement(ref: Mapping[str, np.ndarray], est: Mapping[str, np.ndarray], prefix: str) -> dict[str, float]:
    ok = np.all([np.isfinite(ref[f]) & np.isfinite(est[f]) for f in FORCES], axis=0)
    if ok.sum() < 3:
        return {}
    return force_metrics(
        {f: np.asarray(ref[f])[ok] for f in FORCES}, {f: np.asarray(est[f])[ok] for f in FORCES}, prefix
    )


def run_voyage(cfg: DictConfig, out: Path) -> StageResult:
    """``pine voyage`` on a composed config: the data prepared and PINE trained inside the stage's run (a bad
    log fails the run), the test stretch estimated and the model written into ``out``; returns the result."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    # the ship is made once, by prepare_voyage (from the log when there is no ship config)
    ship_name = cfg.ship.name if cfg.get("ship") is not None else "ship-from-log"
    with tracking.stage_run(
        cfg,
        "voyage",
        run_name=f"{cfg.data.name}-{ship_name}",
        tags={"pine.data": str(cfg.data.name)},
    ) as run:
        t_start = time.perf_counter()
        progress = Progress("pine voyage", 3)
        progress.step("read the log, body-frame states, EKF labels")
        data = prepare_voyage(cfg)
        _log_info(data, run)
        progress.step("train PINE")
        fit = train_model(cfg, data)
        progress.step("estimate the test stretch, figures")
        metrics = data.metrics
        metrics.update({k: float(fit.metrics[k]) for k in FIT_METRICS if k in fit.metrics})
        test = _test_table(cfg, data, fit)
        metrics.update(_scores(data, test))
        metrics["time/total_s"] = time.perf_counter() - t_start
        pred_path = out / "predictions_test.parquet"
        test[_kept(test)].to_parquet(pred_path, index=False)
        model_dir = fit.model.save(out / "pine_model")
    metrics = {k: v for k, v in metrics.items() if isinstance(v, (int, float))}
    states = data.states
    return StageResult(
        "voyage",
        metrics,
        run_id=run.info.run_id,
        texts={"voyage_notes.txt": "\n".join(data.notes) + "\n"},
        figures=_figures(cfg, data.ship, states, data.train_piece, test, fit, data.truth is not None, data.dt)
        if cfg.figures
        else {},
        artifacts=[(pred_path, None), (model_dir, "pine_model")],
        set_tags={
            "pine.crs": states.attrs["crs"],
            "pine.r_source": states.attrs["r_source"],
            "pine.voyage_dt": str(data.dt),
            "pine.voyage_smooth": str(data.smooth or "none"),
            # a model trained on water-relative u, v needs them upstream too (the current filter is offline here)
            "pine.voyage_current": "water-relative" if "c_north" in states else "over-ground",
        },  # a model trained on smoothed states needs them upstream too
        notes=[*(f"note: {n}" for n in data.notes), _summary(cfg, data, test, metrics)],
        logger="pine.voyage",
    )


FIT_METRICS = ("val/loss", "val/loss_d", "val/loss_p", "train/loss", "train/wall_s")


def _test_table(cfg: DictConfig, data, fit) -> pd.DataFrame:
    """The test stretch with PINE's estimate and the physics targets (eq. 1-3 by finite differences per
    contiguous piece) beside the EKF labels."""
    rows = []
    for i, p in enumerate(data.test_pieces):
        pred = fit.model.predict(p)
        phys = physics_forces(p, data.ship, cfg.physics)
        q = p.copy()
        q["piece"] = i
        for j, f in enumerate(FORCES):
            q[f + PINE] = np.asarray(pred[f], float)
            q[f + PHYS] = phys[:, j]
        rows.append(q)
    return pd.concat(rows, ignore_index=True)


def _scores(data, test: pd.DataFrame) -> dict:
    """Agreement of the estimates on the test stretch (and of the labels on the train stretch) with each
    other and, with a truth, with the true forces."""
    has_rts, train_lab = data.has_rts, data.train_lab
    # (reference suffix, estimate suffix, metric prefix): "" is the truth
    pairs = [(PHYS, PINE, "pine_vs_physics"), (PHYS, EKF, "ekf_vs_physics"), (EKF, PINE, "pine_vs_ekf")]
    pairs += [(RTS, PINE, "pine_vs_ekf_rts")] if has_rts else []
    scored = data.truth is not None and has_forces(test)
    if scored:
        pairs += [("", PINE, "pine"), ("", EKF, "ekf")] + ([("", RTS, "ekf_rts")] if has_rts else [])
        pairs += [("", PHYS, "physics_targets")]
    metrics = {}
    for ref, est, name in pairs:
        metrics.update(_agreement(forces_of(test, ref), forces_of(test, est), f"test/{name}"))
    if scored and has_forces(train_lab) and np.isfinite(train_lab[FORCES[0]]).sum() > 3:
        for est, name in ((EKF, "ekf"), (RTS, "ekf_rts")) if has_rts else ((EKF, "ekf"),):
            metrics.update(_agreement(forces_of(train_lab), forces_of(train_lab, est), f"train/{name}"))
    return metrics


def _kept(test: pd.DataFrame) -> list[str]:
    """The columns of ``predictions_test.parquet``."""
    keep = [
        "time",
        TIME,
        "segment",
        "piece",
        *STATE_COLUMNS,
        *[c for c in suffixed(VELOCITIES, RAW) if c in test],
        "sog",
        *[c for c in CURRENT_COLUMNS if c in test],
        *[c for s in (PINE, EKF, RTS, PHYS) for c in suffixed(FORCES, s) if c in test],
    ]
    return keep + [f for f in FORCES if f in test]


def _summary(cfg: DictConfig, data, test: pd.DataFrame, metrics: dict) -> str:
    """The stage's one log line: the data, the split, the sources, val/loss and the test R^2."""
    shown = {k: round(v, 4) for k, v in metrics.items() if k.endswith("/r2") and k.startswith("test/")}
    return (
        f"pine voyage {cfg.data.name}: {len(data.states)} samples in {int(metrics.get('transform/segments', 0))} "
        f"segments at dt {data.dt:g} s, {len(data.train_piece)} train / {len(test)} test samples, sources "
        f"{data.info.get('sources') or '-'}, val/loss {metrics.get('val/loss', float('nan')):.4g}, {shown}; "
        f"{metrics['time/total_s']:.1f} s"
    )


def _log_info(data, run) -> None:
    """What the log decided, as MLflow params and tags: the ship derived from the log (``ship_from_log.*``), the
    source used per quantity (``pine.source.<quantity>``) and the sample time."""
    import mlflow

    if run is None:
        return
    params = data.info.get("ship_from_log")
    if params:
        mlflow.log_params(params)
        mlflow.set_tag("pine.ship", params["ship_from_log.name"])
    mlflow.set_tags({f"pine.source.{q}": str(t) for q, t in data.info.get("sources", {}).items()})


def _break_gaps(tab: pd.DataFrame, gap_s: float) -> pd.DataFrame:
    """A NaN row inside every time gap longer than ``gap_s``, so a line plot does not bridge the gap."""
    t = tab["t"].to_numpy()
    idx = np.flatnonzero(np.diff(t) > gap_s)
    if not len(idx):
        return tab
    filler = pd.DataFrame({c: np.nan for c in tab.columns}, index=range(len(idx)))
    filler["t"] = t[idx] + 0.5 * np.diff(t)[idx]
    return pd.concat([tab, filler]).sort_values("t", kind="stable").reset_index(drop=True)


def _figures(cfg, ship, states, train_piece, test, fit, has_truth: bool, dt: float) -> dict:
    """Figs. 7-9 of the voyage (and the parity plot against a truth), by file name."""
    gap = 3.0 * float(dt)
    figs = {}
    step = max(1, len(states) // 20000)  # 66 h at 1 s: thin the lines, not the data

    def hours(tab):
        return _break_gaps(tab.reset_index(drop=True), gap * step).assign(
            t=lambda d: d["t"].to_numpy() / 3600.0
        )

    label = getattr(ship, "label", None) or ship.name
    name = cfg.data.name
    fig = plots.states_figure(
        {
            "voyage": hours(states.iloc[::step][["t", "u", "v", "r", "psi"]]),
            "train": hours(train_piece.iloc[::step][["t", "u", "v", "r", "psi"]]),
            "test": hours(test.iloc[::step][["t", "u", "v", "r", "psi"]]),
        },
        f"{label}: transformed states ({name})",
    )
    fig.axes[-1].set_xlabel("t [h since the first fix]")
    figs["fig7_states.png"] = fig
    fig = plots.loss_figure({"PINE(L_p+L_d)": fit.history}, f"{label}: training loss ({name})")
    figs["fig8_loss.png"] = fig
    sub = _break_gaps(
        test.iloc[:: max(1, len(test) // 20000)].reset_index(drop=True), gap * max(1, len(test) // 20000)
    )
    est = {"EKF": forces_of(sub, EKF)}
    if has_forces(sub, RTS):
        est["EKF+RTS"] = forces_of(sub, RTS)
    est["PINE(L_p+L_d)"] = forces_of(sub, PINE)
    truth = forces_of(sub) if has_truth else None
    fig = plots.forces_figure(
        sub["t"].to_numpy() / 3600.0,
        truth,
        est,
        f"{label}: forces on the test stretch ({name})",
        t_label="t [h since the first fix]",
    )
    figs["fig9_forces_test.png"] = fig
    if has_truth:
        fig = plots.parity_figure(truth, est, f"{label}: test stretch against the truth ({name})")
        figs["parity_test.png"] = fig
    if "c_north" in states:
        cur = hours(states.iloc[::step])
        known = all(c + TRUE in cur for c in CURRENT)  # a truth with the current (synthetic voyages)
        true_current = {c: cur[c + TRUE].to_numpy() for c in CURRENT} if known else None
        fig = plots.current_figure(
            cur["t"].to_numpy(),
            cur,
            true_current,
            f"{label}: sea current from STW ({name})",
            t_label="t [h since the first fix]",
        )
        figs["current.png"] = fig
    return figs
