# @package _global_
# NMEA 0183 (Seapath 330 with logger time stamps; the reader is detected): R/V Nathaniel B. Palmer, 2014-08-01,
# 10.4 min at 1 Hz.
# No ROT sentence: r from the heading rate; HDT/VTG within data.max_age_s = 1.5 s of the RMC fix. Steady transit with yaw in waves: a short, low-excitation log.
defaults:
  - voyage_log_schema@data
  - /ekf/voyage@ekf        # the voyage force process noise
  - override /ship: nb_palmer
  - _self_

data:
  name: nbp1406_nmea
  path: ../shared/data/voyage/openrvdas_NBP1406_s330-2014-08-01.nmea
voyage:
  max_gap: 5.0
  min_segment: 60.0
  train: {start: "2014-08-01T00:00:00Z", end: "2014-08-01T00:06:00Z"}
  test: {start: "2014-08-01T00:06:00Z", end: "2014-08-01T00:10:30Z"}
  min_train_samples: 200
ekf:
  R:                      # R.source=data underestimates the position noise of resampled (interpolated) fixes and
    source: config        # made the EKF diverge on this log; the schema's sigmas fit the Seapath (SOG 0.1 kn resolution,
                          # 1.5 m position, 0.2 deg heading; r from the heading rate)
physics:
  window: 11
trainer:
  epochs: 1500
