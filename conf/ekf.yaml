# pine ekf: EKF (+ RTS smoother) force estimates and pseudo-labels X_ekf, Y_ekf, N_ekf on a dataset.
# With data.path=null the stage simulates ship/maneuver/sensors itself (pine.simulator.simulate_dataset).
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
                        # `pine ekf data=PATH` is passed on as data.path=PATH by the pine CLI (conf/data/ is a group)
output: dataset_ekf.parquet   # labelled dataset in the run dir (.parquet or .csv)
figure: true                  # Fig. 4-like X, Y, N against the truth, logged to MLflow
