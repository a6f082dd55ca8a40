"""The neural variant of the identification (``identify.neural.enabled=true``): PINE with inputs
[u, v, r, delta, n] and a learned added-mass term, F = -M_A a + f(state, controls)
(:class:`pine.simulator.neural.StructuredForces`), trained on the same run, labels and losses as the polynomial.

The loss is PINE's (eq. 13-15, :class:`pine.model.module.PineLightning`): L_d against the force labels of
``identify.labels`` and L_p against eq. 1-3 of the same states by finite differences, in units of the training
forces' standard deviations, plus ``added_mass_prior`` times the squared log ratio of M_A to its empirical
prior. The states and controls are those the regression uses (:func:`pine.identify.labelled_run`); the
accelerations a are central differences of those states (the derivatives of the eq. 1-3 targets). The run is split chronologically as the polynomial's regularisation is
chosen: trained on the first ``1 - val_fraction``, the checkpoint whose open-loop prediction of the rest is best
(:func:`pine.identify.open_loop_score`, every ``select_every`` epochs) is kept (``select=prediction``). The trained model is the simulator's
hydrodynamic model (:class:`pine.simulator.neural.NeuralHydrodynamics`) for the validation maneuvers.
"""

from __future__ import annotations

import copy
import dataclasses
import logging
import math
import time
from dataclasses import dataclass

import numpy as np
import pandas as pd
import torch
from torch import nn

from pine import physics
from pine.config.identify import IdentifyConfig, NeuralIdentifyConfig
from pine.data.dataset import sample_interval
from pine.errors import ConfigError
from pine.identify import heading_of, labelled_run, open_loop_score, prior_coefficients
from pine.identify.predict import predict_with
from pine.identify.regressors import with_coefficients
from pine.metrics import r2_score
from pine.model.module import PineLightning, fit_lightning
from pine.schema import FORCES, TIME
from pine.ship import Ship
from pine.simulator.mmg import MMGModel
from pine.simulator.neural import (
    ACTIVATIONS,
    FEATURES,
    NeuralHydrodynamics,
    StructuredForces,
    baseline_forces,
    trained_for,
)

log = logging.getLogger("pine.identify")


@dataclass
class NeuralFit:
    """A trained neural model: ``net``, the simulator's ``hydro`` over it, ``metrics`` (``fit/train/*``,
    ``fit/val/*``: R^2 against the labels on the training part and the held-out end of the run, ``added_mass/*`` learned / prior, ``time/train_s``), ``info`` (what
    :meth:`StructuredForces.save` stores beside the weights)."""

    net: StructuredForces
    hydro: NeuralHydrodynamics
    metrics: dict
    info: dict


class _InLossUnits(nn.Module):
    """The forces of ``net`` divided by ``scale`` (3,): the units PineLightning's loss compares in."""

    def __init__(self, net: StructuredForces, scale: torch.Tensor):
        super().__init__()
        self.net = net
        self.register_buffer("scale", scale)

    def forward(self, x):
        return self.net(x) / self.scale


class _StructuredLightning(PineLightning):
    """PineLightning's loss plus the added-mass prior; Adam with weight decay on the network's weights only
    (the added masses have their own prior)."""

    def __init__(self, net, *, prior_weight: float, lr: float, weight_decay: float, **kwargs):
        super().__init__(net, None, **kwargs)  # no optimizer factory: configure_optimizers below
        self.prior_weight, self.lr, self.weight_decay = float(prior_weight), float(lr), float(weight_decay)

    def configure_optimizers(self):
        net = self.net.net
        weights = [*net.mlp.parameters(), *net.linear.parameters()]
        groups = [{"params": weights, "weight_decay": self.weight_decay}, {"params": [net.log_added_mass]}]
        return torch.optim.Adam(groups, lr=self.lr)

    def training_step(self, batch, batch_idx):
        loss = super().training_step(batch, batch_idx)
        return loss + self.prior_weight * self.net.net.prior_penalty()


