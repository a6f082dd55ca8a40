# @package _global_
# The synthetic 66 h voyage of `pine simulate-voyage` (conf/synthetic/korea.yaml), with a truth file.
# Missing files are simulated first (about 10 s) from the scenario data.synthetic, composed here from the
# synthetic group: override it like any key (data.synthetic.duration_h=6) or choose another scenario
# (synthetic@data.synthetic=<name>). Train/test ranges as the paper's KASS voyage (sec. 4).
# PINE gets the 1 Hz recipe of experiment/voyage_recommended (smoothed states, the linear body-frame model, RTS
# labels; README "PINE on 1 Hz logs"); the EKF the voyage noise (ekf/voyage) with this log's sensor sigmas.
defaults:
  - voyage_log_schema@data
  - /synthetic@data.synthetic: korea
  - /ekf/voyage@ekf        # the voyage force process noise
  - /experiment/voyage_recommended
  - _self_

data:
  name: synthetic_voyage
  path: outputs/synthetic_voyage/voyage_log.parquet      # relative to the project root
  truth: outputs/synthetic_voyage/voyage_truth.parquet   # time, X, Y, N (+ exact states)
  generate_if_missing: true                           # Parquet: columns and units by the reader's header map
voyage:
  train: {start: "2025-05-17T22:30:00Z", end: "2025-05-18T10:50:00Z"}
  test: {start: "2025-05-18T13:23:00Z", end: "2025-05-19T04:10:00Z"}
ekf:
  R:                      # measurement sigmas [SI]: the synthetic sensors (velocity 0.05 kn, ROT 0.5 deg/min, gyro 0.1 deg, GNSS 1 m)
    source: config
    sigma: {u: 0.026, v: 0.026, r: 1.5e-4, x: 1.0, y: 1.0, psi: 1.7e-3}
physics:
  window: 21              # savgol window at 1 Hz (used only with physics.derivative=savgol, e.g. voyage.smooth=null)
