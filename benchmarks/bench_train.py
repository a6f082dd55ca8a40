"""One 3000-epoch PINE training (5 x 15 tanh, full batch, the 10/10 training split) through Lightning
(fit_pine: the packed engine, a pack of one; and trainer.engine=autograd, PineLightning) against a plain torch
loop doing the same steps with autograd. Targets: fit_pine <= 6 s; Lightning (autograd) <= 1.5 x plain.

Usage: .venv/bin/python benchmarks/bench_train.py [epochs]
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]


def main(epochs: int = 3000) -> None:
    torch.set_num_threads(1)
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.config import load_option
    from pine.data import chronological_split
    from pine.model import build_network, fit_pine, total_loss
    from pine.model.features import FeatureSpec, Normalization, force_scale, speed
    from pine.schema import EKF_COLUMNS, FORCES
    from pine.simulator import simulate_dataset
    from pine.targets import physics_forces

    ship = instantiate(load_option("ship", "kass"))
    man = instantiate(load_option("maneuver", "zigzag_10_10"))
    sens = instantiate(load_option("sensors", "ideal"))
    table, *_ = simulate_dataset(ship, man, sens, OmegaConf.to_container(load_option("simulator", "mmg")))
    rng = np.random.default_rng(0)
    for f, label in zip(FORCES, EKF_COLUMNS):  # stand-in labels: this measures speed, not accuracy
        table[label] = table[f] + 0.05 * table[f].std() * rng.normal(size=len(table))
    train, val = chronological_split(table, 0.75)
    mc = load_option("model", "pine")
    lc = load_option("loss", "pine")
    tc = load_option("trainer", "default")
    tc.epochs = epochs

    t0 = time.perf_counter()
    fit = fit_pine(train, val, ship, mc, lc, tc, log_to_mlflow=False)
    t_packed = time.perf_counter() - t0
    tc.engine = "autograd"
    t0 = time.perf_counter()
    fit_autograd = fit_pine(train, val, ship, mc, lc, tc, log_to_mlflow=False)
    t_lightning = time.perf_counter() - t0

    # the same steps in plain torch: same tensors, network, optimizer, loss, validation cadence
    t0 = time.perf_counter()
    spec = FeatureSpec(inputs=mc.inputs, L=ship.L)
    sd = {**ship.mass_properties(), "L": ship.L, "d": ship.d, "rho": ship.rho}
    f_tr = spec.features(train)
    s_tr = force_scale(mc.outputs, sd, speed(train), mc.U_floor)
    p_tr = physics_forces(train, ship) / s_tr
    e_tr = np.column_stack([train[c] for c in EKF_COLUMNS]) / s_tr
    norm = Normalization.fit(f_tr, p_tr, mc.outputs, mc.U_floor)
    x = torch.tensor((f_tr - norm.in_mean) / norm.in_std, dtype=torch.float32)
    zp = torch.tensor((p_tr - norm.out_mean) / norm.out_std, dtype=torch.float32)
    ze = torch.tensor((e_tr - norm.out_mean) / norm.out_std, dtype=torch.float32)
    f_va = spec.features(val)
    s_va = force_scale(mc.outputs, sd, speed(val), mc.U_floor)
    xv = torch.tensor((f_va - norm.in_mean) / norm.in_std, dtype=torch.float32)
    zpv = torch.tensor((physics_forces(val, ship) / s_va - norm.out_mean) / norm.out_std, dtype=torch.float32)
    torch.manual_seed(0)
    net = build_network(x.shape[1], mc.hidden_layers, mc.width, mc.activation)
    opt = torch.optim.Adam(net.parameters(), lr=tc.optimizer.lr)
    for epoch in range(1, epochs + 1):
        opt.zero_grad()
        loss, _, _ = total_loss(net(x), zp, ze, lc.lambda_d, lc.lambda_p)
        loss.backward()
        opt.step()
        if epoch % tc.val_every == 0 or epoch == epochs:
            with torch.no_grad():
                float(((net(xv) - zpv) ** 2).sum(1).mean())
    t_plain = time.perf_counter() - t0
    print(
        f"bench_train: {epochs} epochs, {len(train)} training samples, 5 x 15 tanh, 1 thread, "
        f"load average {os.getloadavg()[0]:.2f} (1 min)"
    )
    print(
        f"  fit_pine, packed:     {t_packed:7.2f} s   ({1e3 * t_packed / epochs:.2f} ms/epoch, includes setup; target <= 6 s)"
    )
    print(
        f"  fit_pine, autograd:   {t_lightning:7.2f} s   ({1e3 * t_lightning / epochs:.2f} ms/epoch, includes setup)"
    )
    print(
        f"  plain torch loop:     {t_plain:7.2f} s   ({1e3 * t_plain / epochs:.2f} ms/epoch, includes setup)"
    )
    print(f"  ratio autograd lightning/plain: {t_lightning / t_plain:.2f}  (target <= 1.5)")
    print(
        f"  speed-up packed vs autograd lightning: {t_lightning / t_packed:.2f}x, vs plain: {t_plain / t_packed:.2f}x"
    )
    print(
        f"  final train/loss packed {fit.metrics['train/loss']:.5f}, autograd {fit_autograd.metrics['train/loss']:.5f}, "
        f"plain {float(loss.detach()):.5f}"
    )


if __name__ == "__main__":
    main(int(sys.argv[1]) if len(sys.argv) > 1 else 3000)
