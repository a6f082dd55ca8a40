"""Automatic EKF noise tuning: Optuna over log-scaled diagonal Q (and optionally R), expectation-maximisation of
the diagonal Q on the RTS smoother (``ekf.tune.mode=em``: :func:`em_tune`), and the model-based filter's residual
noise (:func:`select_ship_model`).

The objective is the mean negative log-likelihood of the innovations,
``0.5 (y^T S^-1 y + log det S + 6 log 2 pi)`` per update (or, with ``ekf.tune.objective=prediction``, the
error of 10 s predictions from the filtered state: :func:`prediction_score`), on the training data only: it
needs no ground truth, so it runs on voyage data as well. Parameter names address the ``ekf`` config: ``Q.u`` ...
``Q.psi``, ``Q.X.2`` (level 2 of X, i.e. X''), ``R.u`` ... ``R.psi`` (measurement sigma). Q values are in the
config's ``ekf.units`` (prime by default), R sigmas in SI. The library's functions take the EKF's settings
resolved once (:func:`pine.ekf.model.resolve`); :func:`optimize`, :func:`resolved_r_sigma` and :func:`auto_tune`
also take the raw ``ekf`` config with the ship (``pine ekf-tune``, tests) and resolve it there, once.

Two users: ``pine ekf-tune`` (a stage with a persistent, resumable study) and :func:`auto_tune`, the
``ekf.tune.mode=auto`` option of every stage that runs the EKF (an in-memory study bounded in trials and time).
"""

from __future__ import annotations

import copy
import math
import time
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
import pandas as pd

from pine.data.dataset import sample_interval
from pine.ekf import model
from pine.ekf.filter import EKFDivergedError, run_ekf
from pine.ekf.kernel import NO_CONTROLS, STATUS_OK, prediction_error, rts_smoother
from pine.ekf.model import EKFConfigError
from pine.schema import FORCES, STATE_COLUMNS


def default_params(order: int, tune_R: bool = False) -> list[str]:
    """Every Q entry (6 kinematic + 3 order force levels), plus the six R sigmas when ``tune_R``."""
    names = [f"Q.{ch}" for ch in STATE_COLUMNS]
    names += [f"Q.{f}.{j}" for j in range(order) for f in FORCES]
    if tune_R:
        names += [f"R.{ch}" for ch in STATE_COLUMNS]
    return names


def base_values(cfg: Mapping, params: Sequence[str], r_sigma: np.ndarray) -> dict[str, float]:
    """The current value of each parameter: Q from the config, R from the resolved sigmas. ``cfg``: the plain
    settings (:func:`pine.ekf.model.settings`) or resolved :class:`pine.ekf.model.EKFSettings`."""
    order = model.get_order(cfg)
    out = {}
    for p in params:
        parts = p.split(".")
        if parts[0] == "Q" and len(parts) == 2 and parts[1] in STATE_COLUMNS:
            out[p] = float(cfg["Q"][parts[1]])
        elif parts[0] == "Q" and len(parts) == 3 and parts[1] in FORCES:
            j = int(parts[2])
            if not 0 <= j < order:
                raise EKFConfigError(f"tune parameter {p!r}: level {j} does not exist for ekf.order={order}")
            out[p] = float(cfg["Q"][parts[1]][j])
        elif parts[0] == "R" and len(parts) == 2 and parts[1] in STATE_COLUMNS:
            out[p] = float(r_sigma[STATE_COLUMNS.index(parts[1])])
        else:
            raise EKFConfigError(
                f"tune parameter {p!r} is not one of Q.<u|v|r|x|y|psi>, Q.<X|Y|N>.<level>, R.<u|v|r|x|y|psi>"
            )
    return out


def apply_params(
    cfg: Mapping, values: Mapping[str, float], r_sigma: np.ndarray, scale: model.PrimeScale | None = None
) -> dict:
    """A copy of the plain ``ekf`` settings ``cfg`` (:func:`pine.ekf.model.settings`: every key) with the
    parameters set. Tuning any R entry switches R.source to ``config`` with the resolved sigmas [SI] (the tuned
    ones replaced) so the result is self-contained; a tuned sigma below the floor lowers the floor (``R.floor``
    is in ``ekf.units``: ``scale`` converts)."""
    out = copy.deepcopy(dict(cfg))
    units = np.ones(6) if scale is None or out["units"] == "si" else scale.measured()
    if any(k.startswith("R.") for k in values):
        out["R"]["source"] = "config"
        out["R"]["sigma"] = {ch: float(r_sigma[i]) for i, ch in enumerate(STATE_COLUMNS)}
    for p, v in values.items():
        parts = p.split(".")
        if parts[0] == "Q" and len(parts) == 2:
            out["Q"][parts[1]] = float(v)
        elif parts[0] == "Q":
            levels = list(out["Q"][parts[1]])
            levels[int(parts[2])] = float(v)
            out["Q"][parts[1]] = levels
        else:
            out["R"]["sigma"][parts[1]] = float(v)
            unit = float(units[STATE_COLUMNS.index(parts[1])])
            out["R"]["floor"][parts[1]] = min(float(out["R"]["floor"][parts[1]]), float(v) / unit)
    return out