def prior_added_masses(ship: Ship, prior: str) -> np.ndarray:
    """(m_x, m_y, J_z) [kg, kg, kg m^2] of the prior ``identify.prior`` (empirical: main particulars only)."""
    model = MMGModel(with_coefficients(ship, prior_coefficients(ship, prior)[0]))
    return np.array([model.m_x, model.m_y, model.J_z])


def check_config(icfg: IdentifyConfig) -> None:
    """ConfigError naming the ``identify.neural`` key (or identify.val_fraction) whose value cannot be used: the
    stage calls it before any work."""
    ncfg = icfg.neural
    if ncfg.activation not in ACTIVATIONS:
        raise ConfigError(f"identify.neural.activation={ncfg.activation!r}: one of {', '.join(ACTIVATIONS)}")
    if ncfg.baseline not in ("prior", "none"):
        raise ConfigError(f"identify.neural.baseline={ncfg.baseline!r}: prior or none")
    if ncfg.select not in ("prediction", "last"):
        raise ConfigError(f"identify.neural.select={ncfg.select!r}: prediction or last")
    if ncfg.select == "prediction" and not 0.0 < icfg.val_fraction < 1.0:
        raise ConfigError(
            f"identify.val_fraction={icfg.val_fraction}: the neural checkpoint choice needs a held-out part in (0, 1)"
        )
    if ncfg.epochs < 1 or ncfg.hidden_layers < 0 or ncfg.width < 1:
        raise ConfigError("identify.neural.epochs and width must be positive, hidden_layers >= 0")


