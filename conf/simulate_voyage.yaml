# pine simulate-voyage: a synthetic voyage log (lat, lon, SOG, COG, HDG, ROT at 1 Hz) with the true forces
# in a separate file; `pine voyage data=synthetic_voyage` then reports EKF and PINE against the truth.
defaults:
  - ship: kass
  - synthetic: korea
  - tracking: mlflow
  - hydra: default
  - _self_

output:
  log: voyage_log.parquet      # in the run dir (.parquet or .csv)
  truth: voyage_truth.parquet
export_dir: outputs/synthetic_voyage   # also copied here (relative to the project root; null = run dir only), where data=synthetic_voyage looks
figure: true
