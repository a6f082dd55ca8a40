# @package _global_
# Recommended for simulation data with realistic sensors (conf/sensors/realistic.yaml): the linear body-frame
# model of sim_recommended on smoothed states. The EKF sees the measured states (and is the reported EKF
# baseline); PINE's inputs u, v, r and its eq. 1-3 targets are (1 - w) * a zero-phase Gaussian of the measured
# states + w * the EKF's RTS-smoothed states, on the training and the test run alike, and L_d fits the
# RTS-smoothed EKF forces. Zero phase = non-causal: in this mode PINE is an offline estimator (the estimate at t
# uses ~2 sigma of the future). Sigmas and weights chosen on the validation split (README "PINE model").
defaults:
  - override /sensors: realistic
smooth:
  sigma_s: {u: 2.0, v: 2.0, r: 2.0}
  rts_weight: 0.5
labels: rts
ekf:
  smoother: rts
model:
  inputs: nondim
  rudder: false
  history: 1
  history_stride: 1
  history_frame: body
  activation: linear
  skip: false
  outputs: prime
loss:
  lambda_d: 0.1
