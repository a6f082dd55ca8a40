# pine identify: MMG coefficients from a labelled run (data.path, or the training maneuver simulated with the
# sensors; several: identify.maneuvers=[...] or data.paths=[...]), regressed toward the empirical prior with
# bootstrap intervals; then the validation maneuvers that are no training run (20/20 zigzag, the -10/-10, the
# 35 deg turning circles of both sides) simulated with the identified model and compared with the reference.
# identify.labels=pine trains PINE on the run first (physics, model, loss, trainer: the linear body-frame
# recipe of experiment=sim_recommended, on the RTS labels) and regresses on its force estimates.
# Keys and defaults: pine.config.stages.IdentifyStage.
defaults:
  - identify_schema
  - ship: kass
  - simulator: mmg
  - maneuver: zigzag_10_10
  - maneuver@validation.zigzag_20_20: zigzag_20_20
  - maneuver@validation.zigzag_m10_m10: zigzag_m10_m10
  - maneuver@validation.turning_35: turning_35
  - maneuver@validation.turning_m35: turning_m35
  - sensors: ideal
  - ekf: default
  - physics: central
  - model: linear_body
  - loss: pine
  - trainer: default
  - identify: default
  - voyage: default
  - data: runs                            # last among the groups, so a voyage data config's keys apply
  - tracking: mlflow
  - hydra: default
  - _self_

ekf:
  smoother: rts
loss:
  lambda_d: 0.1   # as experiment=sim_recommended: the RTS labels a weak prior, eq. 1-3 the fit
trainer:
  epochs: 1500    # as experiment=sim_story for the linear body-frame model
