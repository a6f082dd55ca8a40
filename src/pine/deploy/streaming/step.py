"""One model step of the stream: the window of grid states it reads, its window stream, its forces."""

from __future__ import annotations

import numpy as np

from pine.errors import ConfigError
from pine.model.window import WindowStream, is_window
from pine.schema import TIMED_STATE_COLUMNS


class _Column:
    __slots__ = ("a",)

    def __init__(self, a):
        self.a = a

    def to_numpy(self, dtype=None):
        return self.a if dtype is None else self.a.astype(dtype, copy=False)


class _Window:
    """The few grid states of the window as the read-only table ``model.features`` reads (columns,
    ``table[c].to_numpy()``): building a pandas DataFrame per step cost more than the model itself."""

    columns = list(TIMED_STATE_COLUMNS)
    _index = {c: i for i, c in enumerate(TIMED_STATE_COLUMNS)}

    def __init__(self, values: np.ndarray):
        self.values = values

    def __getitem__(self, column: str) -> _Column:
        return _Column(self.values[:, self._index[column]])

    def __len__(self) -> int:
        return len(self.values)


class ForceStep:
    """features (n, k) float32 -> forces (n, 3) float64 with torch (``PineModel.export_module``) or onnxruntime."""

    def __init__(self, model, backend: str = "torch", onnx_path: str | None = None):
        self.backend = backend
        if backend == "onnx":
            from pine.deploy.onnx_export import OnnxForces, export_onnx  # onnxruntime: only for backend=onnx

            if onnx_path is None:
                import tempfile

                onnx_path = export_onnx(model, tempfile.mkdtemp(prefix="pine-onnx-") + "/model.onnx")
            self._run = OnnxForces(onnx_path)
        elif backend == "torch":
            import torch

            module = model.export_module()

            def run(feats):
                with torch.no_grad():
                    return module(torch.from_numpy(np.ascontiguousarray(feats, dtype=np.float32))).numpy()

            self._run = run
        else:
            raise ConfigError(f"backend={backend!r}: choose torch or onnx")

    def __call__(self, feats: np.ndarray) -> np.ndarray:
        return np.asarray(self._run(feats), dtype=np.float64)


def window_stream(spec, dt: float | None):
    """A WindowStream for a window model's ``spec`` (None for a pointwise model); the grid step must be the
    sample time the model was trained at."""
    if not is_window(spec):
        return None
    if dt is None or abs(dt - spec.dt) > 1e-6 * spec.dt:
        raise ConfigError(
            f"dt={dt}: a window model estimates on the grid it was trained on, dt = {spec.dt:g} s (resample=true, dt=null)"
        )
    return WindowStream(spec)
