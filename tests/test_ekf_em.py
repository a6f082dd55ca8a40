"""ekf.tune.mode=em: expectation-maximisation of the diagonal Q on the RTS smoother (pine.ekf.tune.em_tune)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
from omegaconf import OmegaConf

from conftest import group_option, tiny_study
from pine.ekf import EKFConfigError, resolve
from pine.ekf.kernel import NO_HULL, rk4_step
from pine.ekf.tune import auto_tune, em_tune
from pine.schema import STATE_COLUMNS

SIGMA = {"u": 0.02, "v": 0.02, "r": 2e-4, "x": 0.5, "y": 0.5, "psi": 1e-3}  # SI
Q_KINEMATIC = {"u": 1e-5, "v": 1e-5, "r": 1e-7, "x": 1e-3, "y": 1e-3, "psi": 1e-6}
Q_FORCES = {"X": 2e3, "Y": 4e3, "N": 2e5}  # the true random-walk densities [N/sqrt(s), N m/sqrt(s)]


def em_config(force_scale: float) -> dict:
    """SI, order 1 (random-walk forces), R as the data's; the force q ``force_scale`` times the truth."""
    base = OmegaConf.to_container(group_option("ekf", "default"))
    base.pop("defaults", None)
    return {
        **base,
        "units": "si",
        "order": 1,
        "Q": {**Q_KINEMATIC, **{f: [q * force_scale] for f, q in Q_FORCES.items()}},
        "P0": {"X": [1e5], "Y": [1e5], "N": [1e7]},
        "R": {"source": "config", "sigma": SIGMA, "floor": {ch: 1e-9 for ch in SIGMA}},
        "tune": {"mode": "em", "params": ["Q.X.0", "Q.Y.0", "Q.N.0"]},
    }


@pytest.fixture(scope="module")
def own_model_run(kass):
    """800 s at 10 Hz drawn from the filter's own process model (RK4 of eq. 1-3, noise diag(q^2) dt) with
    the true Q, measured with the noise of R: the one data set on which the right Q is known."""
    s = resolve(em_config(1.0), kass)
    rng = np.random.default_rng(0)
    T, dt, n = 8000, 0.1, s.n
    x, x_next, F = np.zeros(n), np.empty(n), np.empty((n, n))
    x[0] = 7.0
    work, vwork = np.empty((8, n, n)), np.empty((5, n))
    states = np.empty((T, n))
    for k in range(T):
        if k:
            rk4_step(x, dt, *s.mass, 1, NO_HULL, np.empty(0), x_next, F, work, vwork)
            x = x_next + rng.normal(size=n) * s.q * np.sqrt(dt)
        states[k] = x
    z = states[:, :6] + rng.normal(size=(T, 6)) * np.array([SIGMA[ch] for ch in STATE_COLUMNS])
    table = pd.DataFrame(z, columns=list(STATE_COLUMNS))
    table.insert(0, "t", np.arange(T) * dt)
    return table


def test_em_finds_the_q_the_data_were_drawn_with_from_either_side(own_model_run, kass):
    """Started 5 times above and 5 times below the truth, EM ends at the same Q, within 25 % of the true
    density of every force (the maximum-likelihood estimate of 800 s), and raises the likelihood."""
    found = []
    for scale in (5.0, 0.2):
        settings, metrics = em_tune(own_model_run, resolve(em_config(scale), kass))
        assert metrics["ekf/tune/best_nll"] < metrics["ekf/tune/base_nll"]
        assert metrics["ekf/tune/diverged"] == 0.0 and settings["tune"]["mode"] == "off"
        found.append(np.array([settings["Q"][f][0] / q for f, q in Q_FORCES.items()]))
        assert settings["Q"]["u"] == Q_KINEMATIC["u"]  # only the entries of ekf.tune.params move
    np.testing.assert_allclose(found[0], found[1], rtol=0.01)
    assert np.all((found[0] > 0.75) & (found[0] < 1.33)), found[0]


def test_em_is_a_mode_of_auto_tune_and_refuses_r(own_model_run, kass):
    cfg = em_config(5.0)
    settings, metrics = auto_tune(own_model_run[:2000], resolve(cfg, kass))
    assert metrics["ekf/tune/iterations"] >= 3 and settings["Q"]["X"][0] != cfg["Q"]["X"][0]
    cfg["tune"]["params"] = ["Q.X.0", "R.u"]
    with pytest.raises(EKFConfigError, match="mode=em tunes Q.*'R.u'"):
        auto_tune(own_model_run[:2000], resolve(cfg, kass))


def test_the_lag_study_filters_with_the_noise_its_labels_were_made_with(compose):
    """ekf.tune (here mode=em) applies to every filter of the lag study, not only to the labels: its forward
    EKF on the test run is the test run's X_ekf label column, with the tuned Q."""
    from pine.ekf import model, run_ekf
    from pine.model.window import filter_table
    from pine.tradeoff import prepare

    cfg = compose(
        "lag_study", tiny_study(train_s=150, test_s=60) + ["ekf.tune.mode=em", "ekf.tune.em_iterations=1"]
    )
    prepared = prepare(cfg)
    assert prepared.ekf["Q"] != model.settings(cfg.ekf)["Q"] and prepared.ekf["tune"]["mode"] == "off"
    test = prepared.pieces[0]
    forward = run_ekf(filter_table(test, prepared.ekf), prepared.ekf, progress=False)
    for f in ("X", "Y", "N"):
        np.testing.assert_array_equal(forward.forces[f], test[f"{f}_ekf"].to_numpy())


def test_a_tuning_objective_typo_is_refused_whatever_the_mode():
    """ekf.tune.objective is checked with the rest of the ekf config, not only where mode=auto reads it."""
    from pine.ekf import model

    for mode in ("off", "em", "auto"):
        with pytest.raises(EKFConfigError, match="ekf.tune.objective must be one of innovation, prediction"):
            model.settings({"tune": {"mode": mode, "objective": "predicton"}})
