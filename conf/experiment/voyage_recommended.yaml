# @package _global_
# PINE on a 1 Hz voyage log (no rudder, no rpm), README "PINE on 1 Hz logs": the default of data=synthetic_voyage,
# for other logs e.g. `pine voyage data=nbp1406_nmea experiment=voyage_recommended`. At 1 Hz the sensor noise of
# u, v, r is far larger than the slow voyage accelerations, so PINE sees u, v, r smoothed (offline, zero phase: the
# estimate at t uses ~2 sigma of the future; the EKF still sees the measured states): the mean of a Gaussian of
# the measured states and the EKF's RTS-smoothed states, with the linear body-frame model (model/linear_body.yaml),
# for which eq. 1-3 are linear; L_d on the RTS-smoothed forces, as a weak prior.
# Offline: `pine estimate` refuses a model trained this way (its inputs use the future); stream voyage_realtime.
defaults:
  - /model/linear_body@model
  - _self_

voyage:
  smooth: {sigma_s: {u: 40.0, v: 25.0, r: 15.0}, rts_weight: 0.5}
  labels: rts
ekf:
  smoother: rts           # the RTS-smoothed forces are reported too (test/ekf_rts) and are the labels
physics:
  derivative: central     # on the smoothed states
loss:
  lambda_d: 0.1
