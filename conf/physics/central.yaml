# Physics targets X_k, Y_k, N_k (eq. 1-3, 15) by finite differences of u, v, r at the dataset's dt
derivative: central     # central | savgol
window: 11              # savgol only: odd window [samples]
order: 3                # savgol only: polynomial order
