# @package _global_
# The paper's configuration (sec. 3): inputs [u,v,r,x,y,psi], 5 x 15 tanh, 3000 epochs, lambda_d = lambda_p = 1,
# central differences, ideal sensors, 10/10 train / 20/20 test.
model:
  hidden_layers: 5
  width: 15
  activation: tanh
  skip: false
  inputs: paper
  rudder: false
  history: 0
  outputs: prime
loss:
  lambda_d: 1.0
  lambda_p: 1.0
trainer:
  epochs: 3000
