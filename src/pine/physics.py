"""The 3-DOF equations of motion of the paper (eq. 1-3): the one home of these equations.

Used by the simulator's ground truth, the EKF's process model and the physics loss of PINE.

All functions broadcast over numpy arrays or torch tensors of equal shape (any shape),
SI units: u, v [m/s], r [rad/s], du, dv [m/s^2], dr [rad/s^2], X, Y [N], N [N m].
"""

from __future__ import annotations

import numpy as np


def forces_from_motion(m, I_zz, x_G, u, v, r, du, dv, dr):
    """Total hydrodynamic forces from the motion and its time derivatives (eq. 1-3).

    Args:
        m: ship mass [kg]; I_zz: yaw moment of inertia about the midship origin [kg m^2];
        x_G: longitudinal centre of gravity, forward of midship [m].
        u, v, r and du, dv, dr: states and their time derivatives, arrays of one shape.

    Returns:
        (X, Y, N), each the shape of ``u``.
    """
    X = m * (du - v * r - x_G * r * r)  # eq. (1)
    Y = m * (dv + u * r + x_G * dr)  # eq. (2)
    N = I_zz * dr + m * x_G * (dv + u * r)  # eq. (3)
    return X, Y, N


def mass_matrix(m, I_zz, x_G) -> np.ndarray:
    """The rigid-body mass matrix of eq. 1-3 (3, 3): (X, Y, N) = M (du, dv, dr) + forces_from_motion(..., 0, 0, 0)."""
    return np.array([[m, 0.0, 0.0], [0.0, m, m * x_G], [0.0, m * x_G, I_zz]], dtype=float)


def body_accelerations(u, v, r, du, dv, x_G: float = 0.0):
    """The surge and sway accelerations of G in the body frame, the brackets of eq. (1) and (2):
    (du - v r - x_G r^2, dv + u r), arrays of the shape of ``u`` [m/s^2]. The x_G dr of eq. (2) is left out:
    a model that sees the r rate beside them forms it linearly, while x_G r^2 it could not."""
    return du - v * r - x_G * r * r, dv + u * r


def motion_from_forces(m, I_zz, x_G, u, v, r, X, Y, N):
    """Accelerations (du, dv, dr) that eq. 1-3 give for forces (X, Y, N).

    Eq. (2)-(3) couple dv and dr through m x_G; the 2x2 system
    [[m, m x_G], [m x_G, I_zz]] [dv, dr]^T = [Y - m u r, N - m x_G u r]^T is solved in closed form.
    """
    du = X / m + v * r + x_G * r * r  # eq. (1) solved for du
    b_v = Y - m * u * r
    b_r = N - m * x_G * u * r
    det = m * I_zz - (m * x_G) ** 2
    dv = (I_zz * b_v - m * x_G * b_r) / det  # eq. (2)-(3) by Cramer's rule
    dr = (m * b_r - m * x_G * b_v) / det
    return du, dv, dr


def time_derivative(
    values: np.ndarray, dt: float, method: str = "central", window: int = 11, order: int = 3
) -> np.ndarray:
    """Time derivative of uniformly sampled signals along axis 0.

    Args:
        values: array (n,) or (n, k) sampled every ``dt`` seconds.
        method: ``central`` (second-order central differences, one-sided second-order at the ends)
            or ``savgol`` (Savitzky-Golay smoothing derivative for noisy data; ``window`` odd, ``order`` < window).

    Returns:
        Array of the shape of ``values`` [unit of values per second].
    """
    values = np.asarray(values, dtype=float)
    if values.shape[0] < 3:
        raise ValueError(f"time_derivative needs at least 3 samples, got {values.shape[0]}")
    if method == "central":
        return np.gradient(values, dt, axis=0, edge_order=2)
    if method == "savgol":
        from scipy.signal import savgol_filter

        if window % 2 == 0 or window <= order:
            raise ValueError(
                f"savgol window must be odd and larger than order, got window={window}, order={order}"
            )
        if values.shape[0] < window:
            raise ValueError(f"savgol window {window} is longer than the signal ({values.shape[0]} samples)")
        return savgol_filter(values, window, order, deriv=1, delta=dt, axis=0, mode="interp")
    raise ValueError(f"unknown derivative method {method!r}: use 'central' or 'savgol'")


def physics_targets(m, I_zz, x_G, u, v, r, dt, method: str = "central", window: int = 11, order: int = 3):
    """Forces X_k, Y_k, N_k of eq. 1-3 from measured states by finite differences (paper eq. 15 targets).

    Args: states u, v, r as arrays (n,) sampled every ``dt`` seconds.
    Returns: (X, Y, N), arrays (n,) [N, N, N m].
    """
    derivs = time_derivative(np.column_stack([u, v, r]), dt, method, window, order)
    return forces_from_motion(
        m, I_zz, x_G, np.asarray(u), np.asarray(v), np.asarray(r), derivs[:, 0], derivs[:, 1], derivs[:, 2]
    )
