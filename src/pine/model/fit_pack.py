"""Many trainings at once: the configs of a sweep's trials trained as packs (:mod:`pine.model.packed`).

:func:`train_models` is :func:`pine.model.fit.train_model` for a list of configs on one prepared ``data``: each
result equals that config's own ``train_model`` up to float rounding. Configs that differ only in what a pack
holds per network (layers, width, activation, lambda_d, lambda_p, learning rate, seed) train as one pack;
others in separate packs; a network that cannot be packed (not a plain MLP, an optimizer other than Adam,
``trainer.engine=autograd``) trains alone through ``train_model``.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Callable, Sequence
from typing import Any

from pine import machine
from pine.config import plain, typed
from pine.config.model import LossConfig, ModelConfig
from pine.model import fit, packed
from pine.model.fit import FitResult

log = logging.getLogger("pine.model")

# What a pack holds per network; every other key of model, trainer and physics must be equal within a pack.
PER_NETWORK = {"model": ("hidden_layers", "width", "activation"), "trainer.optimizer": ("lr",)}


def pack_key(cfg) -> str:
    """The configuration a pack's networks share: model, trainer and physics without the per-network keys."""
    model = {k: v for k, v in plain(cfg.model).items() if k not in PER_NETWORK["model"]}
    trainer = plain(cfg.trainer)
    trainer["optimizer"] = {
        k: v
        for k, v in dict(trainer.get("optimizer") or {}).items()
        if k not in PER_NETWORK["trainer.optimizer"]
    }
    return json.dumps(
        {"model": model, "trainer": trainer, "physics": plain(cfg.physics)}, sort_keys=True, default=str
    )


def train_models(
    cfgs: Sequence,
    data,
    names: Sequence[str] | None = None,
    callbacks: Sequence[Sequence[Callable[[int, dict], None]]] | None = None,
    tile_rows: int = packed.DEFAULT_TILE_ROWS,
) -> list[FitResult | BaseException]:
    """Train every config of ``cfgs`` on ``data`` (as :func:`pine.model.fit.train_model`), compatible ones as one
    pack. ``callbacks[i]`` are config i's validation callbacks ``cb(epoch, metrics)``; one that raises (a pruned
    trial) stops that network alone. Returns per config its FitResult, or the exception that stopped it (a
    callback's, or the error of a training that failed). Nothing is logged to MLflow (the caller logs each
    result to its own run: ``pine.model.fit.log_history(result, run_id)``)."""
    n = len(cfgs)
    names = list(names or [f"pine-{i}" for i in range(n)])
    callbacks = [list(c) for c in (callbacks or [[] for _ in range(n)])]
    results: list[Any] = [None] * n
    groups: dict[str, list[int]] = {}
    for i, cfg in enumerate(cfgs):
        groups.setdefault(pack_key(cfg), []).append(i)
    for members in groups.values():
        try:
            alone = _train_pack([cfgs[i] for i in members], data, [callbacks[i] for i in members], tile_rows)
        except Exception as exc:  # the shared setup failed (a bad config or table): every member failed
            for i in members:
                results[i] = exc
            continue
        for i, res in zip(members, alone):
            results[i] = res
    for i, res in enumerate(results):
        if res is _ALONE:
            try:
                results[i] = fit.train_model(cfgs[i], data, names[i], callbacks[i], log_to_mlflow=False)
            except Exception as exc:
                results[i] = exc
    return results


_ALONE = object()  # marks a config that cannot be packed: trained by train_model afterwards


def _train_pack(cfgs: Sequence, data, callbacks: Sequence[Sequence[Callable]], tile_rows: int) -> list:
    """Train configs that share their :func:`pack_key` as one pack; entries ``_ALONE`` for networks that cannot
    be packed."""
    losses = [typed(LossConfig, c.loss) for c in cfgs]
    widest = max(
        range(len(cfgs)), key=lambda i: losses[i].lambda_d
    )  # the labels are needed if anyone uses L_d
    cfg0 = cfgs[widest]
    if (
        typed(ModelConfig, cfg0.model).lag_s is not None
    ):  # a window model (own EKF, window net): trained alone
        return [_ALONE] * len(cfgs)
    st = fit.fit_setup(data.train, data.val, data.ship, cfg0.model, cfg0.loss, cfg0.trainer, cfg0.physics)
    batch, val_data = fit.training_tensors(st.tr, st.va, st.norm)
    out: list[Any] = [_ALONE] * len(cfgs)
    nets, members, net_cfgs, infos, where = [], [], [], [], []
    for i, cfg in enumerate(cfgs):
        mc = typed(ModelConfig, cfg.model)
        tc = fit.trainer_config(cfg.trainer)
        adam = packed.adam_settings(fit._optimizer_factory(tc))
        net_cfg, net = fit.seeded_network(mc, st.spec, cfg.seed)
        if tc.engine != "auto" or adam is None or packed.mlp_structure(net) is None:
            continue
        lc = losses[i]
        members.append(packed.Member.from_net(net, lc.lambda_d, lc.lambda_p, adam[0], batch[2] is not None))
        nets.append(net)
        net_cfgs.append(net_cfg)
        infos.append(
            {**fit.run_info(tc, lc, cfg.seed, data.train, data.val, st.spec), "physics": plain(st.pc)}
        )
        where.append(i)
    if not members:
        return out
    adams = {
        packed.adam_settings(fit._optimizer_factory(fit.trainer_config(cfgs[i].trainer)))[1] for i in where
    }
    if len(adams) > 1:  # pack_key keeps the optimizer's other keys equal: cannot happen
        raise ValueError(f"one pack with different Adam settings: {adams}")
    tc = st.tc
    runs, wall = packed.train_packed(
        nets,
        members,
        batch,
        val_data,
        tc.epochs,
        tc.val_every,
        tc.history_every,
        [callbacks[i] for i in where],
        isolate=True,
        adam=adams.pop(),
        tile_rows=tile_rows,
        progress_bar=fit._progress_bar(tc),
        threads=machine.pack_threads(tc.pack_threads),
    )
    log.info("trained a pack of %d PINE networks, %d epochs, in %.1f s", len(members), tc.epochs, wall)
    for k, i in enumerate(where):
        run = runs[k]
        if run.error is not None:
            out[i] = run.error
        else:
            out[i] = fit.fit_result(nets[k], net_cfgs[k], st.spec, st.norm, st.sd, run, wall, infos[k])
    return out
