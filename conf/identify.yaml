# pine identify: MMG coefficients from a labelled run (data.path, or the training maneuver simulated with the
# sensors), regressed toward the empirical prior with bootstrap intervals; then the validation maneuvers (20/20
# zigzag, 35 deg turning circle) simulated with the identified model and compared with the reference.
# Keys and defaults: pine.config.stages.IdentifyStage.
defaults:
  - identify_schema
  - ship: kass
  - simulator: mmg
  - maneuver: zigzag_10_10
  - maneuver@validation.zigzag_20_20: zigzag_20_20
  - maneuver@validation.turning_35: turning_35
  - sensors: ideal
  - ekf: default
  - identify: default
  - tracking: mlflow
  - hydra: default
  - _self_

ekf:
  smoother: rts