def tuned(ekf: model.EKFSettings, values: Mapping[str, float], r_sigma: np.ndarray) -> model.EKFSettings:
    """The settings ``ekf`` with the parameters ``values`` set (:func:`apply_params`), Q (and a tuned R)
    re-derived for the same ship."""
    return ekf.with_values(apply_params(ekf.values, values, r_sigma, ekf.scale))


def innovation_nll(table: pd.DataFrame, ekf: model.EKFSettings, dt: float | None = None) -> float:
    """Mean innovation negative log-likelihood of the EKF with the settings ``ekf`` on ``table`` (inf if it
    diverges); the forward filter only."""
    try:
        # no progress line per trial: a study runs many passes and Optuna logs each trial
        res = run_ekf(table, ekf.with_options(smoother="none"), dt=dt, progress=False)
    except EKFDivergedError:
        return math.inf
    v = res.metrics["ekf/innovation/nll"]
    return v if math.isfinite(v) else math.inf


def prediction_score(
    table: pd.DataFrame, ekf: model.EKFSettings, dt: float | None = None, horizon_s: float = 10.0
) -> float:
    """The k-step-ahead prediction error of the forward filter with the settings ``ekf`` on ``table``
    (:func:`pine.ekf.kernel.prediction_error`: from the filtered state every second after the warm-up,
    ``horizon_s`` seconds of noise-free prediction against the measured u, v, r, in units of R; inf if the
    filter diverges). It scores the forces of the filtered state by the motion they predict, where the
    one-step innovation likelihood (:func:`innovation_nll`) is dominated by the measurement noise."""
    try:
        res = run_ekf(table, ekf.with_options(smoother="none"), dt=dt, progress=False)
    except EKFDivergedError:
        return math.inf
    step = sample_interval(table, "tuning table") if dt is None else float(dt)
    dts = res.dts
    xs = res.x
    controls = NO_CONTROLS
    if ekf.hull is not None:  # the kernel's states: the model's residual in the force columns
        controls = res.controls
        xs = xs.copy()
        xs[:, 6:9] -= ekf.hull.forces(ekf.mass, xs[:, :3], controls)
    z = table[list(STATE_COLUMNS)].to_numpy(float)
    valid = np.flatnonzero(res.valid) if res.valid is not None and res.valid.any() else [0]
    value, count = prediction_error(
        np.ascontiguousarray(xs),
        z,
        dts,
        res.r_sigma,
        ekf.mass,
        ekf.order,
        ekf.hull_kernel,
        controls,
        int(valid[0]),
        max(1, int(round(horizon_s / step))),
        max(1, int(round(1.0 / step))),
    )
    return float(value) if count and math.isfinite(value) else math.inf


def objective_of(tc: Mapping):
    """The tuning objective of ``ekf.tune`` (``objective``, ``horizon_s``) as f(table, settings, dt)."""
    model.check_tune_objective(tc)
    if tc["objective"] == "innovation":
        return innovation_nll
    horizon = float(tc["horizon_s"])
    return lambda table, ekf, dt=None: prediction_score(table, ekf, dt, horizon)


def optimize(
    study,
    table: pd.DataFrame,
    ship: Any,
    cfg: Mapping,
    params: Sequence[str],
    n_trials: int,
    decades: float,
    sensor_sigmas: Mapping | None = None,
    callbacks: Sequence = (),
    timeout_s: float | None = None,
    dt: float | None = None,
) -> dict:
    """:func:`search` for ``pine ekf-tune``, which has the ``ekf`` config ``cfg``, the ship and the dataset's
    ``sensor_sigmas``: resolved here, once."""
    ekf = model.resolve(cfg, ship, sensor_sigmas)
    return search(study, table, ekf, params, n_trials, decades, callbacks, timeout_s, dt)


