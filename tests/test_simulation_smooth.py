"""simulation `smooth` / `labels` (pine.ekf.smoothing): PINE inputs smoothed after the EKF, EKF input untouched."""

from __future__ import annotations

import numpy as np
import pytest

TINY = ["train_maneuver.duration=120", "test_maneuver.duration=120", "simulator.dt=0.1"]


def test_smoothing_changes_pine_inputs_not_ekf_input(compose):
    from pine.simulated import prepare_simulation

    smooth = prepare_simulation(compose("simulation", ["experiment=sim_realistic", *TINY]))
    plain = prepare_simulation(
        compose("simulation", ["experiment=sim_realistic", "smooth=null", "labels=ekf", *TINY])
    )
    for name in ("train", "val", "test"):
        s, p = getattr(smooth, name), getattr(plain, name)
        for c in ("u", "v", "r"):
            # the measured states are what the EKF saw; PINE's (smoothed) ones differ from them by about the noise
            np.testing.assert_array_equal(s[f"{c}_raw"].to_numpy(), p[c].to_numpy())
            assert not np.allclose(s[c].to_numpy(), p[c].to_numpy(), rtol=0, atol=0)
        for c in ("x", "y", "psi"):
            np.testing.assert_array_equal(s[c].to_numpy(), p[c].to_numpy())
    # the smoothed u is closer to the (noise-free) dynamics: less sample-to-sample jitter than the measured u
    assert np.std(np.diff(smooth.test["u"], 2)) < 0.2 * np.std(np.diff(plain.test["u"], 2))
    # same EKF input -> same forward-EKF labels and metrics; labels=rts replaces only the training pseudo-labels
    np.testing.assert_allclose(smooth.test["X_ekf"].to_numpy(), plain.test["X_ekf"].to_numpy())
    assert smooth.metrics["ekf/test/N/r2"] == pytest.approx(plain.metrics["ekf/test/N/r2"])
    np.testing.assert_array_equal(smooth.train["X_ekf"].to_numpy(), smooth.train["X_rts"].to_numpy())
    assert not np.allclose(smooth.train["X_ekf"].to_numpy(), plain.train["X_ekf"].to_numpy())
    # the point of smoothing: eq. 1-3 on PINE's (smoothed) states is a usable L_p target on the noisy 20/20 run.
    # Floor R^2 > 0.9 on X, Y, N (measured 0.941 / 0.9988 / 0.984; on the measured states -4317 / -62 / -265)
    assert all(smooth.metrics[f"physics/test/{f}/r2"] > 0.9 for f in "XYN"), smooth.metrics
    assert all(plain.metrics[f"physics/test/{f}/r2"] < 0 for f in "XYN"), plain.metrics


def test_labels_rts_needs_the_smoother(compose):
    from pine.simulated import prepare_simulation

    with pytest.raises(ValueError, match="ekf.smoother=rts"):
        prepare_simulation(
            compose(
                "simulation", ["experiment=sim_realistic", "ekf.smoother=none", "smooth.rts_weight=0", *TINY]
            )
        )
    with pytest.raises(ValueError, match="labels must be"):
        prepare_simulation(compose("simulation", ["experiment=sim_realistic", "labels=truth", *TINY]))


def test_rts_weight_per_state():
    import pandas as pd
    from scipy.ndimage import gaussian_filter1d

    from pine.ekf.smoothing import smooth_states

    rng = np.random.default_rng(1)
    n = 500
    tab = pd.DataFrame({c: rng.normal(0.0, 1.0, n) for c in ("u", "v", "r", "u_rts", "v_rts", "r_rts")})
    out = smooth_states(
        tab,
        {"sigma_s": {"u": 1.0, "v": 2.0, "r": 0.5}, "rts_weight": {"u": 1.0, "v": 0.0, "r": 0.5}},
        dt=0.1,
        key="smooth",
    )
    np.testing.assert_allclose(out["u"], tab["u_rts"])
    np.testing.assert_allclose(out["v"], gaussian_filter1d(tab["v"].to_numpy(), 20.0, mode="nearest"))
    np.testing.assert_allclose(
        out["r"], 0.5 * gaussian_filter1d(tab["r"].to_numpy(), 5.0, mode="nearest") + 0.5 * tab["r_rts"]
    )
    with pytest.raises(ValueError, match=r"smooth.rts_weight must be in \[0, 1\], got 1.5 for r"):
        smooth_states(tab, {"sigma_s": 1.0, "rts_weight": {"u": 0.5, "r": 1.5}}, dt=0.1, key="smooth")
