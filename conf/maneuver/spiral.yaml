# Direct spiral test (Dieudonne), shortened: steady turns at rudder steps from 15 deg starboard to 15 deg port,
# 150 s each; the steady yaw rate against the rudder angle is the spiral curve
defaults:
  - scripted_schema
  - _self_

times: [0.0, 150.0, 300.0, 450.0, 600.0, 750.0, 900.0, 1050.0, 1200.0]
angles_deg: [15.0, 10.0, 5.0, 2.0, 0.0, -2.0, -5.0, -10.0, -15.0]
duration: 1350.0
name: spiral
