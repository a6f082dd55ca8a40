# pine lag-study: the lag-accuracy trade-off (README "Real-time PINE"). At each lag of lags_s a window model
# (real-time PINE, model.lag_s = the lag) is trained and scored on the test stretch against the forward EKF, the
# fixed-lag smoother of the same lag and the batch RTS smoother: R^2, NRMSE and the 95 % band coverage per force.
# Data as pine simulation-study (default: 10/10 trains, 20/20 tests, realistic sensors, experiment sim_realtime)
# or a voyage data config: `pine lag-study data=synthetic_voyage experiment=voyage_realtime`.
# Keys and defaults: pine.config.stages.LagStudyStage.
defaults:
  - lag_study_schema
  - ship: kass
  - simulator: mmg
  - maneuver@train_maneuver: zigzag_10_10
  - maneuver@test_maneuver: zigzag_20_20
  - sensors: ideal
  - voyage: default
  - ekf: default
  - physics: central
  - model: pine
  - loss: pine
  - trainer: default
  - data: simulated                       # last among the groups, so a voyage data config's keys apply
  - tracking: mlflow
  - hydra: default
  - _self_
  - experiment: sim_realtime
