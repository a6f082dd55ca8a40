# IMO 10/10 zigzag: rudder +-10 deg, reversed at +-10 deg heading change
_target_: pine.simulator.Zigzag
delta_deg: 10
psi_deg: 10
duration: 1200.0   # [s]: >= 5 reversals for both shipped ships
first: starboard
