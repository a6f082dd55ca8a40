"""fit_pine: contract tables in, trained PineModel out (Lightning, full batch, deterministic)."""

from __future__ import annotations

import functools
import logging
import math
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import pandas as pd
import torch

from pine.config import ConfigError, plain, typed
from pine.config.model import LossConfig, ModelConfig, PhysicsConfig, TrainerConfig
from pine.data.dataset import sample_interval
from pine.ekf.model import EKFSettings, resolve
from pine.model import packed
from pine.model.features import FeatureError, FeatureSpec, Normalization, force_scale, speed, stack_forces
from pine.model.module import PineLightning, fit_lightning
from pine.model.pine_model import PineModel, network_for
from pine.model.uncertainty import KINDS as UNCERTAINTY
from pine.model.uncertainty import label_std
from pine.model.window import (
    EKF_CHANNEL,
    EKF_RATES,
    filter_ship,
    is_window,
    residual_index,
    window_spec,
    zero_correction,
)
from pine.schema import EKF_COLUMNS, FORCES, GROUND, RAW, VELOCITIES
from pine.targets import physics_forces

log = logging.getLogger("pine.model")


@dataclass
class FitResult:
    """model: the trained PineModel; history: name -> [(epoch, value)]; metrics: final val metrics (+ wall time)."""

    model: PineModel
    history: dict[str, list[tuple[int, float]]]
    metrics: dict[str, float]
    wall_s: float = 0.0
    info: dict[str, Any] = field(default_factory=dict)


def ship_dict(ship) -> dict:
    mp = ship.mass_properties()
    if ship.d is None:
        raise ValueError(
            f"ship {ship.name!r}: the draft 'd' is needed by the model's prime-system normalization"
        )
    return {**mp, "L": float(ship.L), "d": float(ship.d), "rho": float(ship.rho), "name": ship.name}


def _optimizer_factory(trainer_cfg: TrainerConfig, weight_decay: float = 0.0) -> Callable:
    """The ``trainer.optimizer`` partial; ``weight_decay`` (an L2 penalty, :func:`correction_decay`) added to
    the optimizer's own."""
    from hydra.utils import instantiate

    factory = instantiate(plain(trainer_cfg.optimizer))
    if not weight_decay:
        return factory
    kw = dict(factory.keywords)
    kw["weight_decay"] = float(kw.pop("weight_decay", 0.0)) + float(weight_decay)  # torch's own default: 0
    return functools.partial(factory.func, *factory.args, **kw)


@dataclass
class TableTargets:
    """One table as training sees it, before standardization: ``features`` (n, k) of the model's FeatureSpec,
    the per-sample prime-system ``scale`` (n, 3) [N, N, N m], the eq. 1-3 targets ``phys`` and the EKF labels
    ``ekf`` (or None without L_d) divided by that scale, the truth forces (n, 3) SI or None, and a residual model's
    ``base`` (the in-model filter's forces, :func:`pine.model.window.residual_index`) or None."""

    features: np.ndarray
    scale: np.ndarray
    phys: np.ndarray
    ekf: np.ndarray | None
    truth: np.ndarray | None
    base: np.ndarray | None = None  # (n, 3) SI a residual window model's filter forces, its correction's base


def table_targets(
    tab: pd.DataFrame,
    name: str,
    spec,
    sd: Mapping,
    ship,
    physics_cfg,
    outputs,
    U_floor: float,
    lambda_d: float,
    features: np.ndarray | None = None,
) -> TableTargets:
    """Features, scale and scaled targets of ``tab`` (the ``name`` table): the data preparation of every
    training, from scratch (:func:`fit_pine`) and from a base model (``pine.deploy.finetune``). ``features``:
    computed by the caller (:func:`split_features`), else from ``tab``."""
    scale = force_scale(outputs, sd, speed(tab), U_floor)
    if features is None:
        features = without_warm_up(spec, tab, f"{name} table")
    feats = features
    # a window model has no features where its lag is still to come, none to learn from in its filter's warm-up
    rows = np.isfinite(feats).all(axis=1)
    if len(rows) and not rows.any():
        raise FeatureError(
            f"{name} table: no row to learn from ({len(rows)} rows, all in the in-model filter's warm-up or "
            "before the window's reach): a longer run, or ekf.warmup.max_s"
        )
    base = residual_index(spec)
    return TableTargets(
        features=feats[rows],
        scale=scale[rows],
        phys=(physics_forces(tab, ship, physics_cfg) / scale)[rows],
        ekf=(stack_forces(tab, EKF_COLUMNS) / scale)[rows] if lambda_d > 0 else None,
        truth=stack_forces(tab, FORCES)[rows] if all(f in tab.columns for f in FORCES) else None,
        base=None if base is None else feats[rows][:, base],
    )


