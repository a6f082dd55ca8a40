# @package _global_
# The synthetic voyage of data=synthetic_voyage in a rotating tidal current with a speed log 3 % high
# (conf/synthetic/korea_current.yaml, issue 23): the log has STW, so voyage.current=auto estimates the current
# (pine.ekf.current) and PINE sees water-relative u, v. Its own files, so the plain synthetic voyage stays as it is.
defaults:
  - synthetic_voyage
  - override /synthetic@data.synthetic: korea_current
  - _self_

data:
  name: synthetic_current
  path: outputs/synthetic_current/voyage_log.parquet
  truth: outputs/synthetic_current/voyage_truth.parquet
