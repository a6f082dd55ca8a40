"""Test-stretch accuracy of PINE on the synthetic voyage per model configuration (issue 6 target: R^2 >= 0.95
on X, Y, N against the truth and better than the EKF). Prints one Markdown row per variant; asserts nothing.

The data part is exactly ``pine voyage``'s (the one voyage data preparation, pine.voyage.prepare.prepare_voyage,
before smoothing and label choice); it runs once and is cached in /tmp (keyed by the voyage/ekf config). Each
variant is then one ``pine.model.train_model`` on the train stretch (25 % chronological validation) and a
prediction on the test stretch, scored against the truth.

The base configuration is ``pine voyage``'s default (conf/voyage.yaml with data=synthetic_voyage); the
previous default is the variant
"inputs=no_positions,history=0,history_frame=rates,activation=tanh,lambda_d=1,labels=ekf,derivative=savgol,smooth=none".

Usage: .venv/bin/python benchmarks/bench_voyage_representations.py [--sub K] [--epochs E] [--physics] [variant ...]
  variant: "k=v,k=v" over model.* keys plus lambda_d, lambda_p, lr, epochs, window / order / derivative
  (physics), labels (ekf | rts), e.g. "history=1,history_frame=body,activation=linear,inputs=nondim".
  --sub K: train on every K-th sample of the train stretch (features and physics targets are computed on the
  full-rate table first, so subsampling only thins the training rows).
  --physics: also print R^2 of the eq. 1-3 savgol targets vs truth on the test stretch per window.
"""

from __future__ import annotations

import hashlib
import logging
import pickle
import sys
import time
from pathlib import Path
from types import SimpleNamespace

ROOT = Path(__file__).resolve().parents[1]
PHYS_KEYS = ("window", "order", "derivative")
LOSS_KEYS = ("lambda_d", "lambda_p")


def _val(s: str):
    for cast in (int, float):
        try:
            return cast(s)
        except ValueError:
            pass
    return {"true": True, "false": False}.get(s.lower(), s)


def prepare(cfg):
    """(ship, train_lab, test_lab list) as pine voyage builds them (cached)."""
    from omegaconf import OmegaConf, open_dict

    from pine.voyage.prepare import load_ship, prepare_voyage

    masked = OmegaConf.create(
        OmegaConf.to_container(OmegaConf.masked_copy(cfg, ["voyage", "ekf", "data", "ship"]))
    )
    with open_dict(masked):  # PINE-only keys do not change the EKF labels
        masked.voyage.pop("smooth", None), masked.voyage.pop("labels", None)
    key = hashlib.sha1(("v3" + OmegaConf.to_yaml(masked)).encode()).hexdigest()[:12]
    cache = Path(f"/tmp/pine_bench_voyage_{key}.pkl")
    ship = load_ship(cfg)
    if cache.exists():
        return ship, *pickle.loads(cache.read_bytes())
    unsmoothed = cfg.copy()
    with open_dict(unsmoothed):  # each variant smooths and chooses its labels itself
        unsmoothed.voyage.smooth, unsmoothed.voyage.labels = None, "ekf"
    data = prepare_voyage(unsmoothed)
    train_lab, test_lab = data.train_lab, data.test_pieces
    cache.write_bytes(pickle.dumps((train_lab, test_lab)))
    return ship, train_lab, test_lab


