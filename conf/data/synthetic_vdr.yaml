# @package _global_
# The synthetic voyage of data=synthetic_voyage with a voyage data recorder (conf/synthetic/korea_vdr.yaml): the
# log has rudder and rpm, so the voyage states carry delta [rad] and n [rps]. Its own files, so the plain
# synthetic voyage stays as it is.
defaults:
  - synthetic_voyage
  - override /synthetic@data.synthetic: korea_vdr
  - _self_

data:
  name: synthetic_vdr
  path: outputs/synthetic_vdr/voyage_log.parquet
  truth: outputs/synthetic_vdr/voyage_truth.parquet
