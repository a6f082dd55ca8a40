# Datasets of pine identify: none = simulate the maneuver (or identify.maneuvers) with the sensors; data.path = one
# contract dataset (.parquet/.csv); data.paths = several, each filtered on its own and identified together
# (pine.config.voyage.IdentifyData). A voyage log config instead (data=synthetic_vdr) identifies from its
# training range and predicts its test range.
defaults:
  - runs_schema
  - _self_
