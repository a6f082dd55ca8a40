"""EKF force estimation (paper sec. 2.3, config group ``ekf``): 15-state filter, RTS smoother, noise tuning.

``run_ekf(table, mass, cfg)`` -> :class:`EKFResult`; engines ``fast`` (numba, default) and ``filterpy``
(reference); ``pine.ekf.tune`` holds the innovation-likelihood objective of ``pine ekf-tune``.
"""

from pine.ekf.filter import EKFDivergedError, EKFResult, innovation_metrics, run_ekf
from pine.ekf.model import EKFConfigError, state_names

__all__ = ["run_ekf", "EKFResult", "EKFConfigError", "EKFDivergedError", "innovation_metrics", "state_names"]
