# @package _global_
# The paper's configuration (sec. 3): inputs [u,v,r,x,y,psi], 5 x 15 tanh, 3000 epochs, lambda_d = lambda_p = 1,
# central differences, ideal sensors, 10/10 train / 20/20 test. These are the group defaults of conf/simulation.yaml
# (and the schemas); selecting this experiment replaces the default experiment (sim_story, the platform's best
# configuration), so the paper's configuration composes alone. It also pins the model group to the paper's network
# when another default changes.
defaults:
  - override /model: pine
  - override /loss: pine
  - override /trainer: default
  - _self_
