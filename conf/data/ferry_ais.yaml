# @package _global_
# DMA AIS CSV: the passenger ferry ANE LAESOE, Laeso -> Frederikshavn, 2022-10-15 (../shared/data/voyage/README.md).
# The reader (dma_ais), the vessel (one MMSI in the file) and the 10 s sample time are detected from the file; its
# ROT column is constant 0.0, so voyage.rot=auto takes r from the heading.
# 1.78 h in all: the first half of the underway time trains, the second half tests; epochs shortened.
defaults:
  - voyage_log_schema@data
  - /ekf/voyage@ekf        # the voyage force process noise
  - override /ship: ane_laesoe
  - _self_

data:
  name: ferry_ais
  path: ../shared/data/voyage/dma_ais_ferry_ANE_LAESOE_2022-10-15.csv
voyage:
  dt: auto               # 10 s: the median AIS interval
  max_gap: 30.0          # AIS interval 2-22 s
  min_segment: 120.0
  heading_rate: {window: 5}
  train: {start: "2022-10-15T11:16:00Z", end: "2022-10-15T12:10:00Z"}
  test: {start: "2022-10-15T12:10:00Z", end: "2022-10-15T13:03:00Z"}
  min_train_samples: 100
ekf:
  R:                      # measurement sigmas [SI] (AIS: SOG 0.1 kn, integer heading (0.29 deg rms), GNSS ~3 m); R.source=data underestimates
    source: config        # the position noise of resampled (interpolated) fixes and made the EKF diverge on this log
    sigma: {x: 3.0, y: 3.0, psi: 5.0e-3}   # u, v, r: the schema's 0.05 m/s, 0.05 m/s, 8.7e-4 rad/s
physics:
  window: 5              # savgol over 50 s at 10 s
trainer:
  epochs: 1500
