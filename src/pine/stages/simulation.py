"""Paper sec. 3 as one stage: simulate (or read) the 10/10 and 20/20 runs, EKF on both, train PINE(L_p) and
PINE(L_p+L_d) on the 10/10 run (chronological 75/25), evaluate EKF and both PINEs on the 20/20 run.

``compare`` (set by the default experiment, sim_story) adds more studies to the same command: each a config
(:func:`compare_config`), run by :func:`study` in a worker process beside the command's own study, a nested MLflow
run, and a column or table of the printout, which also quotes the paper's own Table 3 (:data:`PAPER_TABLE3`).

The reusable halves live in the library: :func:`pine.simulated.prepare_simulation` (simulate or read,
EKF, smoothing, labels, split; also used by ``pine finetune`` and ``pine search``, which prepares once and
trains many times) and :func:`pine.model.train_model`; ``run(cfg, out)`` is the whole stage.
"""

from __future__ import annotations

import copy
import logging
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from omegaconf import DictConfig, open_dict

from pine import plots, tracking
from pine.config import compose, plain
from pine.data import forces_of, has_forces, write_dataset
from pine.machine import setup_threads
from pine.metrics import force_metrics
from pine.model import FitResult, PineModel, train_model
from pine.schema import EKF, FORCES, RTS, STD
from pine.simulated import SimulationData, prepare_simulation, truth_of
from pine.stages.report import StageResult, write

log = logging.getLogger("pine.simulation")

METHODS = {"ekf": "EKF", "pine_lp": "PINE(L_p)", "pine_lp_ld": "PINE(L_p+L_d)"}
PINES = ("pine_lp", "pine_lp_ld")
# columns of the printed tables and figures; ekf is the forward filter, rts the batch EKF + RTS smoother
COLUMNS = {"ekf": "forward EKF", "rts": "EKF+RTS", "pine_lp": "PINE(L_p)", "pine_lp_ld": "PINE(L_p+L_d)"}

# The paper's Table 3 (20/20 zigzag, KASS with its non-public coefficients, ideal simulated states), quoted for
# comparison: method -> force -> (R^2, NRMSE).
PAPER_TABLE3 = {
    "ekf": {"X": (0.820, 0.423), "Y": (0.978, 0.147), "N": (0.990, 0.100)},
    "pine_lp": {"X": (0.951, 0.220), "Y": (0.991, 0.095), "N": (0.994, 0.074)},
    "pine_lp_ld": {"X": (0.997, 0.053), "Y": (0.997, 0.050), "N": (0.996, 0.062)},
}


def with_lambda_d(cfg: DictConfig, lambda_d: float) -> DictConfig:
    """A copy of ``cfg`` with loss.lambda_d replaced (nothing else)."""
    out = copy.deepcopy(cfg)
    with open_dict(out):
        out.loss.lambda_d = float(lambda_d)
    return out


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


def log_model(model: PineModel, data: SimulationData, directory: Path, name: str = "model") -> None:
    """The saved model directory as artifacts, and the export module as an MLflow PyTorch model with a signature,
    named ``name`` (the method: the experiment's Models tab then tells PINE(L_p) from PINE(L_p+L_d))."""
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
            name=name,
            signature=signature,
            input_example=feats[:5],
            pip_requirements=[
                f"torch=={_t.__version__.split('+')[0]}",
                f"lightning=={lightning.__version__}",
            ],
        )
    except TypeError:  # older MLflow: artifact_path instead of name
        mlflow.pytorch.log_model(model.export_module(), artifact_path=name, signature=signature)


@dataclass
class StudyResult:
    """What one study returns to the command that prints the tables: its metrics (unprefixed), the test-run
    predictions per method (``ekf``, ``rts`` when smoothed, the PINEs), the test run's time and truth, labels."""

    name: str
    metrics: dict
    preds: dict[str, dict[str, np.ndarray]]
    t: np.ndarray
    truth: dict | None
    source: str
    sensors: str
    run_id: str | None = None
    histories: dict = field(default_factory=dict)  # label -> the training's loss history (Fig. 5)