def training_tensors(train: TableTargets, val: TableTargets, norm: Normalization) -> tuple[tuple, dict]:
    """(batch, val_data) for :func:`train_full_batch`: inputs and targets standardized by ``norm`` as float32
    tensors; ``val_data`` also holds the validation truth and ``to_si`` (standardized prime -> SI forces). A
    residual model's network is the correction: its targets are the standardized targets less its base's."""
    t32 = lambda a: None if a is None else torch.as_tensor(np.asarray(a, dtype=np.float32))  # noqa: E731

    def offset(tt: TableTargets) -> np.ndarray | float:
        return 0.0 if tt.base is None else (tt.base / tt.scale - norm.out_mean) / norm.out_std

    def zf(F, tt):
        return None if F is None else (F - norm.out_mean) / norm.out_std - offset(tt)

    batch = (
        t32((train.features - norm.in_mean) / norm.in_std),
        t32(zf(train.phys, train)),
        t32(zf(train.ekf, train)),
    )
    val_offset = offset(val)

    def to_si(z: np.ndarray) -> np.ndarray:
        return ((z + val_offset) * norm.out_std + norm.out_mean) * val.scale

    val_data = {
        "x": t32((val.features - norm.in_mean) / norm.in_std),
        "F_phys": t32(zf(val.phys, val)),
        "F_ekf": t32(zf(val.ekf, val)),
        "truth": val.truth,
        "to_si": to_si,
    }
    return batch, val_data


@dataclass
class FitSetup:
    """What a training prepares before its network: the configs read through their schemas, the ship, the
    feature spec, the (train, val) targets and the normalization fitted on the training split."""

    mc: ModelConfig
    lc: LossConfig
    tc: TrainerConfig
    pc: PhysicsConfig
    sd: dict
    spec: FeatureSpec
    tr: TableTargets
    va: TableTargets
    norm: Normalization


def fit_setup(
    train, val, ship, model_cfg, loss_cfg, trainer_cfg, physics_cfg=None, ekf_cfg=None, sensor_sigmas=None
) -> FitSetup:
    """The data preparation of :func:`fit_pine` (and of every network of a pack, ``pine.model.fit_pack``): the
    model's input representation (:func:`model_spec`; a window model's in-model EKF from ``ekf_cfg`` and the
    training run's ``sensor_sigmas``), the targets of both splits and the normalization."""
    mc, lc, tc = typed(ModelConfig, model_cfg), typed(LossConfig, loss_cfg), trainer_config(trainer_cfg)
    pc = typed(PhysicsConfig, physics_cfg)
    sd = ship_dict(ship)
    spec = model_spec(mc, ship, train, ekf_cfg, sensor_sigmas)
    outputs, U_floor = mc.outputs, mc.U_floor
    require_labels(train, val, lc.lambda_d)
    f_tr, f_va = split_features(spec, train, val)
    tr = table_targets(train, "train", spec, sd, ship, pc, outputs, U_floor, lc.lambda_d, f_tr)
    va = table_targets(val, "val", spec, sd, ship, pc, outputs, U_floor, lc.lambda_d, f_va)
    # output statistics of the physics targets (always present)
    norm = Normalization.fit(tr.features, tr.phys, outputs, U_floor)
    return FitSetup(mc, lc, tc, pc, sd, spec, tr, va, norm)


def seeded_network(mc: ModelConfig, spec, seed: int) -> tuple[dict, torch.nn.Module]:
    """(net_cfg, network) of ``model`` for the input representation ``spec`` (:func:`network_for`: an MLP,
    or a window network), initialized after seeding torch and numpy; a residual model's correction starts at
    zero (its output layers zeroed: the model starts as its filter)."""
    torch.manual_seed(int(seed))
    np.random.seed(int(seed) % 2**32)
    net_cfg = {
        "hidden_layers": mc.hidden_layers,
        "width": mc.width,
        "activation": mc.activation,
        "skip": mc.skip,
        **({"arch": mc.window_net} if is_window(spec) else {}),
    }
    net = network_for(spec, net_cfg)
    return net_cfg, zero_correction(net) if residual_index(spec) is not None else net