def search(
    study,
    table: pd.DataFrame,
    ekf: model.EKFSettings,
    params: Sequence[str],
    n_trials: int,
    decades: float,
    callbacks: Sequence = (),
    timeout_s: float | None = None,
    dt: float | None = None,
    score=innovation_nll,
) -> dict:
    """Run the study until it holds ``n_trials`` finished trials (resumable: finished ones count), or for at
    most ``timeout_s`` seconds, minimising ``score(table, settings, dt)`` (default the innovation NLL).

    The search space of each parameter is log-uniform over ``decades`` either side of its config value;
    the config itself is enqueued as the first trial, so the best is never worse than the hand-set Q.
    Returns the best parameter values.
    """
    import optuna

    ekf = ekf.on_table(table)  # every trial filters this table: its R once
    r_sig = ekf.r[0]
    base = base_values(ekf, params, r_sig)
    floors = ekf["R"]["floor"]
    space = {}
    for p, b in base.items():
        lo, hi = b * 10.0 ** (-decades), b * 10.0**decades
        if p.startswith("R."):
            lo = max(lo, float(floors[p[2:]]) * 0.1)
        space[p] = (lo, hi)
    done = [
        t
        for t in study.trials
        if t.state
        in (optuna.trial.TrialState.COMPLETE, optuna.trial.TrialState.FAIL, optuna.trial.TrialState.PRUNED)
    ]
    if not study.trials:
        study.enqueue_trial(base)

    def objective(trial):
        values = {p: trial.suggest_float(p, lo, hi, log=True) for p, (lo, hi) in space.items()}
        nll = score(table, tuned(ekf, values, r_sig), dt)
        if not math.isfinite(nll):
            raise optuna.TrialPruned("EKF diverged")
        return nll

    remaining = max(0, int(n_trials) - len(done))
    if remaining:
        study.optimize(
            objective, n_trials=remaining, timeout=timeout_s, callbacks=list(callbacks), gc_after_trial=False
        )
    return dict(study.best_params)


def resolved_r_sigma(
    table: pd.DataFrame, cfg: Mapping, ship: Any, sensor_sigmas: Mapping | None = None
) -> np.ndarray:
    """The R sigmas (6,) [SI] run_ekf would use on ``table`` (``pine ekf-tune``, which has the raw config)."""
    return model.resolve(cfg, ship, sensor_sigmas, table).r[0]


def auto_params(order: int) -> list[str]:
    """What ``ekf.tune.mode=auto`` tunes by default: every level of the three force chains (3 order values).
    The kinematic q hardly matter (eq. 1-3 are exact given the forces; a decade on all six moved the cross-ship
    R^2 by < 1e-4), so a small trial budget goes to the forces."""
    return [f"Q.{f}.{j}" for j in range(order) for f in FORCES]


def auto_tune(
    table: pd.DataFrame,
    ekf: Any,
    cfg: Any = None,
    sensor_sigmas: Mapping | None = None,
    dt: float | None = None,
) -> tuple[model.EKFSettings, dict[str, float]]:
    """``ekf.tune``: the EKF settings to filter with, and the tuning's metrics.

    ``ekf``: resolved settings (:func:`pine.ekf.model.resolve`); for scripts and tests also a ship with the
    ``ekf`` config ``cfg`` and ``sensor_sigmas``, resolved here once (as :func:`pine.ekf.run_ekf` takes them).
    ``mode: off``: the settings as they are, no metrics. ``mode: auto``: an in-memory Optuna TPE study (seeded)
    over ``ekf.tune.params`` (default :func:`auto_params`) within +-``decades`` of the config, minimising the
    objective of ``ekf.tune.objective`` (the innovation NLL, or the prediction error: :func:`objective_of`) of
    the EKF on ``table`` (the stage's training data; no ground truth), for ``n_trials``
    trials or ``timeout_s`` seconds, whichever comes first; the result has the best Q and ``tune.mode: off``
    (its R, unless tuned, is still resolved on each run's own measurements).
    Metrics: ``ekf/tune/{trials, base_nll, best_nll, wall_s, timed_out}`` (``*_nll``: the objective's value,
    whichever it is). First, with the ship's model in the
    filter, :func:`select_ship_model` (``ekf.ship_model.select``).
    """
    import optuna

    ekf = ekf if isinstance(ekf, model.EKFSettings) else model.resolve(cfg, ekf, sensor_sigmas)
    ekf, metrics = select_ship_model(table, ekf, dt)
    tc = ekf["tune"]
    if tc["mode"] == "off":
        return ekf, metrics
    if tc["mode"] == "em":
        ekf, em_metrics = em_tune(table, ekf, dt)
        return ekf, metrics | em_metrics
    params = list(tc["params"]) if tc["params"] else auto_params(ekf.order)
    optuna.logging.set_verbosity(optuna.logging.WARNING)
    study = optuna.create_study(
        direction="minimize", sampler=optuna.samplers.TPESampler(seed=int(tc["seed"]), multivariate=True)
    )
    t0 = time.perf_counter()
    best = search(
        study,
        table,
        ekf,
        params,
        int(tc["n_trials"]),
        float(tc["decades"]),
        timeout_s=float(tc["timeout_s"]),
        dt=dt,
        score=objective_of(tc),
    )
    wall = time.perf_counter() - t0
    values = apply_params(ekf.values, best, ekf.on_table(table).r[0], ekf.scale)
    values["tune"] = {**values["tune"], "mode": "off"}
    finished = [t for t in study.trials if t.value is not None]
    metrics |= {
        "ekf/tune/trials": float(len(finished)),
        "ekf/tune/base_nll": float(study.trials[0].value) if study.trials[0].value is not None else math.inf,
        "ekf/tune/best_nll": float(study.best_value),
        "ekf/tune/wall_s": wall,
        "ekf/tune/timed_out": float(len(study.trials) < int(tc["n_trials"])),
    }
    return ekf.with_values(values), metrics


