# EKF of paper sec. 2.3 (pine.ekf.run_ekf). State [u v r x y psi X Y N X' Y' N' X'' Y'' N''] (eq. 6).
engine: fast        # fast (numba kernel) | filterpy (reference on filterpy's ExtendedKalmanFilter)
smoother: none      # none | rts (extended Rauch-Tung-Striebel over the filtered run)
order: 3            # Gauss-Markov order of each force: d^order F / dt^order = white noise (eq. 7)
check_pd: true      # stop with an error naming the step when P loses positive definiteness
# Process noise, diagonal: Q_k = diag(q^2) dt_k, q a density [signal unit / sqrt(s)], so one config
# serves 10 Hz simulation and 1 Hz voyage data. Scaled per signal: r (rad/s) is ~1e-3 of u (m/s),
# N (N m) ~1e2 of X (N). Forces: one value per level [F, F', F''] (length = order).
Q:
  u: 1.0e-4         # m/s / sqrt(s): eq. 1-3 are exact given the forces, so the kinematics get little
  v: 1.0e-4
  r: 1.0e-6         # rad/s / sqrt(s)
  x: 1.0e-3         # m / sqrt(s)
  y: 1.0e-3
  psi: 1.0e-5       # rad / sqrt(s)
  X: [1.0e+1, 1.0e+1, 1.0e+2]   # N/sqrt(s), N/s/sqrt(s), N/s^2/sqrt(s)
  Y: [1.0e+2, 1.0e+2, 1.0e+3]
  N: [1.0e+3, 1.0e+3, 1.0e+4]   # N m ...
# Measurement noise, diagonal R = diag(sigma^2), z = [u v r x y psi] (eq. 8).
R:
  source: sensors   # sensors: dataset metadata sensor_sigmas | config: R.sigma | data: estimated from the data
  sigma:            # used by source=config, and by source=sensors when the dataset carries no sigmas
    u: 0.05         # m/s
    v: 0.05
    r: 8.7e-4       # rad/s (0.05 deg/s)
    x: 1.5          # m
    y: 1.5
    psi: 3.5e-3     # rad (0.2 deg)
  floor:            # smallest sigma: ideal sensors have 0, and R = 0 makes the EKF differentiate round-off
    u: 1.0e-3
    v: 1.0e-3
    r: 1.0e-5
    x: 1.0e-2
    y: 1.0e-2
    psi: 1.0e-4
# Prior: kinematic states take their R sigma; forces one sigma per level (length = order)
P0:
  X: [1.0e+5, 1.0e+3, 1.0e+2]
  Y: [1.0e+6, 1.0e+4, 1.0e+3]
  N: [1.0e+7, 1.0e+5, 1.0e+4]
# Initial forces: mean of eq. 1-3 (pine.physics.physics_targets) over the first samples
init:
  samples: 21
  method: savgol    # central | savgol (noisy data)
  window: 21
  order: 2
