"""PINE: the physics-informed neural estimator (paper sec. 2.4-2.5; config groups model, loss, trainer, physics).

``fit_pine(train, val, ship, model_cfg, loss_cfg, trainer_cfg, physics_cfg)`` -> ``FitResult``;
``PineModel.predict(table)`` -> SI forces; ``PineModel.save/load``; ``export_module()`` for ONNX.
"""

from pine.model.features import INPUTS, OUTPUTS, FeatureError, FeatureSpec, Normalization
from pine.model.loss import data_loss, physics_loss, total_loss
from pine.model.network import ForceExport, build_network
from pine.model.pine_model import PineModel

# The training (pine.model.fit) loads on first use: it imports Lightning, which brings torch._dynamo, torchmetrics
# and scipy.signal (about 2 s of imports), and a process that only estimates with a saved model (pine estimate,
# the served model, pine export) never trains.
_TRAINING = ("FitResult", "fit_pine", "train_model")


def __getattr__(name: str):
    if name in _TRAINING:
        from pine.model import fit

        return getattr(fit, name)
    raise AttributeError(f"module 'pine.model' has no attribute {name!r}")


__all__ = [
    "fit_pine",
    "train_model",
    "FitResult",
    "PineModel",
    "FeatureSpec",
    "Normalization",
    "FeatureError",
    "INPUTS",
    "OUTPUTS",
    "data_loss",
    "physics_loss",
    "total_loss",
    "build_network",
    "ForceExport",
]
