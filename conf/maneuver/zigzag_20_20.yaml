# IMO 20/20 zigzag: rudder +-20 deg, reversed at +-20 deg heading change
_target_: pine.simulator.Zigzag
delta_deg: 20
psi_deg: 20
duration: 1200.0   # [s]: >= 5 reversals for both shipped ships
first: starboard
