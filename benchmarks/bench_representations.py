"""20/20 test accuracy of PINE per input representation (the crux of issue 4): 10/10 train, 20/20 test,
real EKF labels, default trainer (3000 epochs). Prints one Markdown row per variant.

Usage: .venv/bin/python benchmarks/bench_representations.py SENSORS [variant ...]
  SENSORS: ideal | realistic (realistic uses physics=savgol); variant: "k=v,k=v" over model.* keys plus
  lambda_d, lr, epochs, window and order (savgol), e.g. "inputs=nondim,rudder=true,activation=relu,lambda_d=1".
"""

from __future__ import annotations

import copy
import logging
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

DEFAULT_VARIANTS = [
    "inputs=paper,lambda_d=0",
    "inputs=paper,lambda_d=1",
    "inputs=no_positions,lambda_d=0",
    "inputs=nondim,lambda_d=0",
    "inputs=nondim,rudder=true,lambda_d=0",
    "inputs=nondim,rudder=true,activation=relu,lambda_d=0",
    "inputs=nondim,history=1,activation=relu,lambda_d=0",
    "inputs=no_positions,history=1,activation=relu,outputs=standard,lambda_d=0",
]


def main(sensors: str, variants: list[str]) -> None:
    import torch

    torch.set_num_threads(1)
    from omegaconf import open_dict

    from pine.config import compose
    from pine.metrics import force_metrics
    from pine.model import train_model
    from pine.schema import FORCES
    from pine.simulated import prepare_simulation

    logging.disable(logging.INFO)
    overrides = [f"sensors={sensors}"] + (["physics=savgol"] if sensors == "realistic" else [])
    cfg = compose("simulation", overrides)
    data = prepare_simulation(cfg)
    m = data.metrics
    fmt = lambda pre: " | ".join(f"{m[f'{pre}/{f}/r2']:.4f} / {m[f'{pre}/{f}/nrmse']:.4f}" for f in FORCES)  # noqa: E731
    print(f"sensors={sensors} ({' '.join(overrides)}); cells: test R^2 / NRMSE")
    print("| variant | val NRMSE mean | X | Y | N | train s |\n|---|---|---|---|---|---|")
    print(f"| EKF (labels) | - | {fmt('ekf/test')} | - |", flush=True)
    truth = {f: data.test[f].to_numpy() for f in FORCES}
    for spec in variants:
        c = copy.deepcopy(cfg)
        with open_dict(c):
            c.trainer.val_every = 500
            for kv in spec.split(","):
                k, v = kv.split("=")
                v = {"true": True, "false": False}.get(v, v)
                if k == "lr":
                    c.trainer.optimizer.lr = float(v)
                elif k == "lambda_d":
                    c.loss.lambda_d = float(v)
                elif k == "epochs":
                    c.trainer.epochs = int(v)
                elif k in ("window", "order"):
                    c.physics[k] = int(v)
                else:
                    c.model[k] = int(v) if isinstance(v, str) and v.isdigit() else v
        t0 = time.perf_counter()
        fit = train_model(c, data, spec, log_to_mlflow=False)
        m = force_metrics(truth, fit.model.predict(data.test), "t")
        print(
            f"| {spec} | {fit.metrics['val/nrmse_mean']:.4f} | {fmt('t')} | {time.perf_counter() - t0:.0f} |",
            flush=True,
        )


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "ideal", sys.argv[2:] or DEFAULT_VARIANTS)
