"""Schema of the ``identify`` group (``conf/identify/``): MMG coefficient identification (:mod:`pine.identify`)."""

from __future__ import annotations

from dataclasses import dataclass, field


@dataclass
class NeuralIdentifyConfig:
    """The neural variant (:mod:`pine.identify.neural`): F = -M_A a + f(u, v, r, delta, n), f the baseline's MMG
    forces plus an MLP's correction (with a linear path) in the prime system, trained with the stage's loss
    weights on the same labels."""

    enabled: bool = False  # train it after the polynomial and predict the validation maneuvers with it too
    hidden_layers: int = 2
    width: int = 32
    activation: str = "tanh"  # tanh | relu | sigmoid
    epochs: int = 6000  # full-batch Adam steps (at most: see select)
    lr: float = 0.003
    weight_decay: float = 0.0  # Adam's L2 on the network's weights (not M_A): shrinks the correction toward 0
    # prediction: trained on the run but its last identify.val_fraction, the checkpoint (every select_every
    # epochs) whose open-loop prediction of that held-out part is best is kept, as the polynomial's
    # regularisation is chosen (identify.select=prediction) | last: the last epoch's
    select: str = "prediction"
    select_every: int = 500
    # weight of sum(log(M_A / M_A,prior)^2) in the loss: one maneuver does not separate M_A from f
    added_mass_prior: float = 1.0
    # prior: f = the MMG forces of identify.prior's coefficients (main particulars only, for prior=empirical)
    # plus the network's correction | none: the network alone
    baseline: str = "prior"
    seed: int = 0


@dataclass
class IdentifyConfig:
    """Least squares of the MMG coefficients on force labels, toward a prior (:func:`pine.identify.identify`)."""

    # force source: rts (RTS-smoothed EKF, states u_rts...) | ekf (forward filter, its states) | pine (columns
    # X_pine, Y_pine, N_pine of the dataset) | truth (X, Y, N and the exact states: the ceiling)
    labels: str = "rts"
    # training maneuvers (conf/maneuver/ names) simulated with the sensors and identified together, e.g.
    # [zigzag_10_10, zigzag_m10_m10, turning_35, turning_m35]; [] = the stage's maneuver (or data.path/paths)
    maneuvers: list[str] = field(default_factory=list)
    # empirical (published formulas of the main particulars only) | zero (linear parameters 0, the rest
    # empirical) | config (the ship config's own mmg block: for comparison only)
    prior: str = "empirical"
    # coefficient groups regressed: hull (R0, X_vv ... N_rrr), rudder (f_alpha, t_R, x_R through the three
    # rudder products), propeller (t_P), added_masses (m_x, m_y, J_z; not identifiable from force labels, which
    # are m x acceleration: they share one scale with the force polynomial)
    free: list[str] = field(default_factory=lambda: ["hull", "rudder"])
    # fitted: the rudder coefficients (group rudder) and its inflow regressed with the hull | semi_empirical: the
    # rudder model fixed from the main particulars (the prior), only the hull identified (Alexandersson et al.
    # 2024: a fitted rudder model splits the force between hull and rudder wrongly)
    rudder: str = "fitted"
    # coefficients that enter the rudder inflow / wake nonlinearly, searched by variable projection in their
    # physical bounds (pine.identify.regression.INFLOW_BOUNDS); [] holds them all at the prior
    # (the wake w_P0, C2 and the flow straightening gamma_R, l_R, epsilon: the empirical ones leave a force
    # residual that the linear terms cannot take up)
    inflow: list[str] = field(
        default_factory=lambda: [
            "w_P0",
            "C2_plus",
            "C2_minus",
            "gamma_R_minus",
            "gamma_R_plus",
            "l_R",
            "epsilon",
        ]
    )
    hold: list[str] = field(
        default_factory=list
    )  # coefficients held at the prior although their group is free
    # regularisation strengths tried; the one with the smallest validation error (select) on the last
    # val_fraction of the run (fitted on the rest) is used on the whole run
    lambdas: list[float] = field(default_factory=lambda: [1e-6, 1e-5, 1e-4, 1e-3, 1e-2, 1e-1])
    val_fraction: float = 0.25
    # the validation error: prediction (the model fitted on the rest simulated open loop over the held-out part
    # from its first state with the recorded rudder and revolutions: heading RMSE / std + yaw-rate RMSE / std;
    # a diverging prediction is unusable) | force (the weighted RMS force error of the held-out part)
    select: str = "prediction"
    stride: int = 5  # the inflow search sees every stride-th sample (the linear solve sees them all)
    bootstrap: int = 200  # refits over resampled maneuver segments (0: no intervals)
    min_segments: int = 6  # fewer rudder reversals than this: segments are blocks of block_s seconds
    block_s: float = 60.0
    seed: int = 0
    # a free parameter whose change by its prior's size moves the forces by less than this fraction of their RMS
    # is not excited by the run: an InputError names them
    min_excitation: float = 1.0e-6
    # a variance inflation above max_vif is an InputError naming the parameters too (None: reported as
    # fit/max_vif only). Collinear but excited parameters (VIF 1e3-1e18 on a zigzag: the rudder inflow and the
    # hull's linear terms act on the same v, r) are resolved by the prior, and their intervals say so
    max_vif: float | None = None
    trim_s: float = 10.0  # [s] dropped at both ends of the run (filter start-up, smoother end effects)
    neural: NeuralIdentifyConfig = field(default_factory=NeuralIdentifyConfig)


@dataclass
class PredictConfig:
    """Validation maneuvers simulated with the identified model (:mod:`pine.identify.predict`)."""

    # [s] the initial state is a quadratic fit over this first window of the measured states (0: first sample)
    initial_window_s: float = 10.0
    max_step: float = 0.2  # [s] RK4 sub-step
    # [s] a voyage's held-out test range is predicted in windows of this length, each from its own measured
    # initial state with the recorded rudder and revolutions (holdout.csv)
    holdout_window_s: float = 300.0
    figures: bool = True  # overlay of predicted and reference trajectories per maneuver
