# PINE network for voyage data: the paper's voyage optimum (Table 4), 3 hidden layers x 32, tanh.
defaults:
  - pine
  - _self_
hidden_layers: 3
width: 32
activation: tanh
