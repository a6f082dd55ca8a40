"""Transfer of a trained PINE to another ship (paper sec. 2.5, "fine-tuned for other ships").

The fine-tuned model starts from the base model's weights *and* its normalization: the network is a
function of standardized inputs to standardized prime-system forces, and keeping those statistics keeps that
function (it is the thing being transferred). The new ship enters through its particulars: eq. 1-3 targets
(m, I_zz, x_G), the prime-system scale 0.5 rho L d U^2 of the output (and L in non-dimensional inputs).
Training is the same data preparation (:func:`pine.model.fit.table_targets`, ``training_tensors``), loss,
optimizer and full-batch loop as :func:`pine.model.fit_pine` (its Lightning module), so "equal budget" against a
scratch run means the same epochs, optimizer, data and seed.
"""

from __future__ import annotations

import copy
import logging
from collections.abc import Callable, Mapping, Sequence

import numpy as np
import pandas as pd
import torch

from pine.config import ConfigError, plain, typed
from pine.config.model import LossConfig
from pine.model import FitResult, PineModel
from pine.model import fit as fitmod
from pine.model.features import FeatureSpec, Normalization

log = logging.getLogger("pine.finetune")


def inputs_out_of_range(base: PineModel, feats: np.ndarray, n_std: float = 10.0) -> list[str]:
    """Features whose target-data mean lies more than ``n_std`` base standard deviations from the base mean
    (e.g. UTM positions of a voyage against the local frame of a simulation-trained base)."""
    z = np.abs(feats.mean(0) - base.norm.in_mean) / base.norm.in_std
    return [n for n, zi in zip(base.feature_names, z) if zi > n_std]


def finetune_pine(
    base: PineModel,
    train: pd.DataFrame,
    val: pd.DataFrame,
    ship,
    loss_cfg,
    trainer_cfg,
    physics_cfg=None,
    *,
    inputs: str = "auto",
    seed: int = 0,
    callbacks: Sequence[Callable[[int, dict], None]] = (),
    log_to_mlflow: bool = True,
) -> FitResult:
    """Continue training ``base`` on another ship's ``train`` table (``val`` for validation), contract tables
    with EKF labels when ``loss.lambda_d`` > 0. Returns a FitResult whose model carries the new ship.

    ``inputs``: ``base`` keeps the base's input standardization; ``refit`` re-estimates it on ``train`` (the
    output statistics, prime-system and ship-independent, stay); ``auto`` refits only when some target feature
    lies far outside the base's training range (:func:`inputs_out_of_range`), as UTM positions do for a
    simulation-trained base. ``result.info["inputs"]`` says which was used."""
    lc, tc = typed(LossConfig, loss_cfg), fitmod.trainer_config(trainer_cfg)
    sd = fitmod.ship_dict(ship)
    spec = FeatureSpec(**{**base.spec.to_dict(), "L": sd["L"], "x_G": sd["x_G"]})
    norm = copy.deepcopy(base.norm)
    if inputs not in ("auto", "base", "refit"):
        raise ConfigError(f"finetune.inputs={inputs!r}: choose auto, base or refit")
    fitmod.require_labels(train, val, lc.lambda_d)
    tr, va = (
        fitmod.table_targets(tab, name, spec, sd, ship, physics_cfg, norm.outputs, norm.U_floor, lc.lambda_d)
        for tab, name in ((train, "train"), (val, "val"))
    )
    far = inputs_out_of_range(base, tr.features)
    refit = inputs == "refit" or (inputs == "auto" and bool(far))
    if refit:
        fitted = Normalization.fit(tr.features, np.zeros((len(tr.features), 3)), norm.outputs, norm.U_floor)
        norm.in_mean, norm.in_std = fitted.in_mean, fitted.in_std
        log.info(
            "fine-tuning with the input standardization refitted on the target data (%s)",
            f"far outside the base: {far}" if far else "finetune.inputs=refit",
        )
    torch.manual_seed(int(seed))
    net = copy.deepcopy(base.net)
    net.train()
    info = {
        **base.info,
        **fitmod.run_info(tc, lc, seed, train, val, spec),
        "finetuned_from": {"ship": base.ship.get("name"), "info": base.info},
        "inputs": "refit" if refit else "base",
        "inputs_far": far,
    }
    return fitmod.train_network(
        net, base.net_cfg, spec, norm, sd, (tr, va), tc, lc, callbacks, log_to_mlflow, info
    )


def scratch_config(base: PineModel, model_cfg: Mapping | None = None) -> dict:
    """The model config of an equal-architecture scratch run: the base's network and inputs."""
    mc = dict(plain(model_cfg))
    mc.update(base.net_cfg)
    # L and x_G are the ship's (fit_pine takes them from the ship it trains on), not model config keys
    mc.update({k: v for k, v in base.spec.to_dict().items() if k not in ("L", "x_G")})
    mc["outputs"], mc["U_floor"] = base.norm.outputs, base.norm.U_floor
    return mc
