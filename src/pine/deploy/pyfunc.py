"""The MLflow pyfunc flavour of a PINE model (logged as *models from code*: no pickled Python object).

The registered model directory holds ``artifacts/pine_model/`` = ``model.json`` (feature spec, training
normalization, network shape, ship), ``weights.pt`` (a state dict, read with ``torch.load(weights_only=True)``),
``deploy.json`` (frame spec, sample time, provenance) and ``config.yaml`` (the training config), plus
``model.onnx``. The code that runs is this module of the installed ``pine`` package.

Input: a DataFrame in one of two schemas, told apart by their columns:

- ``states``: ``u, v`` [m/s], ``r`` [rad/s], ``x, y`` [m], ``psi`` [rad] (``t`` [s] when the model uses a history);
- ``voyage``: ``time`` (POSIX s, or ISO/datetime), ``lat, lon`` [deg], ``sog`` [kn], ``cog, hdg`` [deg],
  ``rot`` [deg/min] (NaN/absent: from the heading); the voyage frame transform is applied inside.

Inputs are validated first (:mod:`pine.deploy.validate`: sentinels, NaN/inf, time order, ranges; a refusal is
an HTTP 400 naming the row, the column and the rule); params ``{"on_invalid": "skip"}`` leaves invalid rows
out instead. Output: a DataFrame ``row`` (input row position), ``X, Y`` [N], ``N`` [N m], one row per
estimate: every valid row but the first history x stride rows (of each segment) of a history model.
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

from pine.schema import FORCES, LOG_COLUMNS, STATE_COLUMNS, TIME

ARTIFACT = "pine_model"
ROW = "row"  # output column: the 0-based position of the input row an estimate belongs to


def load_deployed(directory: str | Path):
    """(PineModel, deploy dict) from an exported ``pine_model`` directory."""
    from pine.model import PineModel

    directory = Path(directory)
    model = PineModel.load(directory)
    deploy_path = directory / "deploy.json"
    deploy = json.loads(deploy_path.read_text()) if deploy_path.exists() else {}
    return model, deploy


def model_forces(model, states: pd.DataFrame, checked) -> np.ndarray:
    """The model call: forces (n, 3) [N, N, N m] for the estimable rows of ``checked`` (history windows never
    reach across a left-out row: the features are computed per segment). ``states``: one row per kept row."""
    import torch

    estimable = checked.estimable()
    feats = []
    with np.errstate(over="ignore", invalid="ignore"):  # absurd values: a non-finite force, refused after
        for seg in np.unique(checked.segments):
            part = np.flatnonzero(checked.segments == seg)
            f = model.features(states.iloc[part].reset_index(drop=True), "request")
            feats.append(f[estimable[part]])
    with torch.no_grad():
        return model.export_module()(torch.from_numpy(np.concatenate(feats))).double().numpy()


def predict_frame(model, deploy: dict, df: pd.DataFrame, on_invalid: str = "refuse") -> pd.DataFrame:
    """Forces for a DataFrame of either schema (module docstring): validated first
    (:func:`pine.deploy.validate.check_request`, which raises :class:`~pine.deploy.validate.InvalidInput`),
    then the model call. Output ``row`` (the input row's 0-based position), ``X, Y`` [N], ``N`` [N m]: one
    row per estimate, finite; ``attrs["dropped"]``: the rows without an estimate per rule (they add up to the
    input rows with the estimates), ``attrs["repaired"]``: the repairs per rule."""
    from pine.deploy.frame import FrameSpec, states_from_log
    from pine.deploy.validate import InvalidInput, check_request

    checked = check_request(df, model, on_invalid)
    if checked.schema == "voyage":
        states = states_from_log(checked.table, FrameSpec.from_dict(deploy.get("frame")), "request")
    else:
        states = checked.table
    F = model_forces(model, states, checked)
    rows = checked.rows[checked.estimable()]
    finite = np.isfinite(F).all(axis=1)
    if not finite.all():
        i = int(np.flatnonzero(~finite)[0])
        if on_invalid == "refuse" or not finite.any():
            raise InvalidInput(
                "request",
                "the model gives a non-finite force for these inputs (values far outside its training range?)",
                row=int(rows[i]),
                rule="non_finite_estimate",
            )
        checked.dropped["non_finite_estimate"] += int((~finite).sum())
        F, rows = F[finite], rows[finite]
    out = pd.DataFrame({k: F[:, i] for i, k in enumerate(FORCES)})
    out.insert(0, ROW, rows.astype(np.int64))
    # the rows without an estimate, per rule, and the repairs made
    out.attrs.update(dropped=dict(checked.dropped), repaired=dict(checked.repaired))
    return out


class PinePyfunc(PythonModel):
    """``mlflow.pyfunc`` model: loads the state dict and JSON in ``load_context``, predicts either schema.

    A refused input becomes ``MlflowException(INVALID_PARAMETER_VALUE)``: HTTP 400 at ``mlflow models serve``
    with the row, column and rule in the top-level ``message``."""

    def load_context(self, context):
        import torch

        torch.set_num_threads(
            1
        )  # a small MLP: one thread is the fastest (and does not fight the server's workers)
        self.model, self.deploy = load_deployed(context.artifacts[ARTIFACT])

    def predict(self, context, model_input: pd.DataFrame, params: dict | None = None) -> pd.DataFrame:
        from pine.deploy.validate import InvalidInput

        on_invalid = (params or {}).get("on_invalid") or "refuse"
        try:
            return predict_frame(self.model, self.deploy, model_input, str(on_invalid))
        except InvalidInput as exc:
            from mlflow.exceptions import MlflowException
            from mlflow.protos.databricks_pb2 import INVALID_PARAMETER_VALUE

            raise MlflowException(str(exc), error_code=INVALID_PARAMETER_VALUE) from None


def signature_and_example(model, example_states: pd.DataFrame):
    """Signature with every column of both schemas optional and of any type (the validation, not MLflow's
    type conversion, judges values: an ISO ``time``, a null, a text gets its row-naming message), ``row`` and
    X/Y/N out, the ``on_invalid`` parameter; an input example (states)."""
    from mlflow.models.signature import ModelSignature
    from mlflow.types.schema import AnyType, ColSpec, ParamSchema, ParamSpec, Schema

    names = list(dict.fromkeys([*model.feature_columns, TIME, *STATE_COLUMNS, *LOG_COLUMNS]))
    inputs = Schema([ColSpec(AnyType(), n, required=False) for n in names])
    outputs = Schema([ColSpec("long", ROW), *(ColSpec("double", f) for f in FORCES)])
    params = ParamSchema([ParamSpec("on_invalid", "string", "refuse")])
    cols = [
        c
        for c in dict.fromkeys([*model.feature_columns, *STATE_COLUMNS, TIME])
        if c in example_states.columns
    ]
    example = example_states[cols].head(5).reset_index(drop=True).astype("float64")
    return ModelSignature(inputs=inputs, outputs=outputs, params=params), example
