"""The MLflow pyfunc flavour of a PINE model (logged as *models from code*: no pickled Python object).

The registered model directory holds ``artifacts/pine_model/`` = ``model.json`` (feature spec, training
normalization, network shape, ship), ``weights.pt`` (a state dict, read with ``torch.load(weights_only=True)``),
``deploy.json`` (frame spec, sample time, provenance) and ``config.yaml`` (the training config), plus
``model.onnx``. The code that runs is this module of the installed ``pine`` package.

Input: a DataFrame in one of two schemas, told apart by their columns:

- ``states``: ``u, v`` [m/s], ``r`` [rad/s], ``x, y`` [m], ``psi`` [rad] (``t`` [s] when the model uses a history);
- ``voyage``: ``time`` (POSIX s, or ISO/datetime), ``lat, lon`` [deg], ``sog`` [kn], ``cog, hdg`` [deg],
  ``rot`` [deg/min] (NaN/absent: from the heading); the voyage frame transform is applied inside.

Output: a DataFrame ``X, Y`` [N], ``N`` [N m], one row per input row, and ``X_std, Y_std, N_std`` (one standard
deviation of each estimate) for a model with an uncertainty head. A window model (real-time PINE, ``lag_s``)
takes a contiguous series at its sample time: row j is the estimate for t_j from the rows up to t_j + lag, so the
last rows, whose future is not in the request, are NaN.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pandas as pd

try:
    from mlflow.pyfunc import PythonModel
except ImportError:  # pragma: no cover - the package works without MLflow for the stream
    PythonModel = object

from pine.schema import FORCES, LOG_COLUMNS, LOG_REQUIRED, STATE_COLUMNS, STD, TIME

ARTIFACT = "pine_model"


def load_deployed(directory: str | Path):
    """(PineModel, deploy dict) from an exported ``pine_model`` directory."""
    from pine.model import PineModel

    directory = Path(directory)
    model = PineModel.load(directory)
    deploy_path = directory / "deploy.json"
    deploy = json.loads(deploy_path.read_text()) if deploy_path.exists() else {}
    return model, deploy


def schema_of(df: pd.DataFrame, model) -> str:
    """``states`` or ``voyage`` from the columns present (non-null)."""
    present = {c for c in df.columns if df[c].notna().any()}
    if set(model.feature_columns) <= present:
        return "states"
    if set(LOG_REQUIRED) <= present:
        return "voyage"
    raise ValueError(
        f"input columns {sorted(df.columns)}: give the states {model.feature_columns} or the voyage fields {list(LOG_COLUMNS)}"
    )


def predict_frame(model, deploy: dict, df: pd.DataFrame) -> pd.DataFrame:
    """Forces for a DataFrame of either schema (see the module docstring)."""
    from pine.deploy.frame import FrameSpec, states_from_log

    if not isinstance(df, pd.DataFrame):
        df = pd.DataFrame(df)
    if schema_of(df, model) == "voyage":
        states = states_from_log(
            df.reset_index(drop=True), FrameSpec.from_dict(deploy.get("frame")), "pyfunc input"
        )
    else:
        states = df.reset_index(drop=True)
    forces = model.predict(states, "pyfunc input")
    return pd.DataFrame({k: np.asarray(v, dtype=np.float64) for k, v in forces.items()})


class PinePyfunc(PythonModel):
    """``mlflow.pyfunc`` model: loads the state dict and JSON in ``load_context``, predicts either schema."""

    def load_context(self, context):
        import torch

        torch.set_num_threads(
            1
        )  # a small MLP: one thread is the fastest (and does not fight the server's workers)
        self.model, self.deploy = load_deployed(context.artifacts[ARTIFACT])

    def predict(self, context, model_input: pd.DataFrame, params: dict | None = None) -> pd.DataFrame:
        return predict_frame(self.model, self.deploy, model_input)


def signature_and_example(model, example_states: pd.DataFrame):
    """Signature with every column of both schemas optional (doubles), X/Y/N out; an input example (states)."""
    from mlflow.models.signature import ModelSignature
    from mlflow.types.schema import ColSpec, Schema

    names = list(dict.fromkeys([*model.feature_columns, TIME, *STATE_COLUMNS, *LOG_COLUMNS]))
    inputs = Schema([ColSpec("double", n, required=False) for n in names])
    with_std = getattr(model, "uncertainty", None) is not None
    outputs = Schema(
        [ColSpec("double", f) for f in (*FORCES, *((f + STD for f in FORCES) if with_std else ()))]
    )
    cols = [
        c
        for c in dict.fromkeys([*model.feature_columns, *STATE_COLUMNS, TIME])
        if c in example_states.columns
    ]
    example = example_states[cols].head(5).reset_index(drop=True).astype("float64")
    return ModelSignature(inputs=inputs, outputs=outputs), example