def correction_decay(spec) -> float:
    """The L2 penalty toward zero of a residual model's correction (``model.residual_l2``, Adam's coupled
    weight decay, added to the optimizer's); 0 for any other model."""
    return float(spec.residual_l2) if residual_index(spec) is not None else 0.0


def fit_pine(
    train: pd.DataFrame,
    val: pd.DataFrame,
    ship,
    model_cfg,
    loss_cfg,
    trainer_cfg,
    physics_cfg=None,
    seed: int = 0,
    callbacks: Sequence[Callable[[int, dict], None]] = (),
    log_to_mlflow: bool = True,
    ekf_cfg=None,
    sensor_sigmas: Mapping | None = None,
) -> FitResult:
    """Train PINE on ``train``, validating on ``val`` (contract tables).

    X_ekf, Y_ekf, N_ekf are required when ``loss.lambda_d`` > 0; truth X, Y, N in ``val`` (optional) adds
    val NRMSE/R^2. The learning rate is constant (nothing depends on the total number of epochs, so the
    state at epoch e of a long run is the state of an e-epoch run). With ``log_to_mlflow`` and an active
    MLflow run, the per-epoch history and the final metrics are logged to it. The configs are config nodes or
    mappings; a key they lack takes its schema's default (pine.config.model). A window model (``model.lag_s``
    set, pine.model.window) keeps its own causal EKF: ``ekf_cfg``, resolved settings or the raw config with
    the training run's ``sensor_sigmas`` (:func:`model_spec`).
    """
    st = fit_setup(train, val, ship, model_cfg, loss_cfg, trainer_cfg, physics_cfg, ekf_cfg, sensor_sigmas)
    mc, lc, tc, spec, norm, sd, tr, va = st.mc, st.lc, st.tc, st.spec, st.norm, st.sd, st.tr, st.va
    net_cfg, net = seeded_network(mc, spec, seed)
    info = {**run_info(tc, lc, seed, train, val, spec), "physics": plain(st.pc)}
    result = train_network(net, net_cfg, spec, norm, sd, (tr, va), tc, lc, callbacks, log_to_mlflow, info)
    if mc.uncertainty == "variance":
        if mc.calibration_folds >= 2:
            feats, resid = cross_fitted_residuals(st, net_cfg, seed, mc.calibration_folds)
        else:
            feats, resid = va.features, reference(va, lc.lambda_d) - result.model.forces(va.features)
        std_label = label_std(pd.concat([train, val]) if mc.calibration_folds >= 2 else val, lc.lambda_d)
        result.model.fit_uncertainty(feats, resid, std_label)
        result.metrics.update(result.model.uncertainty.metrics("calibration"))
    log.info(
        "trained PINE (lambda_d=%g) %d epochs in %.1f s: %s",
        lc.lambda_d,
        tc.epochs,
        result.wall_s,
        {
            k: round(v, 4)
            for k, v in result.metrics.items()
            if k.startswith("val/") and ("nrmse" in k or k == "val/loss")
        },
    )
    return result


def reference(tt: TableTargets, lambda_d: float) -> np.ndarray:
    """(n, 3) SI the pseudo-labels a residual is taken against: the L_d labels, or the eq. 1-3 targets."""
    return (tt.ekf if lambda_d > 0 and tt.ekf is not None else tt.phys) * tt.scale


def subset(tt: TableTargets, rows: np.ndarray) -> TableTargets:
    pick = lambda a: None if a is None else a[rows]  # noqa: E731
    return TableTargets(
        tt.features[rows], tt.scale[rows], tt.phys[rows], pick(tt.ekf), pick(tt.truth), pick(tt.base)
    )


def guard_samples(spec) -> int:
    """Samples on either side of a held-out fold kept out of its training: one input window (and the lag)."""
    if is_window(spec):
        return spec.history_samples + spec.k_lag
    return int(getattr(spec, "history", 0)) * int(getattr(spec, "history_stride", 1))


