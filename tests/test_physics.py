"""Physics targets of eq. 1-3 (pine.physics) as the model uses them: finite differences of measured states."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from pine import physics
from pine.metrics import r2_score
from pine.targets import physics_forces


def _analytic(dt=0.1, T=200.0):
    t = np.arange(0.0, T + dt / 2, dt)
    w = 2 * np.pi / 60.0
    u = 7.0 + 0.3 * np.sin(w * t)
    v = 0.5 * np.sin(w * t + 0.4)
    r = 0.01 * np.cos(w * t)
    du, dv, dr = 0.3 * w * np.cos(w * t), 0.5 * w * np.cos(w * t + 0.4), -0.01 * w * np.sin(w * t)
    return t, u, v, r, du, dv, dr


def test_central_targets_match_exact_derivatives():
    m, I_zz, x_G = 3.65e7, 3.65e7 * 54.0**2, 2.0
    t, u, v, r, du, dv, dr = _analytic()
    X, Y, N = physics.physics_targets(m, I_zz, x_G, u, v, r, 0.1, "central")
    Xe, Ye, Ne = physics.forces_from_motion(m, I_zz, x_G, u, v, r, du, dv, dr)
    for est, exact in ((X, Xe), (Y, Ye), (N, Ne)):
        assert np.max(np.abs(est - exact)) < 1e-3 * np.std(exact)  # O(dt^2) error, ends included


def test_savgol_beats_central_on_noisy_speed():
    t, u, v, r, du, *_ = _analytic()
    noisy = u + np.random.default_rng(0).normal(0.0, 0.02, len(u))
    err_c = physics.time_derivative(noisy, 0.1, "central") - du
    err_s = physics.time_derivative(noisy, 0.1, "savgol", window=51, order=3) - du
    assert np.sqrt(np.mean(err_s**2)) < 0.1 * np.sqrt(np.mean(err_c**2))


def test_physics_forces_reproduce_simulator_truth(kass):
    """With ideal sensors the eq. 1-3 targets of the measured states are the simulator's exact forces."""
    from pine.simulator import SensorModel, Zigzag, simulate_dataset

    table, *_ = simulate_dataset(
        kass, Zigzag(delta_deg=10, psi_deg=10, duration=200.0), SensorModel("ideal"), {"dt": 0.1}
    )
    F = physics_forces(table, kass, {"derivative": "central"})
    for i, f in enumerate("XYN"):
        assert r2_score(table[f], F[:, i]) > 0.9999, f


def test_savgol_config_is_used(kass):
    table = pd.DataFrame({"t": np.arange(0, 20, 0.1)})
    table["u"], table["v"], table["r"] = 7.0 + 0.0 * table.t, 0.0 * table.t, 0.0 * table.t
    with pytest.raises(ValueError, match="window"):
        physics_forces(table, kass, {"derivative": "savgol", "window": 10, "order": 3})


def test_the_mass_matrix_is_the_acceleration_part_of_eq_1_3():
    rng = np.random.default_rng(3)
    m, I_zz, x_G = 2.0e6, 4.0e9, -1.5
    u, v, r, du, dv, dr = rng.normal(size=(6, 20))
    F = np.stack(physics.forces_from_motion(m, I_zz, x_G, u, v, r, du, dv, dr), -1)
    C = np.stack(physics.forces_from_motion(m, I_zz, x_G, u, v, r, 0.0, 0.0, 0.0), -1)
    a = np.stack([du, dv, dr], -1)
    assert np.allclose(F, C + a @ physics.mass_matrix(m, I_zz, x_G).T, rtol=1e-12, atol=1e-3)