def state_index(param: str, order: int) -> int:
    """The state index of a Q parameter name (``Q.u`` ... ``Q.psi``, ``Q.X.2``); R names are refused."""
    parts = param.split(".")
    if parts[0] == "Q" and len(parts) == 2 and parts[1] in STATE_COLUMNS:
        return STATE_COLUMNS.index(parts[1])
    if parts[0] == "Q" and len(parts) == 3 and parts[1] in FORCES and parts[2].isdigit():
        j = int(parts[2])
        if j < order:
            return 6 + 3 * j + FORCES.index(parts[1])
    raise EKFConfigError(
        f"ekf.tune.mode=em tunes Q.<u|v|r|x|y|psi> and Q.<X|Y|N>.<level below ekf.order>, got {param!r} "
        "(R comes from R.source)"
    )


def em_tune(
    table: pd.DataFrame, ekf: model.EKFSettings, dt: float | None = None
) -> tuple[model.EKFSettings, dict[str, float]]:
    """``ekf.tune.mode=em``: the diagonal Q by expectation-maximisation on the RTS smoother (Shumway & Stoffer
    1982), on ``table`` (the stage's training data, no ground truth).

    One EM step filters and smooths with the current Q; the E-step sums E[w_i^2 | all data] of the process
    noise over the run (:func:`pine.ekf.kernel.rts_steps`), the M-step sets q_i^2 = that sum / the summed dt,
    for every entry of ``ekf.tune.params`` (default :func:`auto_params`: the force chains). Plain EM barely
    moves here: at 10 Hz a step's process noise is some 400 times below the measurement noise, so the data
    change E[w^2] by 0.1-0.3 % of its prior per EM step (KVLCC2 10/10, realistic sensors). The steps are therefore
    accelerated by SQUAREM (Varadhan & Roland 2008, scheme S3, on log q): three EM steps per cycle, the
    extrapolated one kept only where its likelihood is no worse than plain EM's. It stops after
    ``em_iterations`` cycles, when no q changes by more than a factor exp(``em_tolerance``) in a cycle, at
    ``timeout_s``, or when a pass diverges (the last Q that ran is kept). Its fixed point is a maximum of the
    innovation likelihood, the objective of ``mode=auto``, found in a few seconds without a trial budget.
    Metrics: ``ekf/tune/{iterations, base_nll, best_nll, wall_s, timed_out, diverged}`` (``*_nll``: the forward
    filter's innovation NLL before and after; ``iterations``: EM steps)."""
    tc = ekf["tune"]
    params = list(tc["params"]) if tc["params"] else auto_params(ekf.order)
    index = np.array([state_index(p, ekf.order) for p in params])
    on_table = ekf.on_table(table)
    r = on_table.r[0]
    start = base_values(ekf.values, params, r)
    theta = np.log([start[p] for p in params])

    def settings_at(th: np.ndarray) -> model.EKFSettings:
        return tuned(on_table, {p: float(np.exp(th[i])) for i, p in enumerate(params)}, r)

    steps = 0

    def em_step(th: np.ndarray) -> tuple[np.ndarray, float] | None:
        """One EM step from log q ``th``: (the M-step's log q, the innovation NLL at ``th``), None if it
        diverges."""
        nonlocal steps
        try:
            # the forward pass only: the smoother below is the E-step's (a stage's ekf.smoother=rts not twice)
            res = run_ekf(
                table,
                settings_at(th).with_options(smoother="none"),
                dt=dt,
                keep_filtered=True,
                progress=False,
            )
        except EKFDivergedError:
            return None
        T, n = res.filtered.xs.shape
        em = np.zeros(n)
        status, _ = rts_smoother(res.filtered, res.dts, res.q_density, np.empty((T, n)), np.empty((T, n)), em)
        q_new = np.sqrt(em[index] / float(np.sum(res.dts[1:])))
        if status != STATUS_OK or not np.all(np.isfinite(q_new) & (q_new > 0.0)):
            return None
        steps += 1
        return th + np.log(q_new / res.q_density[index]), float(res.metrics["ekf/innovation/nll"])

    t0 = time.perf_counter()
    first = em_step(theta)
    if first is None:
        raise EKFDivergedError(
            "ekf.tune.mode=em: the filter or smoother diverged with the starting Q on the training data; "
            "check ekf.Q / ekf.R there"
        )
    base_nll = first[1]
    diverged = timed_out = False
    # invariant: theta ran, and first = (its EM step, its NLL)
    for _ in range(int(tc["em_iterations"])):
        theta1 = first[0]
        second = em_step(theta1)
        if second is None:
            diverged = True
            break
        theta2, nll1 = second
        change = theta1 - theta
        curvature = theta2 - 2.0 * theta1 + theta
        alpha = min(-float(np.linalg.norm(change)) / max(float(np.linalg.norm(curvature)), 1e-300), -1.0)
        theta_next = theta - 2.0 * alpha * change + alpha**2 * curvature
        leap = em_step(theta_next)
        if leap is None or leap[1] > nll1:  # the extrapolation is kept only where it does not lose likelihood
            theta_next, leap = theta2, em_step(theta2)
            if leap is None:
                theta, first, diverged = theta1, second, True
                break
        moved = float(np.max(np.abs(theta_next - theta)))
        theta, first = theta_next, leap
        if moved < float(tc["em_tolerance"]):
            break
        if time.perf_counter() - t0 > float(tc["timeout_s"]):
            timed_out = True
            break
    out = apply_params(ekf.values, {p: float(np.exp(theta[i])) for i, p in enumerate(params)}, r, ekf.scale)
    out["tune"] = {**out["tune"], "mode": "off"}
    result = ekf.with_values(out)
    metrics = {
        "ekf/tune/iterations": float(steps),
        "ekf/tune/base_nll": base_nll,
        "ekf/tune/best_nll": first[1],
        "ekf/tune/wall_s": time.perf_counter() - t0,
        "ekf/tune/timed_out": float(timed_out),
        "ekf/tune/diverged": float(diverged),
    }
    return result, metrics


