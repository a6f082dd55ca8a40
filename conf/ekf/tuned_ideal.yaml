# Q tuned by pine ekf-tune (Optuna TPE, 300 trials) on the first 75 % of the KASS-proxy 10/10 zigzag, sensors=ideal,
# minimising the innovation negative log-likelihood only (no ground truth); the rest is ekf/default (the schema).
# The study ran in SI units (before ekf.units existed); these are its values converted to the prime system at the
# KASS-proxy's L, d and U0 (pine.ekf.model.PrimeScale, 4 significant digits): the same filter on the KASS-proxy,
# the same non-dimensional noise on any other ship. A rerun of `pine ekf-tune sensors=ideal tune.n_trials=300`
# starts from the prime default instead and finds its own values.
# Use: pine ekf ekf=tuned_ideal   (or '- ekf: tuned_ideal' in a stage's defaults list)
defaults:
  - schema
  - _self_

Q:
  u: 3.035e-06
  v: 7.137e-07
  r: 1.383e-05
  x: 1.175e-06
  y: 2.042e-06
  psi: 2.746e-06
  X: [7.675e-05, 6.572e-07, 0.01088]
  Y: [7.913e-07, 7.378e-05, 0.1735]
  N: [9.047e-06, 1.761e-05, 0.1787]
