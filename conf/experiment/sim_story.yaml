# @package _global_
# The default of pine simulation-study (make run): the platform's best configuration with realistic sensors
# (sim_realistic), and in the same command the studies that tell the rest of the story, each one more config of
# this stage (pine.stages.simulation.compare_config: what the case's overrides change against this default is
# applied to the command's own config, so `trainer.epochs=40` reaches every case). Their tables are printed
# together with the paper's own Table 3; `experiment=<one of them>` runs that study alone.
defaults:
  - sim_realistic
  - _self_

# the linear body-frame models' validation NRMSE has converged by 1500 epochs (README, "PINE model"); the paper's
# 5 x 15 tanh network keeps its 3000 (the paper cases take their trainer from paper_sim)
trainer:
  epochs: 1500

compare:
  paper:                   # beside the realistic case: the paper's literal configuration on the same runs
    overrides: [experiment=paper_sim, sensors=realistic, ekf=tuned_realistic]
    table: main
    methods: [pine_lp_ld]
    label: "paper cfg"
  ideal:                   # ideal sensors, where eq. 1-3 by finite differences are already exact
    overrides: [experiment=sim_recommended, trainer.epochs=1500]
    table: ideal
    title: "ideal sensors (experiment=sim_recommended)"
  paper_ideal:             # beside the ideal case: the paper's configuration as published (experiment=paper_sim)
    overrides: [experiment=paper_sim]
    table: ideal
    methods: [pine_lp_ld]
    label: "paper cfg"
