# pine ekf-tune: Optuna over log-scaled diagonal Q (optionally R) of the EKF, minimising the innovation
# negative log-likelihood on the training part of the data (no ground truth used). Resumable.
defaults:
  - ship: kass
  - simulator: mmg
  - maneuver: zigzag_10_10
  - sensors: ideal
  - ekf: default
  - tracking: mlflow
  - hydra: default
  - _self_

data:
  path: null            # contract dataset (.parquet/.csv); null = simulate ship/maneuver/sensors above
                        # (a key, not data=PATH: conf/data/ is the voyage stage's config group)
train_fraction: 0.75    # tune on the first 75 % in time (pine.data.chronological_split), like the paper's training set
tune:
  n_trials: 150         # finished trials the study should hold (a rerun with the same study resumes to this)
  params: null          # null = every Q entry (+ every R sigma when tune_R); or a list like [Q.u, Q.X.2, R.psi]
  tune_R: false
  decades: 2.0          # search each value log-uniformly within 10^-decades .. 10^decades of its config value
  seed: 0
  study_name: null      # null = ekf-tune-<ship>-<data file stem, or maneuver-sensors when simulated>
  storage: null         # null = sqlite optuna.db next to the MLflow SQLite DB (mlruns/optuna.db by default)
output: tuned           # writes <run dir>/ekf/<output>.yaml: use with hydra.searchpath=[file://<run dir>] ekf=<output>
