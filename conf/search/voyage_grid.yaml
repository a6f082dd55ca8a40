# Paper sec. 4 / Table 4: the voyage grid, neurons {16..256}, validation loss L_d + L_p on the last 25 % of the
# training segment (no ground truth on a voyage), trained through pine voyage.
defaults:
  - schema
  - _self_

name: voyage_grid
title: "Table 4: PINE architecture optimization for voyage data"
base_config: voyage
base_overrides: [trainer.epochs=3000, trainer.val_every=500, trainer.history_every=10]   # the schema's, without experiment=paper_sim
stage_name: voyage
prepare: pine.voyage.prepare.prepare_voyage
objective: val/loss_d + val/loss_p  # L_d + L_p (unweighted) on the validation split
value_label: "Val. loss (L_d + L_p)"
space:
  - {name: layers, key: model.hidden_layers, grid: [1, 2, 3, 4, 5]}
  - {name: neurons, key: model.width, grid: [16, 32, 64, 128, 256]}
  - {name: activation, key: model.activation, grid: [linear, tanh, relu, sigmoid]}
table_rows:
  - {layers: 1, neurons: 32, activation: tanh, epochs: 3000, paper: 8.834}
  - {layers: 3, neurons: 32, activation: tanh, epochs: 3000, paper: 0.471}
  - {layers: 5, neurons: 32, activation: tanh, epochs: 3000, paper: 0.561}
  - {layers: 3, neurons: 64, activation: tanh, epochs: 3000, paper: 1.298}
  - {layers: 3, neurons: 32, activation: relu, epochs: 3000, paper: 2.024}
  - {layers: 3, neurons: 32, activation: tanh, epochs: 1000, paper: 1.348}
