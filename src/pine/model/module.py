"""LightningModule of PINE: L = lambda_d L_d + lambda_p L_p (eq. 13-15), full batch, Adam.

One training epoch is one full-batch step (the data are small); epochs are counted by the global step so
the Lightning loop adds little per epoch. Validation runs every ``val_every`` epochs and at the last one,
inside the module (no Lightning val loop, no checkpoint writes), and calls the user callbacks.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import lightning as L
import numpy as np
import torch

from pine.metrics import nrmse, r2_score
from pine.model.loss import total_loss
from pine.schema import FORCES


class PineLightning(L.LightningModule):
    def __init__(
        self,
        net: torch.nn.Module,
        optimizer_factory: Callable,
        lambda_d: float,
        lambda_p: float,
        epochs: int,
        val_every: int,
        val_data: dict,
        callbacks: Sequence[Callable] = (),
        history_every: int = 1,
    ):
        super().__init__()
        self.net = net
        self.optimizer_factory = optimizer_factory
        self.lambda_d, self.lambda_p = float(lambda_d), float(lambda_p)
        self.epochs, self.val_every = int(epochs), max(1, int(val_every))
        self.val_data = val_data
        self.user_callbacks = list(callbacks)
        self.history_every = max(1, int(history_every))
        self.history: dict[str, list[tuple[int, float]]] = {}
        self.last_val: dict[str, float] = {}

    def configure_optimizers(self):
        return self.optimizer_factory(self.net.parameters())

    def training_step(self, batch, batch_idx):
        x, F_phys, F_ekf = batch
        loss, L_d, L_p = total_loss(self.net(x), F_phys, F_ekf, self.lambda_d, self.lambda_p)
        epoch = self.global_step + 1
        if epoch % self.history_every == 0 or epoch == self.epochs:
            for key, val in (("train/loss", loss), ("train/loss_d", L_d), ("train/loss_p", L_p)):
                self.history.setdefault(key, []).append((epoch, float(val.detach())))
        return loss

    def on_train_batch_end(self, outputs, batch, batch_idx):
        epoch = self.global_step  # already advanced by the optimizer step
        if epoch % self.val_every == 0 or epoch >= self.epochs:
            metrics = self.validate()
            for key, val in metrics.items():
                self.history.setdefault(key, []).append((epoch, val))
            self.last_val = metrics
            for cb in self.user_callbacks:
                cb(epoch, dict(metrics))

    @torch.no_grad()
    def validate(self) -> dict[str, float]:
        """The metrics of :func:`validation_metrics` for the network on the validation data."""
        was_training = self.net.training
        self.net.eval()
        z = self.net(self.val_data["x"])
        self.net.train(was_training)
        return validation_metrics(z, self.val_data, self.lambda_d, self.lambda_p)


@torch.no_grad()
def validation_metrics(z: torch.Tensor, vd: dict, lambda_d: float, lambda_p: float) -> dict[str, float]:
    """val/loss, val/loss_d, val/loss_p (normalized units) of the network outputs ``z`` (n, 3) on the validation
    data ``vd`` (``pine.model.fit.training_tensors``) and, with truth, val/{X,Y,N}/{nrmse,r2}, val/nrmse_mean."""
    loss, L_d, L_p = total_loss(z, vd["F_phys"], vd["F_ekf"], lambda_d, lambda_p)
    out = {"val/loss": float(loss), "val/loss_d": float(L_d), "val/loss_p": float(L_p)}
    if vd.get("truth") is not None:
        F = vd["to_si"](z.double().numpy())
        vals = []
        for i, f in enumerate(FORCES):
            out[f"val/{f}/nrmse"] = nrmse(vd["truth"][:, i], F[:, i])
            out[f"val/{f}/r2"] = r2_score(vd["truth"][:, i], F[:, i])
            vals.append(out[f"val/{f}/nrmse"])
        out["val/nrmse_mean"] = float(np.mean(vals)) if all(math.isfinite(v) for v in vals) else float("nan")
    return out


class RepeatBatch(torch.utils.data.IterableDataset):
    """The full training batch, forever: one item = one epoch; the trainer stops at max_steps."""

    def __init__(self, batch):
        super().__init__()
        self.batch = batch

    def __iter__(self):
        while True:
            yield self.batch
