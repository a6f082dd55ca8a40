# Ideal sensors: measured states are the exact states (the paper's simulation)
_target_: pine.simulator.SensorModel
name: ideal
position_m: 0.0
speed_m_s: 0.0
heading_deg: 0.0
rot_deg_s: 0.0
seed: 0
