# @package _global_
# Recommended for simulation data with realistic sensors (README "PINE model", realistic sensors): the linear
# body-frame model of sim_recommended on smoothed states. The EKF (the default, prime-unit noise) sees the
# measured states and is the reported EKF baseline; PINE's inputs u, v, r and its
# eq. 1-3 targets are (1 - w) * a zero-phase Gaussian of the measured states + w * the EKF's RTS-smoothed states,
# on the training and the test run alike, and L_d fits the RTS-smoothed EKF forces. Zero phase = non-causal: in
# this mode PINE is an offline estimator (the estimate at t uses ~2 sigma, here <= 8 s, of the future and the RTS
# pass over the whole run). sigma_s and rts_weight chosen on the 10/10 validation split.
defaults:
  - sim_recommended
  - override /sensors: realistic
  - _self_

smooth:
  sigma_s: {u: 4.0, v: 4.0, r: 3.0}      # s (dt 0.1 s: 40 / 40 / 30 samples); u unused at rts_weight 1
  rts_weight: {u: 1.0, v: 0.5, r: 0.75}
labels: rts
ekf:
  smoother: rts
