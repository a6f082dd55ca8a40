# IMO -10/-10 zigzag: the 10/10 with the first rudder to port (the other side of an asymmetric ship)
defaults:
  - zigzag_schema
  - _self_

delta_deg: 10
psi_deg: 10
first: port
name: zigzag_m10_m10
