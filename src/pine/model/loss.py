"""The PINE loss, paper eq. 13-15, on normalized forces (n, 3).

Both terms are computed in the model's normalized output units (see ``pine.model.features``), so X, Y and
N weigh alike; the physics targets X_k, Y_k, N_k themselves come from eq. 1-3 in ``pine.physics``.
"""

from __future__ import annotations

import torch


def data_loss(F_hat: torch.Tensor, F_ekf: torch.Tensor) -> torch.Tensor:
    """Eq. (14): L_d = 1/N sum_k [(X^_k - X~_k)^2 + (Y^_k - Y~_k)^2 + (N^_k - N~_k)^2]; inputs (n, 3)."""
    return ((F_hat - F_ekf) ** 2).sum(dim=1).mean()


def physics_loss(F_hat: torch.Tensor, F_phys: torch.Tensor) -> torch.Tensor:
    """Eq. (15): L_p = 1/N sum_k [(X^_k - X_k)^2 + ...] with X_k, Y_k, N_k from eq. 1-3; inputs (n, 3)."""
    return ((F_hat - F_phys) ** 2).sum(dim=1).mean()


def total_loss(F_hat, F_phys, F_ekf, lambda_d: float, lambda_p: float):
    """Eq. (13): L = lambda_d L_d + lambda_p L_p. Returns (L, L_d, L_p); L_d is 0 without labels."""
    L_p = physics_loss(F_hat, F_phys)
    L_d = data_loss(F_hat, F_ekf) if F_ekf is not None else torch.zeros((), dtype=F_hat.dtype)
    return lambda_d * L_d + lambda_p * L_p, L_d, L_p
