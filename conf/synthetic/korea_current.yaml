# The korea voyage (conf/synthetic/korea.yaml) in a stronger, rotating tidal current with a biased speed log
# (issue 23): a tidal ellipse of 1.0 kn (0.51 m/s) along 20 deg and 0.6 kn across it, turning clockwise, plus a
# steady 0.4 kn to 60 deg (0.2-0.7 m/s in all); a speed log (STW, along the keel) reading 3 % high with 0.05 kn
# noise. The truth table carries the current (c_north, c_east).
defaults:
  - korea
  - _self_

name: korea_current
current: {amplitude_kn: 1.0, direction_deg: 20.0, minor_kn: 0.6, mean_kn: 0.4, mean_direction_deg: 60.0}
log: {enabled: true, scale_error: 0.03, noise_kn: 0.05}
