"""Paper sec. 3 as one stage: simulate (or read) the 10/10 and 20/20 runs, EKF on both, train PINE(L_p) and
PINE(L_p+L_d) on the 10/10 run (chronological 75/25), evaluate EKF and both PINEs on the 20/20 run.

The reusable halves live in the library: :func:`pine.data.simulated.prepare_simulation` (simulate or read,
EKF, smoothing, labels, split; also used by ``pine finetune`` and ``pine search``, which prepares once and
trains many times) and :func:`pine.model.train_model`; ``run(cfg, out)`` is the whole stage.
"""

from __future__ import annotations

import copy
import logging
import time
from pathlib import Path

import pandas as pd
from omegaconf import DictConfig, open_dict

from pine import plots, tracking
from pine.data import forces_of, has_forces, write_dataset
from pine.data.simulated import SimulationData, prepare_simulation, truth_of
from pine.metrics import force_metrics
from pine.model import FitResult, PineModel, train_model
from pine.runtime import plain
from pine.schema import EKF, FORCES, STD

log = logging.getLogger("pine.simulation")

METHODS = {"ekf": "EKF", "pine_lp": "PINE(L_p)", "pine_lp_ld": "PINE(L_p+L_d)"}


def with_lambda_d(cfg: DictConfig, lambda_d: float) -> DictConfig:
    """A copy of ``cfg`` with loss.lambda_d replaced (nothing else)."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.loss.lambda_d = float(lambda_d)
    return out


def table3(metrics: dict, split: str = "test") -> str:
    """Table 3 of the paper: R^2 and NRMSE per force (rows) and method (columns)."""
    present = [m for m in METHODS if f"{m}/{split}/X/r2" in metrics]
    head1 = "Force " + "".join(f"{METHODS[m]:^18}" for m in present)
    head2 = "      " + "".join(f"{'R^2':>8}{'NRMSE':>9} " for _ in present)
    rows = [head1, head2]
    for f in FORCES:
        rows.append(
            f"{f:<6}"
            + "".join(
                f"{metrics[f'{m}/{split}/{f}/r2']:>8.4f}{metrics[f'{m}/{split}/{f}/nrmse']:>9.4f} "
                for m in present
            )
        )
    return "\n".join(rows)


def _save_figure(fig, path: Path) -> None:
    """Write the PNG into the run dir and log that same file as an artifact of the active run."""
    import matplotlib.pyplot as plt
    import mlflow

    fig.savefig(path, dpi=110)
    plt.close(fig)
    if mlflow.active_run() is not None:
        mlflow.log_artifact(str(path))


def _log_inputs(data: SimulationData) -> None:
    import mlflow

    for name, tab, ctx in (
        ("train", data.train, "training"),
        ("validation", data.val, "validation"),
        ("test", data.test, "testing"),
    ):
        try:
            ds = mlflow.data.from_pandas(
                tab, name=f"{name}:{data.meta['train' if name != 'test' else 'test'].get('source', name)}"
            )
            mlflow.log_input(ds, context=ctx)
        except (
            Exception
        ) as exc:  # a dataset record is documentation; the stage's result does not depend on it
            log.warning("could not log dataset %s as MLflow input: %s", name, exc)


def log_model(model: PineModel, data: SimulationData, directory: Path) -> None:
    """The saved model directory as artifacts, and the export module as an MLflow PyTorch model with a signature."""
    import mlflow
    from mlflow.models import infer_signature

    mlflow.log_artifacts(str(directory), "pine_model")
    feats = model.features(data.test.iloc[:200])
    import torch

    with torch.no_grad():
        out = model.export_module()(torch.from_numpy(feats)).numpy()
    signature = infer_signature(feats, out)
    try:
        import lightning
        import torch as _t

        mlflow.pytorch.log_model(
            model.export_module(),
            name="model",
            signature=signature,
            input_example=feats[:5],
            pip_requirements=[
                f"torch=={_t.__version__.split('+')[0]}",
                f"lightning=={lightning.__version__}",
            ],
        )
    except TypeError:  # older MLflow: artifact_path instead of name
        mlflow.pytorch.log_model(model.export_module(), artifact_path="model", signature=signature)


def run(cfg: DictConfig, out: Path) -> dict:
    """The whole stage. Writes metrics.json, predictions_test.parquet, models/<method>/ and figures into ``out``."""
    import mlflow

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    figures = cfg.figures
    with tracking.stage_run(cfg, "simulation", run_name=f"simulation-{cfg.ship.name}") as parent:
        # EKF (nested run): labels for both runs, Fig. 4
        with mlflow.start_run(
            run_name="ekf", nested=True, tags={"pine.stage": "simulation", "pine.role": "ekf"}
        ):
            mlflow.log_params({f"ekf.{k}": str(v)[:500] for k, v in tracking.flatten(plain(cfg.ekf)).items()})
            data = prepare_simulation(cfg)
            tracking.log_metrics({k: v for k, v in data.metrics.items()})
            _log_inputs(data)
            if figures and truth_of(data.train_full) is not None:
                tab = data.train_full
                fig = plots.forces_figure(
                    tab["t"].to_numpy(),
                    truth_of(tab),
                    {"EKF": forces_of(tab, EKF)},
                    f"Fig. 4: EKF force estimates, training run ({data.meta['train'].get('source', '')})",
                )
                _save_figure(fig, out / "fig4_ekf_train.png")
        metrics = dict(data.metrics)
        runs = {"pine_lp": with_lambda_d(cfg, 0.0), "pine_lp_ld": cfg}
        fits: dict[str, FitResult] = {}
        preds = {"ekf": forces_of(data.test, EKF)}
        if has_forces(data.test, EKF + STD):  # the filter's covariance std (pine.ekf.EKFResult.label)
            preds["ekf"] |= {f + STD: v for f, v in forces_of(data.test, EKF + STD).items()}
        truth = truth_of(data.test)
        for name, run_cfg in runs.items():
            if name == "pine_lp_ld" and float(cfg.loss.lambda_d) == 0.0:
                log.info("loss.lambda_d=0: PINE(L_p+L_d) is PINE(L_p); reusing that model")
                fits[name] = fits["pine_lp"]
            else:
                with mlflow.start_run(
                    run_name=name,
                    nested=True,
                    tags={"pine.stage": "simulation", "pine.role": "training", "pine.method": name},
                ):
                    mlflow.log_params(
                        {
                            f"{g}.{k}": str(v)[:500]
                            for g in ("model", "loss", "trainer", "physics")
                            for k, v in tracking.flatten(plain(run_cfg[g])).items()
                        }
                        | {"seed": cfg.seed}
                    )
                    fits[name] = train_model(run_cfg, data, name)
                    model_dir = fits[name].model.save(out / "models" / name)
                    if cfg.log_models:
                        log_model(fits[name].model, data, model_dir)
                    if truth is not None:
                        tracking.log_metrics(
                            force_metrics(
                                truth, fits[name].model.predict(data.test, "test run"), f"{name}/test"
                            )
                        )
            preds[name] = fits[name].model.predict(data.test, "test run")
            metrics[f"time/train_{name}_s"] = fits[name].wall_s
            for k, v in fits[name].metrics.items():
                if k.startswith("val/"):
                    metrics[f"{name}/{k}"] = v
            if truth is not None:
                metrics.update(force_metrics(truth, preds[name], f"{name}/test"))
        if fits["pine_lp_ld"] is fits["pine_lp"]:
            (out / "models" / "pine_lp_ld").mkdir(parents=True, exist_ok=True)
            fits["pine_lp"].model.save(out / "models" / "pine_lp_ld")

        pred_table = pd.DataFrame({"t": data.test["t"].to_numpy(float)})
        if truth is not None:
            for f in FORCES:
                pred_table[f] = truth[f]
        for name, p in preds.items():
            for f in FORCES:
                pred_table[f"{f}_{name}"] = p[f]
                if f + STD in p:  # the estimate's standard deviation beside it
                    pred_table[f"{f}_{name}{STD}"] = p[f + STD]
        pred_path = write_dataset(
            pred_table,
            out / "predictions_test.parquet",
            {"kind": "predictions", "methods": list(preds), "test": data.meta["test"].get("source")},
        )
        mlflow.log_artifact(str(pred_path))

        if figures:
            hist = {METHODS[n]: fits[n].history for n in ("pine_lp", "pine_lp_ld")}
            fig = plots.loss_figure(hist, "Fig. 5: training loss", keys=("train/loss", "val/loss"))
            _save_figure(fig, out / "fig5_loss.png")
            est = {METHODS[n]: preds[n] for n in preds}
            fig = plots.forces_figure(
                data.test["t"].to_numpy(),
                truth,
                est,
                f"Fig. 6: force estimates, test run ({data.meta['test'].get('source', '')})",
            )
            _save_figure(fig, out / "fig6_test.png")
            if truth is not None:
                fig = plots.parity_figure(truth, est, "Parity, test run")
                _save_figure(fig, out / "parity_test.png")
        metrics["time/total_s"] = time.perf_counter() - t_start
        tracking.write_metrics_json(metrics, out)
        mlflow.set_tag("pine.run_dir", str(out.resolve()))
        run_id = parent.info.run_id
    uri, _ = tracking.resolve_tracking(cfg.tracking)
    text = table3(metrics) if truth is not None else "(no ground truth in the test run: no Table 3)"
    print(
        f"\nTable 3: hydrodynamic force estimation on the test run ({data.meta['test'].get('source', '')}, sensors {cfg.sensors.name})\n{text}"
    )
    if "physics/test/X/r2" in metrics:
        print(
            "reference, eq. 1-3 by finite differences of the test run's own states (R^2): "
            + "  ".join(f"{f} {metrics[f'physics/test/{f}/r2']:.4f}" for f in FORCES)
        )
    if cfg.model.inputs == "paper" and not cfg.model.history:
        print(
            "note: the paper's inputs [u v r x y psi] do not generalize well from the 10/10 to the 20/20 zigzag; "
            "compare with `pine simulation experiment=sim_recommended` (README, 'PINE model')"
        )
    print(f"\nrun dir: {out.resolve()}   MLflow run {run_id}   total {metrics['time/total_s']:.1f} s")
    print(f"look at the runs:  mlflow ui --backend-store-uri {uri}")
    return metrics
