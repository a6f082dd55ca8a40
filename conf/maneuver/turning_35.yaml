# Turning circle, rudder 35 deg to starboard
_target_: pine.simulator.TurningCircle
delta_deg: 35.0
duration: 1200.0
