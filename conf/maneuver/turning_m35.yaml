# Turning circle, rudder 35 deg to port (1200 s: the schema's)
defaults:
  - turning_schema
  - _self_

delta_deg: -35.0
name: turning_m35
