# MMG identification toward the empirical prior, RTS labels; every value is the schema's
# (pine.config.identify.IdentifyConfig)
defaults:
  - schema
  - _self_
