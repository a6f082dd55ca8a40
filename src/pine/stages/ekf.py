"""pine ekf: EKF (+ RTS smoother) on a dataset -> labelled dataset, metrics.json, Fig. 4-like figure, MLflow."""

from __future__ import annotations

from pathlib import Path

from omegaconf import DictConfig

from pine import plots
from pine.data import write_dataset
from pine.ekf import model, run_ekf
from pine.ekf.tune import auto_tune
from pine.metrics import force_metrics
from pine.simulated import data_path, load_dataset, truth_of
from pine.stages.report import StageResult


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The stage on a composed config, writing into ``out``: the filtered dataset, then the result to report."""
    out = Path(out)
    table, meta, ship, label = load_dataset(cfg)
    # a ship the noise cannot be scaled to is one line before any run
    ekf = model.resolve(cfg.ekf, ship, meta.get("sensor_sigmas"))
    ekf_cfg, tune_metrics = auto_tune(table, ekf)  # ekf.tune.mode=auto: on this run
    res = run_ekf(table, ekf_cfg, source=data_path(cfg) or label)
    truth = truth_of(table)
    metrics = {**res.metrics, **tune_metrics, **_truth_metrics(truth, res)}
    meta = {**meta, "ekf": _ekf_meta(cfg, res, ekf_cfg, tune_metrics)}
    out.mkdir(parents=True, exist_ok=True)
    path = write_dataset(res.label(table), out / cfg.output, meta)
    shown = {k: round(v, 4) for k, v in metrics.items() if k.endswith("/r2") or k.endswith("nll")}
    return StageResult(
        "ekf",
        metrics,
        run_name=f"{ship.name}-{label}-{cfg.ekf.engine}",
        figures={"fig4_forces.png": _figure(table, truth, res, meta, ship, label)} if cfg.figure else {},
        dpi=120,
        artifacts=[(path, "data")],
        set_tags={"pine.ekf.R_source": res.info["R_source"]},
        notes=[f"wrote {path}; {shown}"],
    )


def _truth_metrics(truth, res) -> dict:
    """EKF (and RTS) forces against the true ones, when the dataset has them: the forward filter's ``ekf/*/r2``
    past its warm-up (``r2_all`` over every row); the smoother's over every row (it sees the whole record)."""
    if truth is None:
        return {}
    metrics = force_metrics(truth, res.forces, "ekf", res.valid)
    if res.smoothed_forces is not None:
        metrics.update(force_metrics(truth, res.smoothed_forces, "rts"))
    return metrics


def _ekf_meta(cfg: DictConfig, res, ekf_cfg, tune_metrics) -> dict:
    """What the labelled dataset's metadata says about the filter that made its labels."""
    return {
        "engine": res.info["engine"],
        "order": res.info["order"],
        "smoother": cfg.ekf.smoother,
        "R_source": res.info["R_source"],
        "R_sigma": res.r_sigma.tolist(),
        "Q_density": res.q_density.tolist(),  # SI
        "units": res.info["units"],
        "prime_scale": res.info["prime_scale"],
        "tuned_Q": dict(ekf_cfg["Q"]) if tune_metrics else None,
        # the model-based filter: where its model came from, the forces it gives, the residual's q_scale
        "ship_model": None
        if res.hull is None
        else {
            "source": res.hull.source,
            "forces": list(res.hull.forces_used),
            "q_scale": float(ekf_cfg["ship_model"]["q_scale"]),
        },
    }


def _figure(table, truth, res, meta, ship, label):
    """Fig. 4-like: the EKF (and RTS) forces over the truth."""
    estimates = {"EKF": res.forces}
    if res.smoothed_forces is not None:
        estimates["RTS"] = res.smoothed_forces
    title = f"{meta.get('ship_label', ship.name)} {label}: EKF" + (" + RTS" if "RTS" in estimates else "")
    return plots.forces_figure(table["t"].to_numpy(), truth, estimates, title)