def fit_neural(
    table, ship: Ship, icfg: IdentifyConfig, lambda_d: float, lambda_p: float, source: str = "<run>"
) -> NeuralFit:
    """Train the structured model on one labelled run (the table :func:`pine.identify.identify` takes)."""
    ncfg: NeuralIdentifyConfig = icfg.neural
    check_config(icfg)
    t, u, v, r, delta, n, X, Y, N = labelled_run(table, icfg.labels, source, icfg.trim_s)
    dt = sample_interval(pd.DataFrame({TIME: t}))
    du, dv, dr = physics.time_derivative(np.column_stack([u, v, r]), dt).T
    F_phys = np.column_stack(physics.forces_from_motion(ship.m, ship.I_zz, ship.x_G, u, v, r, du, dv, dr))
    F_label = np.column_stack([X, Y, N])
    x = np.column_stack([u, v, r, delta, n, du, dv, dr])
    prior_values = prior_coefficients(ship, icfg.prior)[0]
    baseline = MMGModel(with_coefficients(ship, prior_values)) if ncfg.baseline == "prior" else None
    if baseline is not None:  # the network learns the correction of the prior's MMG forces
        x = np.column_stack([x, baseline_forces(baseline, u, v, r, delta, n)])
    cut = int(round(len(t) * (1.0 - icfg.val_fraction)))
    train, val = slice(0, cut), slice(cut, None)

    torch.manual_seed(ncfg.seed)
    M_A0 = prior_added_masses(ship, icfg.prior)
    constants = {"rho": ship.rho, "L": ship.L, "d": ship.d, "U0": ship.U0, "n_ref": float(np.mean(n))}
    constants["U_floor"] = 0.05 * ship.U0
    k = len(FEATURES)
    shape = {"hidden_layers": ncfg.hidden_layers, "width": ncfg.width, "activation": ncfg.activation}
    raw = StructuredForces(constants, M_A0, np.zeros(k), np.ones(k), np.zeros(3), np.ones(3), **shape)
    T = lambda a: torch.as_tensor(a, dtype=torch.float32)  # noqa: E731
    with torch.no_grad():  # statistics of the training part: features, and the prime forces f must give
        z = raw.features(*(T(x[train, i]) for i in range(5))).numpy()
        q = raw.prime_scale(T(x[train, 0]), T(x[train, 1])).numpy()
    target = (F_phys[train] + M_A0 * x[train, 5:8] - (x[train, 8:11] if baseline is not None else 0.0)) / q
    std = z.std(0)
    net = StructuredForces(
        constants,
        M_A0,
        z.mean(0),
        np.where(std > 1e-9, std, 1.0),  # a constant feature (n of a constant-rps run) stays 0
        target.mean(0),
        target.std(0),
        **shape,
    )
    scale = T(F_phys[train].std(0))
    batch = (T(x[train]), T(F_phys[train]) / scale, T(F_label[train]) / scale)
    val_data = {"x": T(x[val]), "F_phys": T(F_phys[val]) / scale, "F_ekf": T(F_label[val]) / scale}
    info = {
        "ship": ship.name,
        "ship_particulars": trained_for(ship),
        "labels": icfg.labels,
        "prior": icfg.prior,
        "n_range_rps": [float(n.min()), float(n.max())],
        "U_range_m_s": [float(np.hypot(u, v).min()), float(np.hypot(u, v).max())],
        "delta_range_rad": [float(delta.min()), float(delta.max())],
        "baseline_coefficients": None
        if baseline is None
        else {k: (v if isinstance(v, str) else float(v)) for k, v in dataclasses.asdict(baseline.c).items()},
    }
    metrics: dict[str, float] = {}
    best = {"score": math.inf, "state": None, "epoch": ncfg.epochs}
    run = (t, u, v, r, heading_of(table, icfg.labels, icfg.trim_s), delta, n)
    held_out = np.arange(cut, len(t))

    def select(epoch: int, _metrics) -> None:  # the held-out part predicted open loop by this checkpoint
        hydro = NeuralHydrodynamics(net, ship, info, baseline)
        score = open_loop_score(lambda tab, s0: predict_with(hydro, tab, s0), run, held_out)
        metrics[f"select/score/{epoch}"] = score
        if score < best["score"]:
            best.update(score=score, state=copy.deepcopy(net.state_dict()), epoch=epoch)

    prediction = ncfg.select == "prediction"
    every = max(1, min(ncfg.select_every, ncfg.epochs)) if prediction else ncfg.epochs
    module = _StructuredLightning(
        _InLossUnits(net, scale),
        lambda_d=lambda_d,
        lambda_p=lambda_p,
        epochs=ncfg.epochs,
        val_every=every,
        val_data=val_data,
        callbacks=[select] if prediction else [],
        prior_weight=ncfg.added_mass_prior,
        lr=ncfg.lr,
        weight_decay=ncfg.weight_decay,
    )
    t0 = time.perf_counter()
    fit_lightning(module, ncfg.epochs, False, batch)
    metrics["time/train_s"] = time.perf_counter() - t0
    if best["state"] is not None:
        net.load_state_dict(best["state"])
        metrics["select/epoch"], metrics["select/score"] = float(best["epoch"]), best["score"]
    elif prediction:  # every checkpoint's held-out prediction diverged
        log.warning(
            "identify.neural.select=prediction: every checkpoint diverged on the held-out part; keeping the last"
        )
        metrics["select/epoch"], metrics["select/score"] = float(ncfg.epochs), math.inf
    net.eval()
    with torch.no_grad():
        F_hat = net(T(x)).numpy()
    for part, rows in (("train", train), ("val", val)):  # in-sample, and the held-out end of the run
        for i, f in enumerate(FORCES):
            metrics[f"fit/{part}/{f}/r2"] = r2_score(F_label[rows, i], F_hat[rows, i])
    for name, learned, prior in zip(("m_x", "m_y", "J_z"), net.added_mass.detach().numpy(), M_A0):
        metrics[f"added_mass/{name}_over_prior"] = float(learned / prior)
    info["epochs"] = int(best["epoch"])
    info["added_mass"], info["added_mass_prior"] = net.added_mass.detach().tolist(), M_A0.tolist()
    hydro = NeuralHydrodynamics(net, ship, info, baseline)
    return NeuralFit(net, hydro, metrics, info)