def _start(run_name: str, parent_id: str | None, tags: dict):
    """A run nested under ``parent_id`` (the active run in this process, or one of another process)."""
    import mlflow

    return mlflow.start_run(
        run_name=run_name, parent_run_id=parent_id, nested=mlflow.active_run() is not None, tags=tags
    )


def study(
    cfg: DictConfig, out: Path, parent_id: str | None, name: str = "main", methods=PINES, figures=None
) -> StudyResult:
    """One study: prepare (simulate, EKF), train ``methods``, evaluate on the test run; products in ``out``.

    The command's own study (``name`` main) logs its ekf and training runs under ``parent_id`` (the stage run);
    a compare case opens a run ``name`` there and nests its own under it, with its headline metrics on it."""
    import mlflow

    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figures = cfg.figures if figures is None else figures
    case = None
    if name != "main":
        case = _start(name, parent_id, TAGS | {"pine.role": "case", "pine.case": name})
        tracking.log_config(cfg, limit=True)
        parent_id = case.info.run_id
    try:
        data, ekf_run = _ekf_run(cfg, out, parent_id, figures)
        metrics = dict(data.metrics)
        preds = _classical_predictions(data)
        truth = truth_of(data.test)
        fits: dict[str, FitResult] = {}
        for method in methods:
            fits[method], preds[method] = _fit(cfg, data, method, fits, preds, out, parent_id, ekf_run, truth)
            metrics.update(_fit_metrics(method, fits[method], truth, preds[method]))
        pred_path = write_dataset(
            _predictions_table(data, truth, preds),
            out / "predictions_test.parquet",
            {"kind": "predictions", "methods": list(preds), "test": data.meta["test"].get("source")},
        )
        histories = {METHODS[n]: fits[n].history for n in fits}
        if case is not None:  # the case's products on its own run
            loss = plots.loss_figure(histories, f"Fig. 5: training loss ({name})") if figures else None
            figs = {"fig5_loss.png": loss} if loss else {}
            products = StageResult("simulation", metrics, metrics_json=False, figures=figs)
            products.artifacts.append((pred_path, None))
            write(products, out)
        return StudyResult(
            name,
            metrics,
            preds,
            data.test["t"].to_numpy(float),
            truth,
            str(data.meta["test"].get("source", "")),
            str(cfg.sensors.name),
            parent_id if case is not None else None,
            histories,
        )
    finally:
        if case is not None:
            mlflow.end_run()


TAGS = {"pine.stage": "simulation"}  # on every run of the stage


def _ekf_run(cfg: DictConfig, out: Path, parent_id: str | None, figures: bool) -> tuple[SimulationData, str]:
    """(the prepared data, the id of its ekf run): simulate or read, filter and label, in the nested ekf run
    (its params, metrics, inputs and Fig. 4 there)."""
    import mlflow

    with _start("ekf", parent_id, TAGS | {"pine.role": "ekf"}) as run:
        mlflow.log_params(tracking.params_of(plain(cfg.ekf), "ekf."))
        data = prepare_simulation(cfg)
        _log_inputs(data)
        tab = data.train_full
        fig = None
        if figures and truth_of(tab) is not None:
            fig = plots.forces_figure(
                tab["t"].to_numpy(),
                truth_of(tab),
                {"EKF": forces_of(tab, EKF)},
                f"Fig. 4: EKF force estimates, training run ({data.meta['train'].get('source', '')})",
            )
        write(
            StageResult(
                "simulation",
                data.metrics,
                metrics_json=False,
                figures={"fig4_ekf_train.png": fig} if fig else {},
            ),
            out,
        )
        return data, run.info.run_id


def _classical_predictions(data: SimulationData) -> dict:
    """The EKF's (with its std) and the RTS smoother's forces on the test run."""
    preds = {"ekf": forces_of(data.test, EKF)}
    if has_forces(data.test, EKF + STD):  # the filter's covariance std (pine.ekf.EKFResult.label)
        preds["ekf"] |= {f + STD: v for f, v in forces_of(data.test, EKF + STD).items()}
    if has_forces(data.test, RTS):
        preds["rts"] = forces_of(data.test, RTS)
    return preds