def cross_fitted_residuals(
    st: FitSetup, net_cfg: Mapping, seed: int, folds: int
) -> tuple[np.ndarray, np.ndarray]:
    """(features (n, k), residuals (n, 3) SI) over the whole training run (train + val rows in time order):
    each of ``folds`` contiguous folds estimated by a network trained, as the model was (same seed, epochs,
    normalization), on the other rows less a guard of :func:`guard_samples` around the fold. The calibration
    data of the variance head (pine.model.uncertainty): held out, and representative of the whole run."""
    whole = TableTargets(
        np.concatenate([st.tr.features, st.va.features]),
        np.concatenate([st.tr.scale, st.va.scale]),
        np.concatenate([st.tr.phys, st.va.phys]),
        None if st.tr.ekf is None else np.concatenate([st.tr.ekf, st.va.ekf]),
        None,
        None if st.tr.base is None else np.concatenate([st.tr.base, st.va.base]),
    )
    n, guard = len(whole.features), guard_samples(st.spec)
    edges = np.linspace(0, n, int(folds) + 1).astype(int)
    resid = np.full((n, 3), np.nan)
    idx = np.arange(n)
    for lo, hi in zip(edges[:-1], edges[1:]):
        held = subset(whole, idx[lo:hi])
        fit_rows = idx[(idx < lo - guard) | (idx >= hi + guard)]
        _, net = seeded_network(st.mc, st.spec, seed)
        batch, val_data = training_tensors(subset(whole, fit_rows), held, st.norm)
        train_full_batch(
            net,
            st.tc,
            st.lc.lambda_d,
            st.lc.lambda_p,
            st.tc.epochs,
            st.tc.val_every,
            val_data,
            (),
            batch,
            correction_decay(st.spec),
        )
        model = PineModel(st.spec, st.norm, net_cfg, st.sd, net=net)
        resid[lo:hi] = reference(held, st.lc.lambda_d) - model.forces(held.features)
    return whole.features, resid


def model_spec(mc: ModelConfig, ship, train: pd.DataFrame, ekf_cfg=None, sensor_sigmas=None):
    """The input representation of a ``model`` config: a FeatureSpec (pointwise), or a WindowSpec when
    ``model.lag_s`` is set (its in-model EKF from ``ekf_cfg`` with R resolved on the training table).

    ``ekf_cfg``: the EKF settings resolved for ``ship`` and the training run's sensors
    (:func:`pine.ekf.model.resolve`); or the raw ``ekf`` config (None: the schema's), resolved here with
    ``sensor_sigmas`` when the window model runs the filter."""
    if mc.uncertainty not in UNCERTAINTY:
        raise ConfigError(f"model.uncertainty={mc.uncertainty!r}: choose one of {list(UNCERTAINTY)}")
    sd = ship_dict(ship)
    if mc.lag_s is None:
        return FeatureSpec(
            inputs=mc.inputs,
            rudder=mc.rudder,
            history=mc.history,
            history_stride=mc.history_stride,
            L=sd["L"],
            history_frame=mc.history_frame,
            x_G=sd["x_G"],
        )
    uses_ekf = any(c in (EKF_CHANNEL, EKF_RATES) for c in mc.window_inputs)
    if not uses_ekf:
        return window_spec(mc, filter_ship(ship, "si"), sample_interval(train, "train table"), None, train)

    ekf = ekf_cfg if isinstance(ekf_cfg, EKFSettings) else resolve(ekf_cfg, ship, sensor_sigmas)
    return window_spec(mc, filter_ship(ship, ekf.units), sample_interval(train, "train table"), ekf, train)


def without_warm_up(spec, table: pd.DataFrame, source: str) -> np.ndarray:
    """The features (T, k) of ``table`` with NaN on the rows whose window reads the in-model EKF's warm-up
    (:meth:`pine.model.window.WindowSpec.warm_rows`, from the same filter run as the features): its states there
    rest on the start-up, not on the data, and no loss should fit them (the rows are left out like those whose
    lag is still to come)."""
    if not is_window(spec) or not spec.uses_ekf:
        return spec.features(table, source)
    feats, warm = spec.features_and_warm(table, source)
    out = np.array(feats, copy=True)
    out[~warm] = np.nan
    return out


def split_features(
    spec, train: pd.DataFrame, val: pd.DataFrame
) -> tuple[np.ndarray | None, np.ndarray | None]:
    """A window model's features of a chronological train/val split, computed over the joined record so the
    validation split's window (and its in-model EKF) carries on from the training split instead of starting
    cold; the training rows whose lag reaches into the validation split are left out (NaN). (None, None) for a
    pointwise model or tables that do not join (each is then computed on its own)."""
    if not is_window(spec) or not len(train) or not len(val):
        return None, None
    t_tr, t_va = train["t"].to_numpy(float), val["t"].to_numpy(float)
    if abs(t_va[0] - t_tr[-1] - spec.dt) > 1e-6 * spec.dt:
        return None, None
    joined = pd.concat([train, val], ignore_index=True)
    feats = without_warm_up(spec, joined, "train+val table")
    f_tr, f_va = feats[: len(train)].copy(), feats[len(train) :]
    if spec.k_lag:
        f_tr[-spec.k_lag :] = np.nan
    return f_tr, f_va


