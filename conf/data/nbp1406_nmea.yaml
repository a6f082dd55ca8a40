# @package _global_
# NMEA 0183 (Seapath 330 with logger time stamps): R/V Nathaniel B. Palmer, 2014-08-01, 10.4 min at 1 Hz.
# No ROT sentence: r from the heading rate. Steady transit with yaw in waves: a short, low-excitation log.
defaults:
  - override /ship: nb_palmer
data:
  name: nbp1406_nmea
  reader: nmea
  path: ../shared/data/voyage/openrvdas_NBP1406_s330-2014-08-01.nmea
  max_age_s: 1.5         # HDT/VTG within 1.5 s of the RMC fix
  truth: null
voyage:
  dt: 1.0
  max_gap: 5.0
  min_segment: 60.0
  heading_rate: {method: savgol, window: 11, order: 2}
  train: {start: "2014-08-01T00:00:00Z", end: "2014-08-01T00:06:00Z"}
  test: {start: "2014-08-01T00:06:00Z", end: "2014-08-01T00:10:30Z"}
  min_train_samples: 200
ekf:
  Q:                      # force process noise 1/100 of the zigzag default: voyage forces change slowly
    X: [0.1, 0.1, 1.0]     # (measured on the synthetic voyage: forward-EKF R^2 X -10.6 -> -1.3, N -2.4 -> -0.6 on 20000 train samples)
    Y: [1.0, 1.0, 10.0]
    N: [10.0, 10.0, 100.0]
  R:                      # measurement sigmas [SI] (Seapath: SOG 0.1 kn resolution; r from the heading rate); R.source=data underestimates
    source: config        # the position noise of resampled (interpolated) fixes and made the EKF diverge on this log
    sigma: {u: 0.05, v: 0.05, r: 8.7e-4, x: 1.5, y: 1.5, psi: 3.5e-3}
physics:
  window: 11
trainer:
  epochs: 1500
