# pine simulate: one maneuver with exact ground-truth forces -> a contract dataset
defaults:
  - ship: kass
  - simulator: mmg
  - maneuver: zigzag_10_10
  - sensors: ideal
  - tracking: mlflow
  - hydra: default
  - _self_

output: dataset.parquet   # file name in the run dir (.parquet or .csv)
figure: true              # Fig. 3-like time series, logged to MLflow