def main(argv: list[str]) -> None:
    import numpy as np
    import pandas as pd
    import torch

    torch.set_num_threads(1)
    from omegaconf import open_dict

    from pine.config import compose, typed
    from pine.config.voyage import SmoothConfig, VoyageConfig
    from pine.metrics import force_metrics
    from pine.model import train_model
    from pine.schema import FORCES
    from pine.targets import physics_forces
    from pine.voyage.prepare import training_tables

    logging.disable(logging.INFO)
    sub, epochs, show_phys, variants = 1, None, False, []
    it = iter(argv)
    for a in it:
        if a == "--sub":
            sub = int(next(it))
        elif a == "--epochs":
            epochs = int(next(it))
        elif a == "--physics":
            show_phys = True
        else:
            variants.append(a)
    cfg = compose("voyage")
    t0 = time.perf_counter()
    ship, train_lab, test_lab = prepare(cfg)
    test = pd.concat(test_lab, ignore_index=True)
    truth = {f: test[f].to_numpy(float) for f in FORCES}
    r2 = lambda est: " / ".join(f"{force_metrics(truth, est, 'p')[f'p/{f}/r2']:.3f}" for f in FORCES)  # noqa: E731
    print(
        f"synthetic voyage: {len(train_lab)} train, {len(test)} test samples ({len(test_lab)} pieces); data {time.perf_counter() - t0:.1f} s; cells test R^2 X / Y / N"
    )
    print(f"| EKF (forward) | {r2({f: test[f'{f}_ekf'].to_numpy() for f in FORCES})} |")
    if "X_rts" in test:
        print(f"| EKF+RTS | {r2({f: test[f'{f}_rts'].to_numpy() for f in FORCES})} |")
    if show_phys:
        for w in (11, 21, 31, 41, 61, 91, 121):
            for order in (2, 3):
                pc = {"derivative": "savgol", "window": w, "order": order}
                ph = np.concatenate([physics_forces(p, ship, pc) for p in test_lab])
                print(
                    f"| L_p targets savgol w={w} o={order} | {r2({f: ph[:, j] for j, f in enumerate(FORCES)})} |"
                )
    print("| variant | test R^2 X / Y / N | val loss | train s |\n|---|---|---|---|", flush=True)
    for var in variants:
        kv = dict(p.split("=", 1) for p in var.split(",") if p)
        c = cfg.copy()
        with open_dict(c):
            for k, v in kv.items():
                v = _val(v)
                if k in PHYS_KEYS:
                    c.physics[k] = v
                elif k in LOSS_KEYS:
                    c.loss[k] = v
                elif k == "lr":
                    c.trainer.optimizer.lr = v
                elif k == "epochs":
                    c.trainer.epochs = v
                elif k == "labels":
                    c.voyage.labels = v
                elif (
                    k == "smooth"
                ):  # Gaussian sigmas [s] of u/v/r, e.g. smooth=40/25/15; smooth=none: raw states
                    c.voyage.smooth = (
                        None
                        if str(v) == "none"
                        else {
                            "sigma_s": dict(zip("uvr", map(float, str(v).split("/")))),
                            "rts_weight": typed(SmoothConfig, c.voyage.smooth).rts_weight
                            if c.voyage.smooth
                            else SmoothConfig.rts_weight,
                        }
                    )
                elif k == "rts_weight":  # after smooth=... in the variant
                    c.voyage.smooth["rts_weight"] = v
                else:
                    c.model[k] = v
            if epochs is not None and "epochs" not in kv:
                c.trainer.epochs = epochs
            c.trainer.progress_bar = False
        _, test_use, train, val = training_tables(train_lab, test_lab, typed(VoyageConfig, c.voyage))
        if sub > 1:
            train, val = _thin(train, sub), _thin(val, sub)
        t1 = time.perf_counter()
        fit = train_model(c, SimpleNamespace(train=train, val=val, ship=ship), log_to_mlflow=False)
        est = {
            f: np.concatenate([np.asarray(fit.model.predict(p)[f], float) for p in test_use]) for f in FORCES
        }
        print(
            f"| {var} | {r2(est)} | {fit.metrics.get('val/loss', float('nan')):.4g} | {time.perf_counter() - t1:.0f} |",
            flush=True,
        )


def _thin(tab, sub):
    """1/sub of the rows as contiguous blocks (the first 1/sub of each of 10 chunks): fit_pine computes history
    features and derivative targets from the table, so every-K-th-row thinning would change them; blocks keep
    them exact except at the 9 block joins."""
    import numpy as np
    import pandas as pd

    n = len(tab)
    edges = np.linspace(0, n, 11).astype(int)
    return pd.concat(
        [tab.iloc[a : a + (b - a) // sub] for a, b in zip(edges[:-1], edges[1:])], ignore_index=True
    )


if __name__ == "__main__":
    main(sys.argv[1:])
