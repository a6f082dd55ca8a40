# @package _global_
# Any voyage log without a data config: `pine voyage data.path=FILE` (pine chooses this option when data.path is
# given without data=<option>; `python pipelines/voyage.py data=auto data.path=FILE` is the same). The format
# comes from the file (pine.voyage.detect), the sample time from the fixes (voyage.dt=auto), the train/test cut
# from voyage.train_fraction, the ship from the log's AIS static data (ship: null below; `ship=<option>` on the
# command line wins), R from the data (a log carries no sensor sigmas). What was decided: voyage_notes.txt.
defaults:
  - voyage_log_schema@data
  - /ekf/voyage@ekf        # the voyage force process noise
  - override /ship: null
  - _self_

data:
  name: auto
voyage:
  dt: auto
  min_segment: 60.0        # [s] a short log (a 10 min transit, a 6 min figure-8) still has a segment
  min_train_samples: 100
  heading_rate: {window: 5}  # the shortest Savitzky-Golay window of order 2, whatever the sample time
physics:
  window_s: ship           # savgol over one ship length of travel (L / U0), in samples at the log's dt
ekf:
  R: {source: data}
