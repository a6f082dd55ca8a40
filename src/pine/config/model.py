"""Schemas of the ``model``, ``loss``, ``trainer`` and ``physics`` groups (:mod:`pine.model`, :mod:`pine.physics`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any


@dataclass
class ModelConfig:
    """PINE network (paper sec. 2.4): fully connected; default the paper's simulation optimum 5 x 15 tanh."""

    hidden_layers: int = 5
    width: int = 15
    activation: str = "tanh"  # linear | tanh | relu | sigmoid
    skip: bool = False  # add a linear input->output path (F = MLP(x) + W x): extrapolates the linear part
    inputs: str = "paper"  # paper [u,v,r,x,y,psi] | no_positions [u,v,r] | nondim [v/U, r L/U, U]
    rudder: bool = False  # append the rudder angle delta [rad] (the dataset must carry it)
    history: int = 0  # past samples in the input window (backward rates of the velocity channels)
    history_stride: int = 1  # samples between window points
    # rates: du, dv, dr | body: du - v r, dv + u r, dr (body-frame accelerations)
    history_frame: str = "rates"
    # prime: forces / (0.5 rho L d U^2), N / (0.5 rho L^2 d U^2), then standardized | standard: SI standardized
    outputs: str = "prime"
    U_floor: float = 0.5  # [m/s] lower bound of U in the prime system (a ship at rest)
    # real-time PINE (pine.model.window): None = the pointwise model above; a number = a window model that
    # estimates the forces at t - lag_s [s] from the measurements up to t (0 = causal); needs outputs=standard
    lag_s: float | None = None
    window_s: float = (
        2.0  # [s] the past before t - lag_s that the window sees: it spans [t - lag_s - window_s, t]
    )
    window_step_s: float = 0.5  # [s] spacing of the window's samples (a multiple of the data's dt)
    # window channels: ekf (the force chain of a causal EKF run inside the model) and measured u, v, r, delta, n
    window_inputs: list[str] = field(default_factory=lambda: ["ekf"])
    # channels added to window_inputs when the training table has their columns (delta_rate, delta: the rudder
    # angle; n: the propeller revolutions), in this order: the real-time recipe takes what the data carries
    window_inputs_if_data: list[str] = field(default_factory=list)
    window_net: str = "mlp"  # mlp (hidden_layers=0: linear FIR) | conv (1-D convolution) | gru
    # residual form: the estimate = the in-model filter's forces at t - lag_s + the network (a correction that
    # starts at zero), so the worst case is the filter itself; needs ekf in window_inputs
    residual: bool = False
    # L2 penalty toward zero on the correction's weights (Adam's coupled weight decay, added to the optimizer's)
    residual_l2: float = 1e-3
    # uncertainty of each estimate (pine.model.uncertainty): variance (a variance head fitted on held-out
    # residuals and scaled to their 95 % band, plus the labels' own variance) | none
    uncertainty: str = "variance"
    # the head's calibration data: 0 or 1 = the validation split's residuals of the model; k >= 2 = residuals
    # cross-fitted over the whole training run in k contiguous folds (k more trainings: the real-time experiments)
    calibration_folds: int = 0


@dataclass
class LossConfig:
    """Eq. 13: L = lambda_d L_d + lambda_p L_p (paper: both 1.0). PINE(L_p) is lambda_d = 0."""

    lambda_d: float = 1.0
    lambda_p: float = 1.0


@dataclass
class OptimizerConfig:
    _target_: str = "torch.optim.Adam"
    _partial_: bool = True
    lr: float = 0.001  # constant: nothing depends on the total number of epochs


@dataclass
class TrainerConfig:
    """Full-batch Adam (paper sec. 2.4). One epoch = one step over the whole training split."""

    epochs: int = 3000
    val_every: int = 50  # validation (and search callbacks) every K epochs and at the last epoch
    history_every: int = 1  # record train/loss... every N epochs (MLflow per-epoch curves)
    # auto: the Lightning bar when stderr is a terminal (a person), off otherwise (tests, logs) | true | false
    progress_bar: Any = "auto"
    # auto: a plain MLP with Adam trains on the packed engine (pine.model.packed: manual backpropagation, one
    # Lightning step per validation interval); other networks and optimizers, or autograd: PineLightning
    engine: str = "auto"
    # packed engine: Python threads a pack's networks are spread over (each kernel stays single-threaded);
    # auto: the cores of this process shared among $PINE_WORKERS worker processes (pine.machine.pack_threads)
    pack_threads: Any = "auto"
    optimizer: OptimizerConfig = field(default_factory=OptimizerConfig)


@dataclass
class PhysicsConfig:
    """Physics targets X_k, Y_k, N_k (eq. 1-3, 15): derivatives of u, v, r at the dataset's dt."""

    derivative: str = "central"  # central | savgol
    window: int = 11  # savgol only: odd window [samples]
    order: int = 3  # savgol only: polynomial order
    # pine voyage, savgol only: the window as a time instead [s], or ship (one ship length of travel, L / U0):
    # converted to samples at the voyage's dt (pine.voyage.prepare.fit_windows). Typed Any for the word ship.
    window_s: Any = None
