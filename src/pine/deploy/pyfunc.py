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
estimate: every valid row but the first history x stride rows (of each segment) of a history model; and
``X_std, Y_std, N_std`` (one standard deviation of each estimate) for a model with an uncertainty head, then
``valid`` (bool): false on the rows whose estimate reads the warm-up of a window model's in-model EKF
(:mod:`pine.ekf.warmup`; flagged, never left out; true for every row of a model without a filter). A window
model (real-time PINE, ``lag_s``) estimates row j from the rows up to t_j + lag: the last rows of a request (or
of a segment), whose future is not in it, have no estimate yet (counted as ``lag`` in ``attrs["dropped"]``).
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

from pine.deploy.frame import FrameSpec, states_from_log
from pine.deploy.validate import InvalidInput, check_request
from pine.machine import setup_threads
from pine.model import PineModel
from pine.schema import FORCES, LOG_COLUMNS, STATE_COLUMNS, STD, TIME, VALID

ARTIFACT = "pine_model"
ROW = "row"  # output column: the 0-based position of the input row an estimate belongs to


def load_deployed(directory: str | Path):
    """(PineModel, deploy dict) from an exported ``pine_model`` directory."""
    directory = Path(directory)
    model = PineModel.load(directory)
    deploy_path = directory / "deploy.json"
    deploy = json.loads(deploy_path.read_text()) if deploy_path.exists() else {}
    return model, deploy


def model_forces(model, states: pd.DataFrame, checked) -> tuple:
    """The model call for the estimable rows of ``checked`` (history windows never reach across a left-out row:
    the features are computed per segment). ``states``: one row per kept row. Returns the forces (n, 3)
    [N, N, N m], their standard deviations (n, 3) or None (no uncertainty head), the mask (n,) of the rows
    a window model cannot estimate yet (their lag reaches past the segment's end; forces NaN there), and
    ``valid`` (n,) bool: false where a window model's in-model filter still warms up (``PineModel.features_and_valid``)."""
    import torch

    estimable = checked.estimable()
    feats, valid = [], []
    with np.errstate(over="ignore", invalid="ignore"):  # absurd values: a non-finite force, refused after
        for seg in np.unique(checked.segments):
            part = np.flatnonzero(checked.segments == seg)
            seg_states = states.iloc[part].reset_index(drop=True)
            f, ok = model.features_and_valid(seg_states, "request")
            feats.append(f[estimable[part]])
            valid.append(ok[estimable[part]])
    feats, valid = np.concatenate(feats), np.concatenate(valid)
    pending = (
        np.isnan(feats).any(axis=1)
        if getattr(model, "lag_s", None) is not None
        else np.zeros(len(feats), bool)
    )
    F = np.full((len(feats), 3), np.nan)
    with torch.no_grad():
        F[~pending] = model.export_module()(torch.from_numpy(feats[~pending])).double().numpy()
    std = getattr(model, "std", None)
    S = std(feats) if std is not None else None
    return F, S, pending, valid


def predict_frame(model, deploy: dict, df: pd.DataFrame, on_invalid: str = "refuse") -> pd.DataFrame:
    """Forces for a DataFrame of either schema (module docstring): validated first
    (:func:`pine.deploy.validate.check_request`, which raises :class:`~pine.deploy.validate.InvalidInput`),
    then the model call. Output ``row`` (the input row's 0-based position), ``X, Y`` [N], ``N`` [N m]: one
    row per estimate, finite; ``attrs["dropped"]``: the rows without an estimate per rule (they add up to the
    input rows with the estimates), ``attrs["repaired"]``: the repairs per rule."""
    checked = check_request(df, model, on_invalid)
    if checked.schema == "voyage":
        states = states_from_log(checked.table, FrameSpec.from_dict(deploy.get("frame")), "request")
    else:
        states = checked.table
    F, S, pending, valid = model_forces(model, states, checked)
    rows = checked.rows[checked.estimable()]
    if pending.any():  # a window model's last rows: their future is not in the request
        checked.dropped["lag"] += int(pending.sum())
        F, rows, valid = F[~pending], rows[~pending], valid[~pending]
        S = S[~pending] if S is not None else None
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
        F, rows, valid = F[finite], rows[finite], valid[finite]
        S = S[finite] if S is not None else None
    out = pd.DataFrame({k: F[:, i] for i, k in enumerate(FORCES)})
    if S is not None:  # each estimate's standard deviation beside it
        for i, k in enumerate(FORCES):
            out[k + STD] = S[:, i]
    out[VALID] = valid.astype(bool)  # false: the in-model filter's warm-up (an estimate, not yet to trust)
    out.insert(0, ROW, rows.astype(np.int64))
    # the rows without an estimate, per rule, and the repairs made
    out.attrs.update(dropped=dict(checked.dropped), repaired=dict(checked.repaired))
    return out


class PinePyfunc(PythonModel):
    """``mlflow.pyfunc`` model: loads the state dict and JSON in ``load_context``, predicts either schema.

    A refused input becomes ``MlflowException(INVALID_PARAMETER_VALUE)``: HTTP 400 at ``mlflow models serve``
    with the row, column and rule in the top-level ``message``."""

    def load_context(self, context):
        setup_threads()  # a small MLP: one thread is the fastest (and does not fight the server's workers)
        self.model, self.deploy = load_deployed(context.artifacts[ARTIFACT])

    def predict(self, context, model_input: pd.DataFrame, params: dict | None = None) -> pd.DataFrame:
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
    with_std = getattr(model, "uncertainty", None) is not None
    outputs = Schema(
        [
            ColSpec("long", ROW),
            *(ColSpec("double", f) for f in (*FORCES, *((f + STD for f in FORCES) if with_std else ()))),
            ColSpec("boolean", VALID),
        ]
    )
    params = ParamSchema([ParamSpec("on_invalid", "string", "refuse")])
    cols = [
        c
        for c in dict.fromkeys([*model.feature_columns, *STATE_COLUMNS, TIME])
        if c in example_states.columns
    ]
    example = example_states[cols].head(5).reset_index(drop=True).astype("float64")
    return ModelSignature(inputs=inputs, outputs=outputs, params=params), example
