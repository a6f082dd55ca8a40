"""LightningModule of PINE: L = lambda_d L_d + lambda_p L_p (eq. 13-15), full batch, Adam.

One training epoch is one full-batch step (the data are small); epochs are counted by the global step so
the Lightning loop adds little per epoch. Validation runs every ``val_every`` epochs and at the last one,
inside the module (no Lightning val loop, no checkpoint writes), and calls the user callbacks.
"""

from __future__ import annotations

import logging
import math
import time
import warnings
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


def fit_lightning(module, steps: int, progress_bar: bool, batch: tuple = ()) -> float:
    """``Trainer.fit`` of ``module`` for ``steps`` steps, each on the whole ``batch`` (no checkpoints, no
    logger, no Lightning validation loop: the module validates itself). Returns the wall time [s]."""
    import lightning as L
    from lightning.pytorch.callbacks import TQDMProgressBar

    loader = torch.utils.data.DataLoader(RepeatBatch(batch), batch_size=None, collate_fn=lambda b: b)
    _quiet_lightning()  # before the Trainer: it announces accelerators and tips when it is built
    trainer = L.Trainer(
        accelerator="cpu",
        devices=1,
        max_epochs=1,
        max_steps=steps,
        logger=False,
        enable_checkpointing=False,
        enable_progress_bar=progress_bar,
        callbacks=[TQDMProgressBar(refresh_rate=max(1, steps // 100))] if progress_bar else None,
        enable_model_summary=False,
        num_sanity_val_steps=0,
        limit_val_batches=0,
        inference_mode=False,
        deterministic=False,
        log_every_n_steps=max(steps, 1),
    )
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.filterwarnings(
            "ignore",
            message=".*(num_workers|does not have many workers|IterableDataset|max_epochs|GPU available|TPU available|LitLogger|litlogger|configure_optimizers).*",
        )
        trainer.fit(module, train_dataloaders=loader)
    return time.perf_counter() - t0


def _quiet_lightning():
    for name in (
        "lightning.pytorch.utilities.rank_zero",
        "pytorch_lightning.utilities.rank_zero",
        "lightning.pytorch.accelerators.cuda",
        "lightning.fabric.utilities.seed",
    ):
        logging.getLogger(name).setLevel(logging.WARNING)
