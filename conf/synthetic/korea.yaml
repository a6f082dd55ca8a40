# Synthetic voyage (pine.voyage.synthetic.simulate_voyage): the KASS-proxy from off Incheon down the west coast,
# around the south-west corner and along the south coast to off Busan; 66 h at 1 Hz with a 2.5 h logging gap,
# timed like the paper's KASS voyage (sec. 4: train 2025-05-17 22:30-05-18 10:50, gap, test 05-18 13:23-05-19 04:10).
name: korea
start: "2025-05-17T12:00:00Z"
duration_h: 66.0
dt: 1.0                      # [s] RK4 step = log interval
waypoints: null              # null = pine.voyage.synthetic.KOREA_ROUTE; else a list of [lat, lon] [deg]
speed_kn: auto               # auto: the mean speed that sails the route in duration_h
leg_speed_factors: [1.0, 0.85, 1.1, 0.95, 1.15, 0.9, 1.05]   # per leg (cycled): speed changes excite X
rps_rate: 0.005              # [1/s^2] propeller revolution change rate at a speed change
autopilot:
  Kp: 1.5                    # rudder [rad] per heading error [rad]
  Kd: 40.0                   # rudder [rad] per yaw rate [rad/s]
  max_rudder_deg: 20.0       # the rudder rate is the ship's (rudder_rate_deg_s)
  lookahead_m: 3000.0        # line-of-sight guidance on each leg
  accept_m: 1500.0           # next waypoint inside this distance
  servo_s: 2.0               # steering gear time constant [s]
  filter_s: 10.0             # low-pass of the measured heading and ROT the autopilot steers on [s]
current:                     # uniform tidal current: COG differs from HDG, the ship drifts
  amplitude_kn: 0.3
  direction_deg: 20.0
  period_h: 12.42            # M2 tide
  mean_kn: 0.1
  mean_direction_deg: 60.0
sensors:                     # 1 sigma white noise; the autopilot steers on the noisy gyro and ROT sensor too
  position_m: 1.0
  velocity_kn: 0.05          # per axis; SOG and COG derive from the noisy velocity
  heading_deg: 0.1
  rot_deg_min: 0.5
  resolution: {lat: 1.0e-7, lon: 1.0e-7, sog: 0.01, cog: 0.01, hdg: 0.01, rot: 0.1}
  seed: 0
gaps:
  - {start: "2025-05-18T10:53:00Z", hours: 2.5}   # the logging system was interrupted (paper sec. 4)
