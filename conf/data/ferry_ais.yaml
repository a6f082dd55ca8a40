# @package _global_
# DMA AIS CSV: the passenger ferry ANE LAESOE, Laeso -> Frederikshavn, 2022-10-15 (../shared/data/voyage/README.md).
# 10 s AIS: resampled at 10 s; its ROT column is constant 0.0, so voyage.rot=auto takes r from the heading.
# 1.78 h in all: the first half of the underway time trains, the second half tests; epochs shortened.
defaults:
  - override /ship: ane_laesoe
data:
  name: ferry_ais
  reader: dma_ais
  path: ../shared/data/voyage/dma_ais_ferry_ANE_LAESOE_2022-10-15.csv
  mmsi: 219000734
  truth: null
voyage:
  dt: 10.0
  max_gap: 30.0          # AIS interval 2-22 s
  min_segment: 120.0
  min_speed_kn: 2.0
  heading_rate: {method: savgol, window: 5, order: 2}
  train: {start: "2022-10-15T11:16:00Z", end: "2022-10-15T12:10:00Z"}
  test: {start: "2022-10-15T12:10:00Z", end: "2022-10-15T13:03:00Z"}
  min_train_samples: 100
ekf:
  Q:                      # force process noise 1/100 of the zigzag default: voyage forces change slowly
    X: [0.1, 0.1, 1.0]     # (measured on the synthetic voyage: forward-EKF R^2 X -10.6 -> -1.3, N -2.4 -> -0.6 on 20000 train samples)
    Y: [1.0, 1.0, 10.0]
    N: [10.0, 10.0, 100.0]
  R:                      # measurement sigmas [SI] (AIS: SOG 0.1 kn, integer heading (0.29 deg rms), GNSS ~3 m); R.source=data underestimates
    source: config        # the position noise of resampled (interpolated) fixes and made the EKF diverge on this log
    sigma: {u: 0.05, v: 0.05, r: 8.7e-4, x: 3.0, y: 3.0, psi: 5.0e-3}
physics:
  window: 5              # savgol over 50 s at 10 s
trainer:
  epochs: 1500
