"""Fine-tuning benchmark (issue 7): a KASS-proxy PINE(L_p) exported to the registry, fine-tuned on KVLCC2 zigzags,
against the same architecture trained from scratch for the same 150 epochs.

Workload (formerly the floor of tests/test_deploy.py, which now fine-tunes the suite's tiny exported run and
checks the behaviour only): base model fit on a 600 s 10/10 zigzag of the KASS-proxy at 0.2 s for 600 epochs,
saved in a stage run dir and exported (``pine export``) into a fresh MLflow store in a temp dir; ``pine finetune``
on KVLCC2 (600 s train, 400 s test, 0.2 s, 150 epochs, lambda_d = 0).
Checks (exit 1 when one fails): fine-tuned test NRMSE < 0.8 (measured 0.680), at least 0.1 below the base model
as it is (measured 0.911), below scratch on the test and validation runs (measured 0.720), vs. truth and vs. the
eq. 1-3 targets.

Usage: .venv/bin/python benchmarks/bench_finetune.py [--quick]   (--quick: the same run; it takes seconds)
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path

from checks import check, finish, start_fixed_workload


def base_model(root: Path) -> Path:
    """The KASS-proxy PINE(L_p) in a stage run dir (models/pine_lp beside .hydra/config.yaml)."""
    from hydra.utils import instantiate
    from omegaconf import OmegaConf

    from pine.config import compose
    from pine.data import chronological_split
    from pine.model import fit_pine
    from pine.simulator import simulate_dataset

    cfg = compose("simulation", ["experiment=paper_sim", "train_maneuver.duration=600", "simulator.dt=0.2"])
    ship = instantiate(cfg.ship)
    table, _, _, _ = simulate_dataset(
        ship, instantiate(cfg.train_maneuver), instantiate(cfg.sensors), OmegaConf.to_container(cfg.simulator)
    )
    train, val = chronological_split(table, 0.75)
    loss = {"lambda_d": 0.0, "lambda_p": 1.0}
    fit = fit_pine(
        train, val, ship, cfg.model, loss, {"epochs": 600, "val_every": 300}, cfg.physics, log_to_mlflow=False
    )
    fit.model.save(root / "models" / "pine_lp")
    (root / ".hydra").mkdir(parents=True)
    OmegaConf.save(cfg, root / ".hydra" / "config.yaml")
    return root / "models" / "pine_lp"


def main() -> None:
    start_fixed_workload("the fine-tuning floors")
    from hydra.core.global_hydra import GlobalHydra

    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    with tempfile.TemporaryDirectory(prefix="pine-bench-finetune-") as tmp:
        tmp = Path(tmp)
        uri = f"sqlite:///{tmp / 'mlruns' / 'mlflow.db'}"
        t0 = time.perf_counter()
        model_dir = base_model(tmp / "base")
        GlobalHydra.instance().clear()
        export = compose("export", [f"source.path={model_dir}", f"tracking.uri={uri}"])
        run_stage(stage_named("export"), export, tmp / "export")
        GlobalHydra.instance().clear()
        cfg = compose(
            "finetune",
            [
                "base_model=models:/pine-kass@champion",
                f"tracking.uri={uri}",
                "ship=kvlcc2",
                "train_maneuver.duration=600",
                "test_maneuver.duration=400",
                "simulator.dt=0.2",
                "trainer.epochs=150",
                "trainer.val_every=50",
                "loss.lambda_d=0",
                "register.name=pine-kvlcc2",
            ],
        )
        run_stage(stage_named("finetune"), cfg, tmp / "ft")
        m = json.loads((tmp / "ft" / "metrics.json").read_text())
        wall = time.perf_counter() - t0
    print(
        f"finetune KASS-proxy -> KVLCC2, {m['compare/epochs']} epochs each, {wall:.0f} s: test mean NRMSE "
        f"base {m['base/test/nrmse_mean']:.3f}, fine-tuned {m['finetune/test/nrmse_mean']:.3f}, "
        f"scratch {m['scratch/test/nrmse_mean']:.3f}"
    )
    ft, sc, base = m["finetune/test/nrmse_mean"], m["scratch/test/nrmse_mean"], m["base/test/nrmse_mean"]
    check("fine-tuned test NRMSE < 0.8", ft < 0.8, f"{ft:.3f}")
    check("fine-tuned at least 0.1 below the base model", ft < base - 0.1, f"{ft:.3f} vs {base:.3f}")
    check("fine-tuned below scratch (test)", ft < sc, f"{ft:.3f} vs {sc:.3f}")
    for key in ("val/nrmse_mean", "val/nrmse_phys_mean"):
        check(f"fine-tuned below scratch ({key})", m[f"finetune/{key}"] < m[f"scratch/{key}"])
    finish()


if __name__ == "__main__":
    main()
