# Eq. 13: L = lambda_d L_d + lambda_p L_p (paper: both 1.0). PINE(L_p) is lambda_d=0.
lambda_d: 1.0
lambda_p: 1.0
