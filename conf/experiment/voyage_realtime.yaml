# @package _global_
# Real-time PINE on a 1 Hz voyage log (README "Real-time PINE"): a window model over the last model.window_s
# seconds of a causal EKF run inside the model (the voyage force noise of ekf/voyage, the measured states only),
# and of the rudder rate and revolutions where the log has them, estimating the forces at t - model.lag_s
# (model.residual=true: as that filter's own estimate plus a correction; not yet measured on a voyage, so off
# here). The data config's offline parts stay for training only: L_d on the RTS-smoothed forces, L_p on eq. 1-3
# of the smoothed states (voyage.smooth). Chosen on the validation part of the training stretch. `pine voyage experiment=voyage_realtime`, `pine lag-study data=synthetic_voyage
# experiment=voyage_realtime`.
model:
  lag_s: 0.0
  window_s: 20.0
  window_step_s: 1.0
  window_inputs: [ekf]
  window_inputs_if_data: [delta_rate, n]  # the rudder rate and revolutions when the data carry them (the angle: no, docs/realtime.md)
  window_net: mlp
  hidden_layers: 0
  outputs: standard
  calibration_folds: 4                  # the variance head calibrated on cross-fitted residuals of the whole training run
