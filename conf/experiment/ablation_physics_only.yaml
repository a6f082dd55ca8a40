# @package _global_
# Ablation: PINE(L_p) only, the EKF pseudo-labels are not used in the loss.
loss:
  lambda_d: 0.0
