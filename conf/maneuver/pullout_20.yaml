# Pull-out test (ITTC 7.5-04-02-01): rudder 20 deg to starboard until the turn is steady, then midships; the yaw
# rate's decay tells whether the ship is straight-line stable
defaults:
  - scripted_schema
  - _self_

times: [0.0, 400.0]
angles_deg: [20.0, 0.0]
duration: 900.0
name: pullout_20
