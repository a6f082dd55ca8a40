"""The fully connected network of paper sec. 2.4 and the self-contained export module."""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from pine.errors import ConfigError

ACTIVATIONS = {"linear": nn.Identity, "tanh": nn.Tanh, "relu": nn.ReLU, "sigmoid": nn.Sigmoid}


class SkipMLP(nn.Module):
    """MLP plus a linear map of the input: F = MLP(x) + W x + b. The linear part extrapolates linearly
    (in the prime system with a history window Y' and N' are nearly linear in the features); the MLP learns
    the nonlinear remainder."""

    def __init__(self, mlp: nn.Module, n_in: int, n_out: int):
        super().__init__()
        self.mlp = mlp
        self.linear = nn.Linear(n_in, n_out)

    def forward(self, x):
        return self.mlp(x) + self.linear(x)


def build_network(
    n_in: int, hidden_layers: int, width: int, activation: str, n_out: int = 3, skip: bool = False
) -> nn.Module:
    """MLP n_in -> hidden_layers x width (activation) -> n_out (linear output); ``skip`` adds a linear input-output path."""
    if activation not in ACTIVATIONS:
        raise ConfigError(f"model.activation={activation!r}: choose one of {list(ACTIVATIONS)}")
    layers: list[nn.Module] = []
    prev = n_in
    for _ in range(int(hidden_layers)):
        layers += [nn.Linear(prev, int(width)), ACTIVATIONS[activation]()]
        prev = int(width)
    layers.append(nn.Linear(prev, n_out))
    mlp = nn.Sequential(*layers)
    return SkipMLP(mlp, n_in, n_out) if skip else mlp


class ForceExport(nn.Module):
    """Raw features (n, k) float32 -> SI forces (n, 3) [N, N, N m], normalization baked in (ONNX-ready).

    U for the prime system is read from the features: column ``U`` (nondim inputs) or sqrt(u^2 + v^2).
    ``base_index``: a residual model's feature columns of SI forces the network's (standardized) output corrects
    (standard outputs only): F = features[:, base_index] + z out_std, the base itself where z = 0.
    """

    def __init__(
        self,
        net: nn.Module,
        norm,
        ship: dict,
        speed_index: tuple[str, tuple[int, ...]],
        base_index: list[int] | None = None,
    ):
        super().__init__()
        self.net = net
        self.residual = base_index is not None
        if self.residual and norm.outputs == "prime":
            raise ValueError("a residual model corrects SI forces: it needs standard outputs")
        self.register_buffer("base_index", torch.as_tensor(list(base_index or []), dtype=torch.long))
        f32 = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float32))  # noqa: E731
        self.register_buffer("in_mean", f32(norm.in_mean))
        self.register_buffer("in_std", f32(norm.in_std))
        self.register_buffer("out_mean", f32(norm.out_mean))
        self.register_buffer("out_std", f32(norm.out_std))
        prime = norm.outputs == "prime"
        q = 0.5 * ship["rho"] * ship["L"] * ship["d"] if prime else 1.0
        self.register_buffer("q", f32([q, q, q * (ship["L"] if prime else 1.0)]))
        self.prime = prime
        self.U_floor = float(norm.U_floor)
        self.speed_kind, idx = speed_index
        self.i0 = int(idx[0])
        self.i1 = int(idx[-1])

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        z = self.net((features - self.in_mean) / self.in_std)
        if self.residual:
            return features.index_select(1, self.base_index) + z * self.out_std
        F = z * self.out_std + self.out_mean
        if self.prime:
            if self.speed_kind == "U":
                U = features[:, self.i0 : self.i0 + 1]
            else:
                u, v = features[:, self.i0 : self.i0 + 1], features[:, self.i1 : self.i1 + 1]
                U = torch.sqrt(u * u + v * v)
            U = torch.clamp(U, min=self.U_floor)
            return F * self.q * U * U
        return F * self.q
