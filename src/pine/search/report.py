"""The results of a ``pine search`` study: the table (one row per cell and epoch, ``search_results.csv``), the
Table-2/4-shaped printout, Optuna's figures, the best cell as an experiment file that only overrides keys
(``experiment/search_best.yaml``, checked by composing it), ``metrics.json``, all logged to the study's parent run.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
from omegaconf import DictConfig, OmegaConf
from optuna.trial import TrialState

from pine.search import results as R
from pine.search.objective import compose_trial
from pine.search.space import Param
from pine.tracking.results import log_figure, write_metrics_json

log = logging.getLogger("pine")


def summarize(
    cfg: DictConfig,
    study: optuna.Study,
    params: Sequence[Param],
    out: Path,
    parent: str,
    extra: Mapping[str, Any] | None = None,
    conf_dir: str | Path | None = None,
) -> dict:
    """Results table, Table-2 printout, best config, metrics.json and plots, logged to the parent run.
    ``conf_dir``: the config dir the best config is checked against outside a running Hydra app."""
    import mlflow

    scfg = cfg.search
    epoch_col = "epochs"
    df = R.results_frame(study, params, epoch_col)
    csv = out / "search_results.csv"
    df.to_csv(csv, index=False)
    trials, dropped = R.unique_trials(study, params)
    n_fail = len(study.get_trials(deepcopy=False, states=(TrialState.FAIL,)))
    metrics: dict[str, Any] = {
        "search/rows": int(len(df)),
        "search/trainings": len(trials),
        "search/duplicates": dropped,
        "search/failed_trials": n_fail,
        "search/pruned": sum(t.state == TrialState.PRUNED for t in trials),
        "search/epochs_trained": int(sum(max(t.intermediate_values, default=0) for t in trials)),
        **(extra or {}),
    }
    if df.empty:
        log.error("no results in study %r", study.study_name)
        write_metrics_json(metrics, out, log_to_mlflow=False)
        return metrics
    best = R.best_row(df, str(scfg.direction))
    metrics.update(
        {
            "search/best_value": float(best["value"]),
            "search/best_trial": int(best["trial"]),
            f"search/best/{epoch_col}": int(best[epoch_col]),
            **{
                f"search/best/{p.name}": (
                    best[p.name].item() if hasattr(best[p.name], "item") else best[p.name]
                )
                for p in params
            },
        }
    )
    label = str(scfg.value_label or scfg.objective)
    tab = R.table(df, params, list(scfg.table_rows), best, epoch_col)
    text = R.format_table(
        tab,
        f"{scfg.title or scfg.name} (study {study.study_name}, {len(trials)} trainings, {len(df)} cells)",
        label,
    )
    print(text, flush=True)
    (out / "search_table.md").write_text(text + "\n")
    header = f"best cell of Optuna study {study.study_name}: {label} = {float(best['value']):.6g} (trial {int(best['trial'])})\n"
    base = list(scfg.base_overrides)
    best_yaml = R.best_config_yaml(best, params, scfg.epochs_key, epoch_col, header, base)
    best_cfg = R.write_best_config(out, best_yaml)
    override = experiment_override(
        str(scfg.base_config), out, best, params, scfg.epochs_key, epoch_col, conf_dir
    )
    usage = f"pine {scfg.stage_name or scfg.base_config} --config-dir {out.resolve()} {override}"
    best_cfg = R.write_best_config(
        out, R.best_config_yaml(best, params, scfg.epochs_key, epoch_col, header + f"use: {usage}", base)
    )
    print(f"best configuration: {best_cfg}\n  {usage}", flush=True)
    metrics["search/best_config"] = str(best_cfg)
    with mlflow.start_run(run_id=parent):
        write_metrics_json(metrics, out)
        mlflow.log_artifact(str(csv))
        mlflow.log_artifact(str(out / "search_table.md"))
        mlflow.log_artifact(str(best_cfg), "experiment")
        for name, fig in search_figures(study, params) if scfg.plots else []:
            fig.savefig(out / name, dpi=110, bbox_inches="tight")
            log_figure(fig, name)
    log.info(
        "best: %s = %.4g  (%s); wrote %s, %s",
        label,
        float(best["value"]),
        ", ".join(f"{p.name}={best[p.name]}" for p in params) + f", {epoch_col}={int(best[epoch_col])}",
        csv,
        best_cfg,
    )
    return metrics


def experiment_override(
    config_name: str,
    out: Path,
    best,
    params: Sequence[Param],
    epochs_key: str | None,
    epoch_col: str,
    conf_dir: str | Path | None = None,
) -> str:
    """``experiment=search_best`` (or ``+experiment=...`` when the stage has no experiment default), checked by
    composing the stage config with the run dir on the search path: the keys must come out as the best cell."""
    searchpath = f"hydra.searchpath=[file://{Path(out).resolve()}]"
    errors = []
    for override in ("experiment=search_best", "+experiment=search_best"):
        try:
            composed = compose_trial(config_name, [searchpath, override], conf_dir)
        except Exception as exc:  # the other spelling
            errors.append(f"{override}: {type(exc).__name__}: {exc}")
            continue
        expect = {p.key: best[p.name] for p in params}
        if epochs_key:
            expect[epochs_key] = best[epoch_col]
        got = {k: OmegaConf.select(composed, k) for k in expect}
        if any(str(got[k]) != str(v) for k, v in expect.items()):
            raise ValueError(
                f"the best config {out}/experiment/search_best.yaml composes to {got}, expected {expect}"
            )
        return override
    raise ValueError(
        f"{config_name} does not compose with {out}/experiment/search_best.yaml: " + "; ".join(errors)
    )


def search_figures(study: optuna.Study, params: Sequence[Param]) -> list[tuple[str, Any]]:
    """Optuna's matplotlib plots: contour of the first two parameters, parameter importances, history."""
    import warnings

    import matplotlib

    matplotlib.use("Agg")
    from optuna.visualization import matplotlib as ovm

    figs = []
    complete = study.get_trials(deepcopy=False, states=(TrialState.COMPLETE,))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        makers = [("optuna_history.png", lambda: ovm.plot_optimization_history(study))]
        varied = [p.name for p in params if len({t.params.get(p.name) for t in complete}) >= 2]
        if len(varied) >= 2:
            makers.append(("optuna_contour.png", lambda: ovm.plot_contour(study, params=varied[:2])))
        if len(complete) >= 2 and len(params) >= 2:
            makers.append(("optuna_importance.png", lambda: ovm.plot_param_importances(study)))
        for name, make in makers:
            try:
                ax = make()
                fig = (ax.flat[0] if hasattr(ax, "flat") else ax).figure
                figs.append((name, fig))
            except Exception as exc:  # a plot must not lose the search results
                log.warning("optuna plot %s skipped: %s: %s", name, type(exc).__name__, exc)
    return figs
