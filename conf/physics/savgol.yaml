# Savitzky-Golay derivative for noisy measured states (e.g. sensors=realistic)
derivative: savgol
window: 201             # [samples]: 20 s at dt 0.1 s (measured best on the realistic 10/10 run; ~21 for 1 Hz data)
order: 2                # with window 201: eq. 1-3 target R^2 0.94/0.99/0.97 vs truth (order 3: 0.79/0.99/0.98)
