"""The model-based filter (ekf.ship_model, pine.ekf.hull): the ship's model inside the EKF, its residual states."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from omegaconf import OmegaConf
from test_ekf import simulated

from conftest import group_option
from pine.data import DatasetError
from pine.ekf import model, run_ekf
from pine.ekf.fixed_lag import fixed_lag_smooth
from pine.ekf.hull import HullModel, ship_from_file
from pine.ekf.kernel import rk4_step
from pine.ekf.online import OnlineEKF
from pine.ekf.tune import select_ship_model
from pine.errors import ConfigError
from pine.metrics import r2_score
from pine.schema import FORCES, STATE_COLUMNS
from pine.simulator.mmg import MMGModel


def ekf_cfg(**ship_model) -> dict:
    cfg = OmegaConf.to_container(group_option("ekf", "default"))
    cfg["ship_model"] = {**cfg.get("ship_model", {}), "source": "ship", "select": "fixed", **ship_model}
    return cfg


@pytest.fixture(scope="module")
def run(kass):
    """A 200 s 10/10 zigzag of the KASS-proxy with 3x the realistic sensor noise (10 Hz)."""
    table, meta = simulated(kass, "realistic", 200.0)
    rng = np.random.default_rng(1)
    noisy = table.copy()
    for c, s in zip(STATE_COLUMNS, (0.1, 0.1, 2e-3, 3.0, 3.0, 6e-3)):
        noisy[c] = table[c + "_true"] + rng.normal(0.0, s, len(table))
    return noisy, meta


def test_jacobian_with_the_model_matches_finite_differences(kass):
    """F of the model-based RK4 step = central differences of the step (the model's columns by differences)."""
    hull = HullModel(MMGModel(kass).params, "ship kass").kernel
    mp = kass.mass_properties()
    n = model.n_states(3)
    x = np.zeros(n)
    x[:6] = [7.5, 0.3, 0.004, 10.0, 20.0, 0.2]
    x[6:9] = [1e5, -2e5, 3e6]
    c = np.array([0.15, 1.6])
    work, vwork = np.empty((8, n, n)), np.empty((5, n))
    x1, F = np.empty(n), np.empty((n, n))
    args = (0.5, mp["m"], mp["I_zz"], mp["x_G"], 3, hull, c)
    rk4_step(x, *args, x1, F, work, vwork)
    scale = np.array([7.0, 0.5, 0.01, 100, 100, 1] + [1e5, 1e6, 1e7] * 3)
    for j in range(9):
        h = 1e-5 * scale[j]
        yp, ym = np.empty(n), np.empty(n)
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        rk4_step(xp, *args, yp, np.empty((n, n)), work, vwork)
        rk4_step(xm, *args, ym, np.empty((n, n)), work, vwork)
        err = np.abs(F[:, j] - (yp - ym) / (2 * h)) * scale[j] / scale
        assert err.max() < 1e-5, (j, err.max())
    # the model's force enters: the same state without it predicts another u, v, r
    x0 = np.empty(n)
    rk4_step(
        x,
        0.5,
        mp["m"],
        mp["I_zz"],
        mp["x_G"],
        3,
        hull._replace(weights=(0.0, 0.0, 0.0)),
        c,
        x0,
        F,
        work,
        vwork,
    )
    assert np.abs(x1[:3] - x0[:3]).max() > 1e-4


def test_the_true_model_lifts_the_forward_filter(kass, run):
    """With the ship's own model the forward filter's Y and N errors are half the model-free filter's or less
    (noisy sensors)."""
    table, meta = run
    free = run_ekf(table, model.resolve(OmegaConf.to_container(group_option("ekf", "default")), kass))
    based = run_ekf(table, model.resolve(ekf_cfg(q_scale=0.1), kass))
    late = table["t"].to_numpy() >= 60.0
    for f in ("Y", "N"):
        y = table[f].to_numpy()[late]
        r_free, r_model = r2_score(y, free.forces[f][late]), r2_score(y, based.forces[f][late])
        assert 1.0 - r_model < 0.5 * (1.0 - r_free), (f, r_free, r_model)  # the unexplained share halved
    # X is not given by the model (the default forces [Y, N]): its chain is the model-free one
    assert based.hull.forces_used == ("Y", "N")
    np.testing.assert_allclose(based.forces["X"], based.x[:, 6])
    assert np.isfinite(based.force_std()["Y"]).all()


def test_stream_equals_batch_and_fixed_lag_ends(kass, run):
    """OnlineEKF with the model gives run_ekf's states to round-off; fixed-lag lag 0 is the forward filter's total
    force, a lag past the record the RTS smoother's."""
    table, _ = run
    table = table.iloc[:400].reset_index(drop=True)
    s = model.resolve(ekf_cfg(forces=["X", "Y", "N"], q_scale=0.3), kass).on_table(table)
    res = run_ekf(table, s.with_options(smoother="rts"), keep_filtered=True)
    online = OnlineEKF(s)
    rows = []
    for _, r in table.iterrows():
        states, _ = online.push_flagged(r["t"], [r[c] for c in STATE_COLUMNS], [r["delta"], r["n"]])
        rows.extend(states)
    np.testing.assert_allclose(np.array(rows), res.x, rtol=1e-9, atol=1e-6)
    fl = fixed_lag_smooth(res, [0, 10_000])
    for f in FORCES:
        np.testing.assert_allclose(fl[0][f], res.forces[f], rtol=1e-9, atol=1e-6)
        np.testing.assert_allclose(fl[10_000][f], res.smoothed_forces[f], rtol=1e-7, atol=1e-3)
    with pytest.raises(ValueError, match="rudder and revolutions"):
        OnlineEKF(s).push_flagged(0.0, [r[c] for c in STATE_COLUMNS])


def test_missing_controls_are_one_line(kass, run):
    table, _ = run
    s = model.resolve(ekf_cfg(), kass)
    with pytest.raises(DatasetError, match="'n'") as err:
        run_ekf(table.drop(columns=["n"]), s, source="log.csv")
    assert "log.csv" in str(err.value) and "\n" not in str(err.value)
    bad = table.copy()
    bad.loc[17, "delta"] = np.nan
    with pytest.raises(DatasetError, match="row 17"):
        run_ekf(bad, s)


def test_config_checks(kass):
    with pytest.raises(ConfigError, match="ekf.ship_model.source"):
        model.resolve(ekf_cfg(source="neural"), kass)
    with pytest.raises(ConfigError, match="needs ekf.ship_model.path"):
        model.resolve(ekf_cfg(source="file"), kass)
    with pytest.raises(ConfigError, match="MMG coefficients"):
        model.resolve(ekf_cfg(), {"m": 1e6, "I_zz": 1e9, "x_G": 0.0, "L": 50, "d": 3, "rho": 1025, "U0": 5})
    with pytest.raises(model.EKFConfigError, match="fast"):
        model.resolve({**ekf_cfg(), "engine": "filterpy"}, kass)


def test_ship_file_round_trip(kass, tmp_path):
    """A complete ship YAML (as pine identify writes it) gives the same model as the ship config; a file that
    is not one is one line naming it."""
    node = {"defaults": ["schema", "_self_"], "name": "k2", "mmg": dataclasses.asdict(kass.mmg)}
    for key in ("L", "B", "d", "rho", "m", "x_G", "I_zz", "D_P", "H_R", "A_R", "U0_kn", "rudder_rate_deg_s"):
        node[key] = getattr(kass, key)
    path = tmp_path / "identified.yaml"
    path.write_text(OmegaConf.to_yaml(OmegaConf.create(node)))
    assert MMGModel(ship_from_file(path)).params == MMGModel(kass).params
    s = model.resolve(
        ekf_cfg(source="file", path=str(path)),
        {"m": kass.m, "I_zz": kass.I_zz, "x_G": 0.0, **vars(model.PrimeScale.of(kass))},
    )
    assert s.hull.params == MMGModel(kass).params
    assert HullModel.from_dict(s.hull.to_dict()).params == s.hull.params
    path.write_text("name: x\nL: [1, 2]\n")
    with pytest.raises(ConfigError, match="identified.yaml") as err:
        ship_from_file(path)
    assert "\n" not in str(err.value)


def test_selection_picks_a_q_scale_by_likelihood(kass, run):
    table, _ = run
    s = model.resolve(ekf_cfg(select="nll", q_scales=[1.0, 0.01]), kass)
    chosen, metrics = select_ship_model(table.iloc[:600], s)
    assert chosen["ship_model"]["select"] == "fixed"
    assert metrics["ekf/ship_model/q_scale"] in (1.0, 0.01)
    assert chosen.hull is s.hull or chosen.hull.params == s.hull.params


def test_window_spec_keeps_the_model(kass, run):
    """A window model's spec keeps the filter's model whole (a JSON round trip): the served model filters as the
    trained one, reads delta and n, and needs neither the ship config nor the identified file."""
    import json

    from pine.model.window import WindowSpec, ekf_settings, filter_ship

    table, _ = run
    table = table.iloc[:300].reset_index(drop=True)
    s = model.resolve(ekf_cfg(source="ship", q_scale=0.3), kass).on_table(table)
    spec = WindowSpec(
        inputs=["ekf"], ekf=ekf_settings(s, table), mass=filter_ship(kass, s.units), hull=s.hull.to_dict()
    )
    served = WindowSpec.from_dict(json.loads(json.dumps(spec.to_dict())))
    assert {"delta", "n"} <= set(served.columns)
    np.testing.assert_allclose(served.filter_run(table).x, run_ekf(table, s).x, rtol=1e-12)


def test_prediction_score_sees_the_forces(kass, run):
    """The 10 s prediction error (ekf.tune.objective=prediction) is lower for the filter whose forces are better:
    the default Q against a 100x smaller one (forces that lag), and the true model against none."""
    from pine.ekf.tune import objective_of, prediction_score

    table, _ = run
    base = OmegaConf.to_container(group_option("ekf", "default"))
    slow = {**base, "Q": {**base["Q"], **{f: [v * 0.01 for v in base["Q"][f]] for f in FORCES}}}
    scores = [prediction_score(table, model.resolve(c, kass).on_table(table)) for c in (base, slow)]
    assert scores[0] < scores[1], scores
    based = prediction_score(table, model.resolve(ekf_cfg(q_scale=0.1), kass).on_table(table))
    assert np.isfinite(based) and based < scores[0], (based, scores)
    with pytest.raises(model.EKFConfigError, match="objective"):
        objective_of({"objective": "truth", "horizon_s": 1.0})


def test_warm_up_ends_by_max_s_when_the_std_keeps_swinging():
    """The model-based filter's force std follows the state: a std that never settles within ratio is valid
    from ekf.warmup.max_s on, and one that settles is valid as before (the latch)."""
    from pine.ekf.warmup import WarmUp

    t = np.arange(0.0, 300.0, 0.5)
    swinging = (1.0 + 0.5 * np.sin(t / 3.0))[:, None] ** 2 * np.ones((1, 3))
    warm = WarmUp({"window_s": 10.0, "ratio": 1.1, "max_s": 120.0})
    valid = warm.update(t, swinging)
    assert warm.warmup_s == pytest.approx(120.0) and not valid[t < 120.0].any() and valid[t >= 120.0].all()
    settled = WarmUp({"window_s": 10.0, "ratio": 1.1, "max_s": 120.0})
    assert settled.update(t, np.ones((len(t), 3))).sum() == (t >= 10.0).sum()


def test_model_based_filter_is_causal(kass, run):
    """The forward estimates before t* do not change when the rudder, the revolutions or the states after t*
    change: the model reads the controls of the step's start and of the sample itself, never later ones."""
    table, _ = run
    table = table.iloc[:600].reset_index(drop=True)
    s = model.resolve(ekf_cfg(forces=["X", "Y", "N"], q_scale=0.3), kass).on_table(table)
    base = run_ekf(table, s)
    k = 300  # t* = t[300]
    changed = table.copy()
    changed.loc[k:, "delta"] += 0.2
    changed.loc[k:, "n"] *= 1.1
    changed.loc[k:, "v"] += 0.3
    after = run_ekf(changed, s)
    for f in FORCES:
        np.testing.assert_array_equal(after.forces[f][:k], base.forces[f][:k])
        assert not np.allclose(after.forces[f][k:], base.forces[f][k:])


def test_lag_study_identifies_the_filter_model_on_its_training_run(
    compose, tracking_overrides, kass, tmp_path
):
    """ekf.ship_model.source=train: pine lag-study identifies the MMG model on its training run (RTS labels) and
    filters with it (the classical estimators and the window model's filter), unless its fit there is below
    ekf.ship_model.min_fit_r2; elsewhere the source is refused in one line."""
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    short = [
        *tracking_overrides,
        "sensors=realistic",
        "train_maneuver.duration=200",
        "test_maneuver.duration=200",
        "lags_s=[0]",
        "figures=false",
        "trainer.epochs=50",
    ]
    stage = stage_named("lag_study")
    based = run_stage(stage, compose("lag_study", [*short, "ekf.ship_model.source=train"]), tmp_path / "a")
    # a model below ekf.ship_model.min_fit_r2 on its training run is not used: the filter stays model-free
    strict = [*short, "ekf.ship_model.source=train", "ekf.ship_model.min_fit_r2=1.01"]
    free = run_stage(stage, compose("lag_study", strict), tmp_path / "b")
    assert based["ship_model/used"] == 1.0 and free["ship_model/used"] == 0.0
    assert based["ship_model/fit/runs"] == 1.0 and based["ekf/ship_model/q_scale"] in (1.0, 0.3, 0.1)
    assert based["ekf/N/r2"] != free["ekf/N/r2"] and "ekf/ship_model/q_scale" not in free
    with pytest.raises(ConfigError, match="only pine lag-study"):
        model.resolve(ekf_cfg(source="train"), kass)
