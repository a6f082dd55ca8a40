# Log -> body-frame states (pine.voyage.frames.log_to_states) and the train/test choice of pine voyage.
crs: null                # projected CRS for x (North), y (East); null = UTM zone of the first fix (one zone for the voyage)
heading: grid            # grid: psi = HDG + meridian convergence, so dx/dt = u cos psi - v sin psi holds in the UTM grid | true_north: psi = HDG (paper)
dt: 1.0                  # [s] resample step inside a segment (paper: 1 s voyage data)
max_gap: 60.0            # [s] a longer gap between fixes ends a segment; never interpolated across
min_segment: 300.0       # [s] shorter segments are dropped (warned, counted)
min_speed_kn: 2.0        # [kn] below: COG undefined, samples flagged low_speed and kept out of training
rot: auto                # field | heading | auto (field unless it carries no information, then heading rate)
heading_rate:            # r from the heading: derivative of unwrapped psi on the resampled grid
  method: savgol         # central | savgol
  window: 11             # [samples]
  order: 2
train: {start: null, end: null}   # UTC time range of the training stretch (null, null: use train_fraction)
test: {start: null, end: null}    # UTC time range of the test stretch
train_fraction: 0.5      # without ranges: the first half of the voyage's duration trains, the rest tests
labels: ekf              # PINE pseudo-labels: ekf (forward filter, the paper) | rts (RTS-smoothed; needs ekf.smoother=rts)
val_fraction: 0.25       # last 25 % of the training stretch (chronological) validates (paper sec. 4)
min_train_samples: 600   # a training stretch shorter than this is an error (the model needs more)
min_test_samples: 20
