# Q tuned by pine ekf-tune (Optuna TPE, 300 trials) on the first 75 % of the KASS-proxy 10/10 zigzag, sensors=realistic,
# minimising the innovation negative log-likelihood only (no ground truth); the rest is ekf/default (the schema).
# The study ran in SI units (before ekf.units existed); these are its values converted to the prime system at the
# KASS-proxy's L, d and U0 (pine.ekf.model.PrimeScale, 4 significant digits). The schema's default Q is this
# result with the kinematic entries rounded (README "EKF"), so the two filters differ by < 0.01 in R^2.
# Use: pine ekf ekf=tuned_realistic   (or '- ekf: tuned_realistic' in a stage's defaults list)
defaults:
  - schema
  - _self_

Q:
  u: 8.756e-07
  v: 6.607e-06
  r: 5.088e-06
  x: 1.182e-06
  y: 0.0001507
  psi: 9.058e-07
  X: [4.302e-05, 2.796e-06, 0.002418]
  Y: [0.000314, 0.01697, 0.002688]
  N: [2.157e-05, 2.946e-06, 0.0336]
