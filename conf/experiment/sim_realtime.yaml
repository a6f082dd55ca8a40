# @package _global_
# Real-time PINE on simulation data with realistic sensors (README "Real-time PINE"): a window model that estimates
# the forces at t - model.lag_s from the measurements up to t (lag 0 = causal; `model.lag_s=5` for the fixed-lag
# figure). Its inputs are the last model.window_s seconds of a causal EKF run inside the model (the force chain
# of tuned_realistic, on the measured states only) and of the rudder rate and revolutions (a simulation has them);
# the estimate is that filter's own plus a linear correction over the window (residual form). Training may use the
# future: L_d on the RTS-smoothed forces and L_p on eq. 1-3 of sim_realistic's smoothed states (both offline).
# Window length, spacing, network and loss weights chosen on the 10/10 validation split only.
defaults:
  - sim_realistic
  - _self_

model:
  lag_s: 0.0
  window_s: 2.0
  window_step_s: 0.5
  window_inputs: [ekf]
  window_inputs_if_data: [delta_rate, n]  # the rudder rate and revolutions when the data carry them (the angle: no, docs/realtime.md)
  window_net: mlp
  residual: true                        # the in-model filter's estimate + a correction that starts at zero, L2-penalized toward it
  hidden_layers: 0
  outputs: standard
  calibration_folds: 4                  # the variance head calibrated on cross-fitted residuals of the whole training run
