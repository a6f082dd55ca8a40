# IMO -20/-20 zigzag: the 20/20 with the first rudder to port
defaults:
  - zigzag_schema
  - _self_

delta_deg: 20
psi_deg: 20
first: port
name: zigzag_m20_m20