def trainer_config(trainer_cfg) -> TrainerConfig:
    """The ``trainer`` node or a mapping read through its schema (pine.config.model.TrainerConfig); at least one
    epoch."""
    tc = typed(TrainerConfig, trainer_cfg)
    if tc.epochs < 1:
        raise ConfigError(f"trainer.epochs must be >= 1, got {tc.epochs}")
    return tc


def input_states(spec, table: pd.DataFrame) -> str:
    """What the velocities u, v, r a model reads were: ``smoothed`` for a pointwise model trained on a table
    whose u, v, r were replaced by zero-phase smoothed states (``pine.ekf.smoothing`` keeps the measured
    values beside them in ``u_raw`` ...: each input then uses the future, an offline estimator);
    ``water-relative`` for a pointwise model trained on a voyage whose u, v the current made water-relative
    (``u_ground`` kept beside them, pine.voyage.current); else ``measured`` (a window model reads the measured
    over-ground values, pine.model.window.measured). ``pine estimate`` refuses the first two: a stream gives
    neither the future nor the current."""
    if is_window(spec):
        return "measured"
    if any(c + RAW in table.columns for c in VELOCITIES):
        return "smoothed"
    return "water-relative" if any(c + GROUND in table.columns for c in VELOCITIES) else "measured"


def run_info(
    tc: TrainerConfig, lc: LossConfig, seed: int, train: pd.DataFrame, val: pd.DataFrame, spec=None
) -> dict:
    """What every training records about itself in its model's ``info`` (model.json); ``spec``: the model's
    input representation (:func:`input_states`)."""
    return {
        "input_states": input_states(spec, train),
        "epochs": tc.epochs,
        "lambda_d": lc.lambda_d,
        "lambda_p": lc.lambda_p,
        "seed": int(seed),
        "n_train": len(train),
        "n_val": len(val),
        "dt": sample_interval(train) if len(train) > 1 else None,  # [s] the sample time it was trained at
    }


def train_network(
    net,
    net_cfg: Mapping,
    spec: FeatureSpec,
    norm: Normalization,
    sd: Mapping,
    tables: tuple[TableTargets, TableTargets],
    tc: TrainerConfig,
    lc: LossConfig,
    callbacks: Sequence[Callable[[int, dict], None]],
    log_to_mlflow: bool,
    info: dict,
) -> FitResult:
    """Train ``net`` (seeded by the caller) on the (train, val) ``tables`` standardized by ``norm``
    (:func:`train_full_batch`) and wrap it as a PineModel: the tail of every training, from scratch
    (:func:`fit_pine`) and from a base model (``pine.deploy.finetune``)."""
    batch, val_data = training_tensors(*tables, norm)
    module, wall = train_full_batch(
        net,
        tc,
        lc.lambda_d,
        lc.lambda_p,
        tc.epochs,
        tc.val_every,
        val_data,
        callbacks,
        batch,
        correction_decay(spec),
    )
    result = fit_result(net, net_cfg, spec, norm, sd, module, wall, info)
    if log_to_mlflow:
        log_history(result)
    return result


def fit_result(net, net_cfg, spec, norm, sd, module, wall: float, info: dict) -> FitResult:
    """The FitResult of a trained ``net``: ``module`` is its training's PineLightning or packed MemberRun."""
    metrics = {**module.last_val, "train/loss": module.history["train/loss"][-1][1], "train/wall_s": wall}
    model = PineModel(spec, norm, net_cfg, sd, net=net, info=info)
    return FitResult(model, module.history, metrics, wall, info)


def train_model(
    cfg, data, name: str = "pine", callbacks=(), log_to_mlflow: bool = True, ekf=None
) -> FitResult:
    """:func:`fit_pine` on a stage's prepared ``data`` (anything with ``train``, ``val``, ``ship``: a
    SimulationData or VoyageData) with ``cfg.model``, ``cfg.loss``, ``cfg.trainer``, ``cfg.physics`` and
    ``cfg.seed``: the training of ``pine simulation``, ``pine voyage`` and every ``pine search`` trial. ``name``
    labels the training for a caller (the search's trial name); it does not change the result. ``ekf``: the
    window model's EKF settings (:class:`pine.ekf.model.EKFSettings`, the training run's sensors); None: those
    the data were labelled with (``data.ekf_settings``: ``ekf.tune`` and the ship model's form applied), else
    ``cfg.ekf``, resolved when the model needs it."""
    if ekf is None:
        ekf = getattr(data, "ekf_settings", None)
    return fit_pine(
        data.train,
        data.val,
        data.ship,
        cfg.model,
        cfg.loss,
        cfg.trainer,
        cfg.physics,
        seed=cfg.seed,
        callbacks=callbacks,
        log_to_mlflow=log_to_mlflow,
        ekf_cfg=cfg.ekf if ekf is None else ekf,
        sensor_sigmas=(getattr(data, "meta", None) or {}).get("train", {}).get("sensor_sigmas"),
    )


