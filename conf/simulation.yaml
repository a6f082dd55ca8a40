# pine simulation-study (alias: pine simulation): paper sec. 3. Simulate 10/10 and 20/20, EKF on both, train
# PINE(L_p) and PINE(L_p+L_d) on the 10/10 run (75/25 chronological), evaluate all three on the 20/20 run
# (Table 3). Keys and defaults: pine.config.stages.SimulationStage. The groups below are the paper's configuration;
# the default experiment (sim_story) turns them into the platform's best one.
defaults:
  - simulation_schema
  - ship: kass
  - simulator: mmg
  - maneuver@train_maneuver: zigzag_10_10
  - maneuver@test_maneuver: zigzag_20_20
  - sensors: ideal
  - data: simulated
  - ekf: default
  - physics: central
  - model: pine
  - loss: pine
  - trainer: default
  - tracking: mlflow
  - hydra: default
  - _self_
  # experiment=<file>: conf/experiment/*.yaml, key overrides only. The default, sim_story, is the best
  # configuration (realistic sensors) plus the ideal case and the paper's literal configuration beside each;
  # experiment=paper_sim reproduces the paper alone (these group defaults are the paper's).
  - experiment: sim_story