def select_ship_model(
    table: pd.DataFrame, ekf: model.EKFSettings, dt: float | None = None
) -> tuple[model.EKFSettings, dict[str, float]]:
    """``ekf.ship_model.select=nll``: the model-based filter's residual noise ``q_scale``, one of ``q_scales``,
    by the innovation NLL of the forward filter on ``table`` (the stage's training data, no ground truth); the
    result is fixed (``select: fixed``). Which forces the model gives is not chosen here: on the training run
    the model was identified on, the likelihood prefers the model's surge force even where it fails on
    another manoeuvre (KVLCC2: forward X R^2 0.82 model-free, -0.09 with the identified surge model;
    docs/realtime.md). Without a model, or ``select: fixed``: ``ekf`` as it is.
    Metrics: ``ekf/ship_model/{q_scale, nll}``."""
    sm = ekf["ship_model"]
    if ekf.hull is None or sm["select"] == "fixed":
        return ekf, {}
    on_table = ekf.on_table(table)
    best = None
    for q_scale in sm["q_scales"]:
        values = {**ekf.values, "ship_model": {**sm, "q_scale": float(q_scale), "select": "fixed"}}
        nll = innovation_nll(table, on_table.with_values(values), dt)
        if best is None or nll < best[0]:
            best = (nll, values)
    nll, values = best
    metrics = {
        "ekf/ship_model/q_scale": float(values["ship_model"]["q_scale"]),
        "ekf/ship_model/nll": float(nll),
    }
    return ekf.with_values(values), metrics


def to_yaml_config(cfg: Mapping, header: str) -> str:
    """The ``ekf`` config as YAML text, usable as ``ekf=<name>`` from a config search path."""
    import yaml

    body = yaml.safe_dump(_plain(cfg), sort_keys=False, default_flow_style=None)
    return "".join(f"# {line}\n" for line in header.splitlines()) + body


def _plain(node: Any) -> Any:
    if isinstance(node, Mapping):
        return {str(k): _plain(v) for k, v in node.items()}
    if isinstance(node, (list, tuple)):
        return [_plain(v) for v in node]
    if isinstance(node, (np.floating, np.integer)):
        return node.item()
    return node