def require_labels(train: pd.DataFrame, val: pd.DataFrame, lambda_d: float) -> None:
    """L_d (eq. 14) needs the EKF pseudo-labels in both tables."""
    if lambda_d > 0:
        for name, tab in (("train", train), ("val", val)):
            missing = [c for c in EKF_COLUMNS if c not in tab.columns]
            if missing:
                raise ConfigError(
                    f"{name} table: column {missing[0]!r} (EKF pseudo-label) is needed when loss.lambda_d > 0; run the EKF first or set loss.lambda_d=0"
                )


def train_full_batch(
    net,
    trainer_cfg,
    lambda_d: float,
    lambda_p: float,
    epochs: int,
    val_every: int,
    val_data: dict,
    callbacks: Sequence[Callable[[int, dict], None]],
    batch: tuple,
    weight_decay: float = 0.0,
) -> tuple[Any, float]:
    """Run the Lightning loop: one full-batch Adam step per epoch on whole tensors ``batch`` =
    (x, F_phys, F_ekf or None), validation inside the module every ``val_every`` epochs, no checkpoints.
    Returns (module with its history and last validation, wall time [s]); the network is left in eval mode.
    ``trainer_cfg``: the ``trainer`` node or a mapping (pine.config.model.TrainerConfig); ``weight_decay``:
    an L2 penalty added to the optimizer's (:func:`correction_decay`).

    A plain MLP with Adam trains as a pack of one (:mod:`pine.model.packed`: feature-major products, manual
    backpropagation, one Lightning step per validation interval); other networks or optimizers, and
    ``trainer.engine=autograd``, through :class:`PineLightning` (autograd, one Lightning step per epoch)."""
    tc = typed(TrainerConfig, trainer_cfg)
    factory = _optimizer_factory(tc, weight_decay)
    adam = packed.adam_settings(factory)
    if tc.engine == "auto" and adam is not None and packed.mlp_structure(net) is not None:
        member = packed.Member.from_net(net, lambda_d, lambda_p, adam[0], batch[2] is not None)
        runs, wall = packed.train_packed(
            [net],
            [member],
            batch,
            val_data,
            epochs,
            val_every,
            tc.history_every,
            [list(callbacks)],
            isolate=False,
            adam=adam[1],
            progress_bar=_progress_bar(tc),
        )
        return runs[0], wall
    if tc.engine not in ("auto", "autograd"):
        raise ConfigError(f"trainer.engine must be auto or autograd, got {tc.engine!r}")
    module = PineLightning(
        net, factory, lambda_d, lambda_p, epochs, val_every, val_data, callbacks, tc.history_every
    )
    wall = fit_lightning(module, epochs, _progress_bar(tc), batch)
    net.eval()
    return module, wall


def _progress_bar(tc: TrainerConfig) -> bool:
    return sys.stderr.isatty() if tc.progress_bar == "auto" else bool(tc.progress_bar)


def log_history(result: FitResult, run_id: str | None = None) -> None:
    """Per-epoch history and final metrics to the MLflow run ``run_id`` (default: the active run; none: nothing
    logged), batched: one request per 1000 points."""
    import mlflow
    from mlflow.entities import Metric

    if run_id is None:
        active = mlflow.active_run()
        if active is None:
            return
        run_id = active.info.run_id
    now = int(time.time() * 1000)
    points = [
        Metric(k, float(v), now, int(e))
        for k, pts in result.history.items()
        for e, v in pts
        if math.isfinite(float(v))
    ]
    client = mlflow.MlflowClient()
    for i in range(0, len(points), 1000):
        client.log_batch(run_id, metrics=points[i : i + 1000], synchronous=True)
    final = [
        Metric(f"final/{k}", float(v), now, 0) for k, v in result.metrics.items() if math.isfinite(float(v))
    ]
    client.log_batch(run_id, metrics=final, synchronous=True)
