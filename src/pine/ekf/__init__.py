"""EKF force estimation (paper sec. 2.3, config group ``ekf``): 15-state filter, RTS smoother, noise tuning.

``resolve(cfg, ship, sensor_sigmas)`` -> :class:`EKFSettings` (the config read once for a ship and its sensors);
``run_ekf(table, settings)`` (or ``run_ekf(table, ship, cfg)``) -> :class:`EKFResult`; engines ``fast`` (numba,
default) and ``filterpy`` (reference); ``pine.ekf.tune`` holds the innovation-likelihood objective of
``pine ekf-tune``.
"""

from pine.ekf.filter import EKFDivergedError, EKFResult, innovation_metrics, run_ekf
from pine.ekf.model import EKFConfigError, EKFSettings, resolve, state_names

__all__ = [
    "run_ekf",
    "resolve",
    "EKFSettings",
    "EKFResult",
    "EKFConfigError",
    "EKFDivergedError",
    "innovation_metrics",
    "state_names",
]
