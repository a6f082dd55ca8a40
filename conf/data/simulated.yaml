# Datasets of the simulation stage. null = simulate (maneuvers chosen by the train_maneuver/test_maneuver
# groups below, ship/sensors/simulator groups); a path = a contract dataset (.parquet/.csv) instead.
train: null             # training run (paper: 10/10 zigzag), split chronologically into train/validation
test: null              # unseen test run (paper: 20/20 zigzag)
train_fraction: 0.75
