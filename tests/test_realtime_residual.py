"""Real-time PINE never worse than its filter (issue 21): the residual form and the rudder / revolutions inputs.

A residual window model (``model.residual=true``) estimates the in-model filter's forces plus a correction whose
output layers start at zero: untrained, it is that filter, sample for sample. Short 10/10 and 20/20 zigzags with
realistic sensors (experiment=sim_realtime) keep each test to seconds.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import compose_config, tiny_study
from pine.model import PineModel
from pine.model.fit import fit_pine, fit_setup, seeded_network
from pine.schema import FORCES
from pine.tradeoff import prepare


@pytest.fixture(scope="module")
def data():
    cfg = compose_config(
        "lag_study", tiny_study(train_s=80, test_s=60, epochs=30, val_every=10) + ["model.residual=true"]
    )
    return cfg, prepare(cfg)


def setup(cfg, prep, *overrides):
    model_cfg = compose_config("lag_study", [f"model.{o}" for o in ("residual=true", *overrides)]).model
    d = prep.data
    return fit_setup(d.train, d.val, d.ship, model_cfg, cfg.loss, cfg.trainer, cfg.physics, prep.train_ekf)


@pytest.mark.parametrize("lag", [0.0, 2.0])
def test_a_zero_correction_is_the_filter_it_runs_on(data, lag):
    cfg, prep = data
    st = setup(cfg, prep, f"lag_s={lag:g}")
    net_cfg, net = seeded_network(st.mc, st.spec, 0)
    model = PineModel(st.spec, st.norm, net_cfg, st.sd, net=net)
    test = prep.data.test
    est = model.predict(test, "test run")
    filt = st.spec.filter_states(test, "test run")[:, 6:9]  # the in-model filter's X, Y, N at each t
    k = st.spec.k_lag
    rows = slice(None, len(test) - k)
    for i, f in enumerate(FORCES):
        assert np.isnan(est[f][len(test) - k :]).all()  # the lag's future has not arrived
        # the filter's estimate (as the float32 features carry it), bit for bit
        np.testing.assert_array_equal(est[f][rows], filt[rows, i].astype(np.float32).astype(float))


def test_a_trained_correction_moves_off_the_filter_and_round_trips(data, tmp_path):
    cfg, prep = data
    d = prep.data
    model_cfg = compose_config("lag_study", ["model.residual=true", "model.calibration_folds=0"]).model
    fit = fit_pine(
        d.train,
        d.val,
        d.ship,
        model_cfg,
        cfg.loss,
        cfg.trainer,
        cfg.physics,
        seed=0,
        log_to_mlflow=False,
        ekf_cfg=prep.train_ekf,
    )
    model = fit.model
    filt = model.spec.filter_states(d.test, "test run")[:, 6:9]
    est = np.column_stack([model.predict(d.test)[f] for f in FORCES])
    assert np.abs(est - filt).max() > 0  # trained: a correction
    loaded = PineModel.load(model.save(tmp_path / "m"))
    assert loaded.spec.residual
    again = np.column_stack([loaded.predict(d.test)[f] for f in FORCES])
    np.testing.assert_array_equal(again, est)


def test_residual_needs_the_filter_channel_and_a_lag_on_the_window_grid(data):
    from pine.errors import ConfigError

    cfg, prep = data
    with pytest.raises(ConfigError, match="residual"):
        setup(cfg, prep, "window_inputs=[u,v,r]")
    with pytest.raises(ConfigError, match="multiple of model.window_step_s"):
        setup(cfg, prep, "lag_s=0.3")


def test_a_channel_constant_in_calibration_does_not_blow_up_the_band():
    """The variance head standardizes its state by the calibration spread: n, constant in a zigzag but for
    rounding (spread ~1e-16), must not make the band of a state whose n differs by a rounding error explode."""
    from pine.model.uncertainty import VarianceHead

    rng = np.random.default_rng(0)
    x = rng.normal(size=(2000, 1))
    n = 2.0 + 1e-16 * rng.normal(size=(2000, 1))  # [rev/s] the revolutions of a zigzag
    state = np.hstack([x, n])
    residual = rng.normal(size=(2000, 3)) * (1.0 + np.abs(x))
    head = VarianceHead.fit(state, residual, np.zeros(3))
    probe = np.array([[0.5, 2.0], [0.5, 2.0 + 1e-12]])
    std = head.std(probe)
    np.testing.assert_allclose(std[1], std[0], rtol=1e-3)
    assert np.all(std < 10 * residual.std(axis=0))
