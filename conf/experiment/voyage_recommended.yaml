# @package _global_
# PINE on a 1 Hz voyage log (no rudder, no rpm): the recipe that is the default of data=synthetic_voyage, for
# other logs (e.g. `pine voyage data=nbp1406_nmea experiment=voyage_recommended`). Measured on the 66 h synthetic
# voyage, test stretch R^2 vs truth X/Y/N (benchmarks/bench_voyage_representations.py, 3000 epochs):
#   PINE 0.956/0.986/0.903; forward EKF -0.40/0.50/-0.21; EKF+RTS 0.96/0.98/0.88;
#   the 3x32 tanh network on raw [u,v,r] (conf/model/voyage.yaml) -2.42/0.39/-0.99.
# Why: at 1 Hz the sensor noise of u, v, r is far larger than the slow voyage accelerations, so no causal window
# of raw states works (least squares on the truth with 20 backward rates: R^2 X 0.40, N 0.54). PINE therefore sees
# u, v, r smoothed (offline, zero phase: the estimate at t uses ~2 sigma of the future; the EKF still sees the
# measured states): the mean of a Gaussian of the measured states and the EKF's RTS-smoothed states (Gaussian
# alone: 0.939/0.981/0.903), and the linear body-frame model of sim_recommended, for which eq. 1-3 are linear.
# Streaming (pine export / estimate) does not smooth: a model trained this way needs the same smoothing upstream.
voyage:
  smooth: {sigma_s: {u: 40.0, v: 25.0, r: 15.0}, rts_weight: 0.5}
  labels: rts
ekf:
  smoother: rts
physics:
  derivative: central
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
