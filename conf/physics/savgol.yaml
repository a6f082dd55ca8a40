# Savitzky-Golay derivative for noisy measured states (e.g. sensors=realistic)
derivative: savgol
window: 51              # [samples]: 5.1 s at dt 0.1 s
order: 3
