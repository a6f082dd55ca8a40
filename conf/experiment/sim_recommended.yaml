# @package _global_
# Recommended for simulation data with ideal sensors (measured on KASS-proxy, 10/10 train, 20/20 test; see
# README "PINE model"): non-dimensional motion [v/U, r L/U, U] plus a one-sample causal history window as
# body-frame accelerations [(du - v r) L/U^2, (dv + u r) L/U^2, dr L^2/U^2], linear activation, prime outputs.
# Eq. 1-3 are linear in these features, so the 20/20 run is not an extrapolation for the network (the tanh
# network on [u,v,r,x,y,psi] is: test R^2 X ~0.1). A small lambda_d keeps the EKF labels as a weak prior
# without pulling the fit toward their errors (lambda_d = 1 doubled the N error).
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
