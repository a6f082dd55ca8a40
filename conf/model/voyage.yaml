# PINE network for voyage data: the paper's voyage optimum (Table 4), 3 hidden layers x 32, tanh.
# Inputs [u, v, r] (no_positions), not the paper's [u, v, r, x, y, psi]: a test stretch lies elsewhere on the
# route, so x, y (UTM metres) and psi are extrapolations. Measured on the synthetic voyage (500 epochs, test
# stretch R^2 vs truth X/Y/N): paper inputs -1.43/-3.34/-33.1, no_positions -0.93/0.34/-0.15.
defaults:
  - pine
  - _self_
hidden_layers: 3
width: 32
activation: tanh
inputs: no_positions