def _fit(
    cfg: DictConfig, data, method: str, fits: dict, preds: dict, out: Path, parent_id, ekf_run: str, truth
) -> tuple[FitResult, dict]:
    """``method`` trained in its nested training run (its params, model and test metrics there), saved into
    ``out/models/<method>``, and its estimate on the test run (predicted once); PINE(L_p+L_d) with lambda_d=0
    is PINE(L_p), reused with its estimate (``fits``, ``preds``: the methods trained before)."""
    import mlflow

    run_cfg = with_lambda_d(cfg, 0.0) if method == "pine_lp" else cfg
    if method == "pine_lp_ld" and float(cfg.loss.lambda_d) == 0.0 and "pine_lp" in fits:
        log.info("loss.lambda_d=0: PINE(L_p+L_d) is PINE(L_p); reusing that model")
        if not (out / "models" / method).exists():
            fits["pine_lp"].model.save(out / "models" / method)
        return fits["pine_lp"], preds["pine_lp"]
    with _start(method, parent_id, TAGS | {"pine.role": "training", "pine.method": method}):
        mlflow.log_params(
            {
                k: v
                for g in ("model", "loss", "trainer", "physics")
                for k, v in tracking.params_of(plain(run_cfg[g]), f"{g}.").items()
            }
            | {"seed": tracking.canonical(cfg.seed), "pine.labels_run": ekf_run}
        )
        fit = train_model(run_cfg, data, method)
        model_dir = fit.model.save(out / "models" / method)
        if cfg.log_models:
            log_model(fit.model, data, model_dir, method)
        pred = fit.model.predict(data.test, "test run")
        if truth is not None:
            tracking.log_metrics(force_metrics(truth, pred, f"{method}/test"))
    return fit, pred


def _fit_metrics(method: str, fit: FitResult, truth, pred) -> dict:
    """A method's training time, validation metrics and, with a truth, its test-run force metrics."""
    metrics = {f"time/train_{method}_s": fit.wall_s}
    metrics.update({f"{method}/{k}": v for k, v in fit.metrics.items() if k.startswith("val/")})
    if truth is not None:
        metrics.update(force_metrics(truth, pred, f"{method}/test"))
    return metrics


def _predictions_table(data: SimulationData, truth, preds: dict) -> pd.DataFrame:
    """predictions_test.parquet: the truth and every method's estimate (with its std) on the test run."""
    pred_table = pd.DataFrame({"t": data.test["t"].to_numpy(float)})
    if truth is not None:
        for f in FORCES:
            pred_table[f] = truth[f]
    for method, p in preds.items():
        for f in FORCES:
            pred_table[f"{f}_{method}"] = p[f]
            if f + STD in p:  # the estimate's standard deviation beside it
                pred_table[f"{f}_{method}{STD}"] = p[f + STD]
    return pred_table


def _study_in_worker(cfg: DictConfig, out: Path, parent_id: str, name: str, methods) -> StudyResult:
    """A compare case in its own process: tracking set up as the stage's, one thread, then :func:`study`."""
    import mlflow

    setup_threads()
    mlflow.set_tracking_uri(tracking.resolve_tracking(cfg.tracking)[0])
    mlflow.set_experiment(experiment_id=mlflow.MlflowClient().get_run(parent_id).info.experiment_id)
    return study(cfg, out, parent_id, name, methods)


def compare_config(cfg: DictConfig, case) -> DictConfig:
    """The config of a compare case: ``cfg`` with every top-level node that the case's overrides change against
    the stage's default config replaced by the case's (so the command's own overrides of other nodes, such as
    ``trainer.epochs`` or ``tracking``, hold for every case); without a ``compare`` node of its own."""
    default = compose("simulation", [])
    variant = compose("simulation", list(case.overrides))
    out = copy.deepcopy(cfg)
    with open_dict(out):
        for key in variant:
            if plain_node(variant[key]) != plain_node(default[key]):
                out[key] = variant[key]
        out.compare = {}
    return out


def plain_node(node):
    from omegaconf import DictConfig as _D
    from omegaconf import ListConfig, OmegaConf

    return OmegaConf.to_container(node, resolve=True) if isinstance(node, (_D, ListConfig)) else node


