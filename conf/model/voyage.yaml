# PINE network for voyage data: the paper's voyage optimum (Table 4), 3 hidden layers x 32, tanh.
# Inputs [u, v, r] (no_positions), not the paper's [u, v, r, x, y, psi]: a test stretch lies elsewhere on the
# route, so x, y (UTM metres) and psi are extrapolations. Measured on the synthetic voyage (500 epochs, test
# stretch R^2 vs truth X/Y/N): paper inputs -1.43/-3.34/-33.1, no_positions -0.93/0.34/-0.15.
# On 1 Hz logs this network on raw states stays poor (synthetic voyage, 3000 epochs: -2.42/0.39/-0.99; the
# forward EKF -0.40/0.50/-0.21): the sensor noise swamps the slow accelerations. data=synthetic_voyage therefore
# overrides it with the linear body-frame model on smoothed states (0.956/0.986/0.903), the same keys as
# conf/experiment/voyage_recommended.yaml for other logs; see benchmarks/bench_voyage_representations.py.
defaults:
  - pine
  - _self_
hidden_layers: 3
width: 32
activation: tanh
inputs: no_positions
