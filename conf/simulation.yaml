# pine simulation: paper sec. 3. Simulate 10/10 and 20/20, EKF on both, train PINE(L_p) and
# PINE(L_p+L_d) on the 10/10 run (75/25 chronological), evaluate all three on the 20/20 run (Table 3).
defaults:
  - ship: kass
  - simulator: mmg
  - maneuver@train_maneuver: zigzag_10_10
  - maneuver@test_maneuver: zigzag_20_20
  - sensors: ideal
  - data: simulated
  - ekf: default
  - physics: central
  - model: pine
  - loss: pine
  - trainer: default
  - tracking: mlflow
  - hydra: default
  - _self_
  - experiment: null      # experiment=<file>: conf/experiment/*.yaml, key overrides only

seed: 0
figures: true            # Fig. 4, 5, 6 and parity plots as MLflow artifacts (and PNGs in the run dir)
log_models: true         # each trained model logged to MLflow with a signature
smooth: null             # null | {sigma_s: {u, v, r} [s] or one number, rts_weight: 0..1}: zero-phase smoothing of the
                         # PINE inputs u, v, r after the EKF (pine.ekf.smoothing.smooth_states); offline estimator then
labels: ekf              # ekf (forward filter, the paper) | rts (RTS-smoothed EKF forces as L_d labels; ekf.smoother=rts)
