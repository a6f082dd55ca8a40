# A free-running model in a basin (e.g. the 7 m KVLCC2 L7), white noise (1 sigma): an optical motion-tracking
# system gives position and heading, speed is derived from it, a MEMS rate gyro gives ROT. ASSUMED typical
# magnitudes, not one instrument's data sheet. Sensor noise is a property of the instruments, not of the hull, so
# it is not scaled with the ship: a small vessel at sea carries the sea-going sensors of `realistic`.
defaults:
  - schema
  - _self_

name: realistic_tank
position_m: 0.002
speed_m_s: 0.005
heading_deg: 0.1
rot_deg_s: 0.1