def run(cfg: DictConfig, out: Path) -> StageResult:
    """The whole stage: the command's study and its compare cases inside the stage's run (their ekf, training
    and case runs nested under it), products in ``out`` (a compare case's in ``out/<case>/``); returns the
    result to report (metrics.json, tables.txt, Figs. 5-6 and the parity plots, the printed tables)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()
    cases = {name: (c, compare_config(cfg, c)) for name, c in (cfg.compare or {}).items()}
    with tracking.stage_run(
        cfg, "simulation", run_name=tracking.run_label(f"simulation-{cfg.ship.name}")
    ) as parent:
        parent_id = parent.info.run_id
        results = _studies(cfg, out, parent_id, cases)
        metrics = dict(results["main"].metrics)
        for n in cases:
            metrics.update({f"{n}/{k}": v for k, v in results[n].metrics.items()})
        tables = story_tables(cfg, cases, results)
        figures = _figures(tables, results) if cfg.figures else {}
        metrics["time/total_s"] = time.perf_counter() - t_start
        text = story_text(cfg, cases, results, tables, metrics)
    return StageResult(
        "simulation",
        metrics,
        run_id=parent_id,
        texts={"tables.txt": text + "\n"},
        figures=figures,
        artifacts=[(out / "predictions_test.parquet", None)],
        set_tags={"pine.run_dir": str(out.resolve())},
        # the headline first: the MLflow UI's default parallel-coordinates axis (see write_metrics_json)
        first=HEADLINE,
        finish=HEADLINE,
        lines=[
            "\n" + text,
            f"\nrun dir: {out.resolve()}   MLflow run {parent_id}   total {metrics['time/total_s']:.1f} s",
            f"look at the runs:  {tracking.ui_command(cfg.tracking)}",
        ],
    )


def _studies(cfg: DictConfig, out: Path, parent_id: str, cases: dict) -> dict[str, StudyResult]:
    """The command's study (``main``) and every compare case: in worker processes with ``workers`` > 0 (not in
    a job of a parallel launcher), else one after the other in this process."""
    import multiprocessing

    pool, futures = None, {}
    # a job of a parallel launcher (hydra/launcher=joblib: a loky worker) already runs beside the others, and
    # its start method ('loky') does not carry over to spawned children: its cases run in this process
    in_launcher = multiprocessing.get_start_method(allow_none=True) not in (
        None,
        "fork",
        "spawn",
        "forkserver",
    )
    if cases and cfg.workers > 0 and not in_launcher:
        from concurrent.futures import ProcessPoolExecutor

        pool = ProcessPoolExecutor(min(cfg.workers, len(cases)), multiprocessing.get_context("spawn"))
        futures = {
            n: pool.submit(_study_in_worker, c_cfg, out / n, parent_id, n, tuple(c.methods))
            for n, (c, c_cfg) in cases.items()
        }
    ok = False
    try:
        results = {"main": study(cfg, out, parent_id)}
        for n, (c, c_cfg) in cases.items():
            results[n] = (
                futures[n].result() if n in futures else study(c_cfg, out / n, parent_id, n, tuple(c.methods))
            )
        ok = True
    finally:
        if pool is not None:
            if not ok:  # the command failed: do not wait for the other cases to finish training
                for proc in list(getattr(pool, "_processes", {}).values()):
                    proc.terminate()
            pool.shutdown(wait=ok, cancel_futures=True)
    return results


def _figures(tables: dict, results: dict[str, StudyResult]) -> dict:
    """Fig. 5 (training loss) and, per table, Fig. 6 (test-run forces) and the parity plot, by file name."""
    main = results["main"]
    figs = {
        "fig5_loss.png": plots.loss_figure(
            main.histories, "Fig. 5: training loss", keys=("train/loss", "val/loss")
        )
    }
    for table, columns in tables.items():
        est = {label: results[case].preds[m] for label, (case, m) in columns.items()}
        first = results[next(iter(columns.values()))[0]]
        fname = "fig6_test.png" if table == "main" else f"fig6_{table}.png"
        figs[fname] = plots.forces_figure(
            first.t,
            first.truth,
            est,
            f"Fig. 6: force estimates, test run ({first.source}, sensors {first.sensors})",
        )
        if first.truth is not None:
            pname = "parity_test.png" if table == "main" else f"parity_{table}.png"
            figs[pname] = plots.parity_figure(first.truth, est, f"Parity, test run (sensors {first.sensors})")
    return figs


# the metrics a sweep's summary table and best job are ranked by (the first), on every job run
HEADLINE = tuple(f"pine_lp_ld/test/{f}/r2" for f in FORCES) + tuple(f"ekf/test/{f}/r2" for f in FORCES)


def story_tables(cfg, cases, results) -> dict[str, dict[str, tuple[str, str]]]:
    """table -> {column label: (study, method)}: the command's own table (main) with the methods of its study
    and of the cases joined to it, then each case that opens a table of its own."""
    tables: dict[str, dict[str, tuple[str, str]]] = {"main": {}}
    for n, (c, _) in cases.items():
        if c.table == n:
            tables[n] = {}
    for n in ["main", *cases]:
        table = "main" if n == "main" else cases[n][0].table
        label = "" if n == "main" else cases[n][0].label
        if table not in tables:
            table = "main"
        for m in results[n].preds:
            if label and m in ("ekf", "rts"):
                continue  # the same EKF as the table's own study: shown once
            tables[table][f"{label} {COLUMNS[m]}".strip()] = (n, m)
    return tables


def _cell(r2: float, nrmse: float, width: int) -> str:
    return f"{r2:.4f} / {nrmse:.3f}".rjust(width)


def story_text(cfg, cases, results, tables, metrics) -> str:
    """The printed story: one R^2 / NRMSE table per sensor case, the eq. 1-3 reference, the paper's Table 3."""
    lines = []
    for table, columns in tables.items():
        first = results[next(iter(columns.values()))[0]]
        if first.truth is None:
            lines.append("(no ground truth in the test run: no Table 3)")
            continue
        title = (
            f"sensors {first.sensors} (this command's configuration)"
            if table == "main"
            else cases[table][0].title or f"{table} (sensors {first.sensors})"
        )
        w = max(16, *(len(c) + 1 for c in columns))
        lines.append(f"Table 3, {title}: trained on the training run, tested on {first.source}; R^2 / NRMSE")
        lines.append("Force " + "".join(c.rjust(w) for c in columns))
        for f in FORCES:
            row = f"{f:<6}"
            for case, m in columns.values():
                mm = results[case].metrics
                row += _cell(mm[f"{m}/test/{f}/r2"], mm[f"{m}/test/{f}/nrmse"], w)
            lines.append(row)
        phys = first.metrics
        if "physics/test/X/r2" in phys:
            lines.append(
                "  eq. 1-3 by finite differences of the test run's own states (what L_p fits), R^2: "
                + "  ".join(f"{f} {phys[f'physics/test/{f}/r2']:.4f}" for f in FORCES)
            )
        best = first.metrics
        if all(f"pine_lp_ld/test/{f}/r2" in best for f in FORCES):
            above = [f for f in FORCES if best[f"pine_lp_ld/test/{f}/r2"] > best[f"ekf/test/{f}/r2"]]
            lines.append(
                f"  PINE(L_p+L_d) above the forward EKF on {', '.join(above) or 'no force'}"
                + ("" if len(above) == 3 else f" (not on {', '.join(f for f in FORCES if f not in above)})")
            )
        lines.append("")
    w = 16
    lines.append(
        "The paper's Table 3 as published (KASS with its own coefficients, ideal sensors); R^2 / NRMSE"
    )
    lines.append("Force " + "".join(METHODS[m].rjust(w) for m in PAPER_TABLE3))
    for f in FORCES:
        lines.append(f"{f:<6}" + "".join(_cell(*PAPER_TABLE3[m][f], w) for m in PAPER_TABLE3))
    if cfg.model.inputs == "paper" and not cfg.model.history:
        lines.append(
            "note: the paper's inputs [u v r x y psi] do not generalize well from the 10/10 to the 20/20 zigzag on "
            "the KASS-proxy; `pine simulation-study` (the default, sim_story) shows the configuration that does"
        )
    return "\n".join(lines)
