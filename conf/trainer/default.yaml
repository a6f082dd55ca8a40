# Full-batch Adam (paper sec. 2.4). One epoch = one step over the whole training split.
epochs: 3000
val_every: 50           # validation (and search callbacks) every K epochs and at the last epoch
history_every: 1        # record train/loss... every N epochs (MLflow per-epoch curves)
progress_bar: auto      # auto: the Lightning bar when stderr is a terminal (a person), off otherwise (tests, logs)
optimizer:
  _target_: torch.optim.Adam
  _partial_: true
  lr: 0.001             # constant: nothing depends on the total number of epochs
