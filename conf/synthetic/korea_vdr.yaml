# The korea voyage (conf/synthetic/korea.yaml) with a voyage data recorder: the log carries the rudder angle
# [deg] and the revolutions [rpm] the bridge records (issue 22: identification from a voyage; issue 21: the
# real-time recipe takes the rudder rate and revolutions when the log has them).
defaults:
  - korea
  - _self_

name: korea_vdr
recorder: {enabled: true}
