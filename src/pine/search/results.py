"""Study -> results table (one row per cell and epoch), the best cell, a Table-2-shaped printout, the best config.

A *cell* of the paper grid is (layers, neurons, activation, epochs). One trial trains (layers, neurons,
activation) once to the largest epoch and reports the validation value at each epoch of the grid, so a trial
gives ``len(report_epochs)`` rows. Concurrent workers may, in a race, start the same cell twice: the results keep
one trial per parameter set (the first COMPLETE one, else the first PRUNED one) and count the rest as duplicates.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import optuna
import pandas as pd
from optuna.trial import TrialState

from pine.search.space import Param

DUPLICATE_ATTR = "duplicate_of"
WALL_ATTR = "wall_time_s"  # user attr {epoch: seconds since the training started}


def _key(values: Mapping[str, Any], names: Sequence[str]) -> tuple:
    return tuple(values.get(n) for n in names)


def unique_trials(study: optuna.Study, params: Sequence[Param]) -> tuple[list[optuna.trial.FrozenTrial], int]:
    """One finished trial per parameter set (COMPLETE before PRUNED, lower number first); returns (trials,
    number of duplicates dropped). Trials pruned as duplicates by the driver are dropped too."""
    names = [p.name for p in params]
    rank = {TrialState.COMPLETE: 0, TrialState.PRUNED: 1}
    best: dict[tuple, optuna.trial.FrozenTrial] = {}
    dropped = 0
    for t in study.get_trials(deepcopy=False, states=(TrialState.COMPLETE, TrialState.PRUNED)):
        if t.user_attrs.get(DUPLICATE_ATTR) is not None:
            dropped += 1
            continue
        k = _key(t.params, names)
        if k in best:
            dropped += 1
            old = best[k]
            if (rank[t.state], t.number) < (rank[old.state], old.number):
                best[k] = t
        else:
            best[k] = t
    return sorted(best.values(), key=lambda t: t.number), dropped


def results_frame(study: optuna.Study, params: Sequence[Param], epoch_column: str = "epochs") -> pd.DataFrame:
    """Rows (trial, <param names>, epochs, value, wall_time_s, state), one per unique trial and reported epoch,
    sorted by the parameters in grid order and the epoch."""
    trials, _ = unique_trials(study, params)
    rows = []
    for t in trials:
        wall = {int(k): float(v) for k, v in (t.user_attrs.get(WALL_ATTR) or {}).items()}
        for epoch, value in sorted(t.intermediate_values.items()):
            rows.append(
                {
                    "trial": t.number,
                    **{p.name: t.params.get(p.name) for p in params},
                    epoch_column: int(epoch),
                    "value": float(value),
                    "wall_time_s": wall.get(int(epoch), math.nan),
                    "state": t.state.name,
                }
            )
    df = pd.DataFrame(
        rows, columns=["trial", *[p.name for p in params], epoch_column, "value", "wall_time_s", "state"]
    )
    if df.empty:
        return df
    order = []
    for p in params:
        if p.choices is not None:
            rank = {v: i for i, v in enumerate(p.choices)}
            order.append(df[p.name].map(lambda v, r=rank: r.get(v, len(r))))
        else:
            order.append(df[p.name])
    sort = pd.DataFrame({f"_o{i}": o for i, o in enumerate(order)})
    sort[epoch_column] = df[epoch_column]
    idx = sort.sort_values(list(sort.columns), kind="stable").index
    return df.loc[idx].reset_index(drop=True)


def best_row(df: pd.DataFrame, direction: str = "minimize") -> pd.Series:
    finite = df[df["value"].map(lambda v: math.isfinite(v))]
    if finite.empty:
        raise ValueError("no finite validation value in the search results")
    i = finite["value"].idxmin() if direction == "minimize" else finite["value"].idxmax()
    return finite.loc[i]


def table(
    df: pd.DataFrame,
    params: Sequence[Param],
    rows: Sequence[Mapping] | None,
    best: pd.Series,
    epoch_column: str = "epochs",
    top: int = 10,
) -> pd.DataFrame:
    """The paper's table shape: the configured rows (with the paper's value where given) plus the best cell;
    without configured rows, the ``top`` best cells."""
    names = [p.name for p in params] + [epoch_column]
    out = []
    if rows:
        for r in rows:
            mask = pd.Series(True, index=df.index)
            for n in names:
                if n in r:
                    mask &= df[n].astype(str) == str(r[n])
            hit = df[mask]
            out.append(
                {
                    **{n: r.get(n) for n in names},
                    "value": float(hit["value"].iloc[0]) if len(hit) else math.nan,
                    "paper": r.get("paper", math.nan),
                    "note": "",
                }
            )
    else:
        for _, r in df.sort_values("value").head(top).iterrows():
            out.append(
                {**{n: r[n] for n in names}, "value": float(r["value"]), "paper": math.nan, "note": ""}
            )
    out.append(
        {**{n: best[n] for n in names}, "value": float(best["value"]), "paper": math.nan, "note": "best"}
    )
    return pd.DataFrame(out)


def format_table(tab: pd.DataFrame, title: str, value_label: str) -> str:
    cols = [c for c in tab.columns if c not in ("value", "paper", "note")]
    head = "| " + " | ".join(cols + [value_label, "paper", ""]) + " |"
    lines = [title, "", head, "|" + "---|" * (len(cols) + 3)]
    for _, r in tab.iterrows():
        paper = (
            ""
            if not isinstance(r["paper"], (int, float)) or not math.isfinite(r["paper"])
            else f"{r['paper']:.3f}"
        )
        value = "n/a" if not math.isfinite(r["value"]) else f"{r['value']:.4f}"
        lines.append("| " + " | ".join(str(r[c]) for c in cols) + f" | {value} | {paper} | {r['note']} |")
    return "\n".join(lines)


def best_config_yaml(
    best: Mapping[str, Any],
    params: Sequence[Param],
    epochs_key: str | None,
    epoch_column: str = "epochs",
    header: str = "",
    base_overrides: Sequence[str] = (),
) -> str:
    """An experiment file (``# @package _global_``) that sets the best cell's config keys, on top of the
    experiment the trials were composed with (``experiment=<name>`` in ``base_overrides``, e.g. paper_sim)."""
    from omegaconf import OmegaConf

    base = [o.split("=", 1)[1] for o in base_overrides if o.lstrip("+").startswith("experiment=")]
    node = OmegaConf.create({"defaults": [base[-1], "_self_"]} if base else {})
    for p in params:
        v = best[p.name]
        OmegaConf.update(node, p.key, v.item() if hasattr(v, "item") else v, force_add=True)
    if epochs_key:
        OmegaConf.update(node, epochs_key, int(best[epoch_column]), force_add=True)
    lines = ["# @package _global_"] + [f"# {h}" for h in header.splitlines() if h] + [OmegaConf.to_yaml(node)]
    return "\n".join(lines)


def write_best_config(out: str | Path, text: str, name: str = "search_best") -> Path:
    """``<out>/experiment/<name>.yaml``: use with ``pine simulation-study --config-dir <out> +experiment=<name>``."""
    path = Path(out) / "experiment" / f"{name}.yaml"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(text)
    return path
