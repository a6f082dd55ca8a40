"""Real-time PINE (issue 14): fixed-lag smoother, window models, causality, streaming equals training, uncertainty.

One tiny ``pine lag-study`` (short 10/10 and 20/20 zigzags, realistic sensors, experiment=sim_realtime, lags 0 and
2 s, 100 epochs) runs per module into a real MLflow store; its saved window models are the ones every test streams and perturbs.
"""

from __future__ import annotations

import json
import re

import numpy as np
import pandas as pd
import pytest

from conftest import compose_config, fresh_mlflow, tiny_study
from pine.schema import FORCES, STD, TIMED_STATE_COLUMNS

LAGS = (0.0, 2.0)
pytestmark = pytest.mark.slow  # the module's lag study trains two window models (~20 s of CPU)


@pytest.fixture(scope="module")
def study(tmp_path_factory, mlflow_template):
    from pine.model import PineModel
    from pine.stages.lag_study import run
    from pine.stages.report import reported
    from pine.tradeoff import prepare

    run = reported(run)

    tmp = tmp_path_factory.mktemp("lag_study")
    uri = fresh_mlflow(mlflow_template, tmp)
    cfg = compose_config(
        "lag_study",
        tiny_study(train_s=200, test_s=120, epochs=100, val_every=50)
        + [f"lags_s=[{','.join(f'{v:g}' for v in LAGS)}]", "figures=false", f"tracking.uri={uri}"],
    )
    metrics = run(cfg, tmp / "out")
    models = {lag: PineModel.load(tmp / "out" / "models" / f"lag_{lag:g}") for lag in LAGS}
    return {
        "cfg": cfg,
        "metrics": metrics,
        "out": tmp / "out",
        "models": models,
        "test": prepare(cfg).data.test,
    }


def test_lag_study_scores_every_method_with_coverage(study):
    m, out = study["metrics"], study["out"]
    for key in ("ekf", "rts", "fixed_lag/lag_2", "pine/lag_0", "pine/lag_2"):
        for f in FORCES:
            assert np.isfinite(m[f"{key}/{f}/r2"]) and np.isfinite(m[f"{key}/{f}/nrmse"]), key
            assert 0.0 < m[f"{key}/{f}/cov95"] <= 1.0, key
    # the smoothers: RTS Y R^2 > 0.99, the fixed-lag smoother at 2 s at least as good as the forward EKF; the
    # window models learn (Y R^2 > 0.5 after 100 epochs). Their floors after 300 epochs (Y R^2 > 0.95) are checked
    # by benchmarks/bench_lag_study.py (the full figures: docs/realtime.md)
    # scored past the forward filter's warm-up; the window models train without their in-model filter's warm-up
    # rows (bench_lag_study.py's 300-epoch floor: lag 2 s Y 0.941 where it was 0.958 training on them)
    assert 0 < m["eval/samples"] < m["eval/samples_total"]  # the warm-up rows are not scored
    assert m["rts/Y/r2"] > 0.99 and m["fixed_lag/lag_2/Y/r2"] >= m["ekf/Y/r2"]
    assert m["pine/lag_0/Y/r2"] > 0.5 and m["pine/lag_2/Y/r2"] > 0.5
    text = (out / "tradeoff.md").read_text()
    assert "fixed-lag smoother" in text and "batch (RTS)" in text
    pred = pd.read_parquet(out / "predictions_test.parquet")
    for col in ("X_pine_lag_2", "X_pine_lag_2" + STD, "N_fixed_lag_lag_2" + STD, "Y_ekf" + STD):
        assert col in pred.columns, col
    assert json.loads((out / "metrics.json").read_text())["eval/samples"] > 0
    # the calibration lives in one place: the model's head; the metrics report the same numbers
    for lag in LAGS:
        head = study["models"][lag].uncertainty
        for i, f in enumerate(FORCES):
            assert m[f"pine/lag_{lag:g}/calibration/{f}/band_scale"] == pytest.approx(head.scale[i]), (lag, f)
            assert 0.3 < head.scale[i] < 3.0
            assert (
                m[f"ekf/calibration/{f}/band_scale"] > 0
                and m[f"fixed_lag/lag_2/calibration/{f}/band_scale"] > 0
            )


def test_band_scale_makes_the_nominal_band_cover_95_percent_of_the_calibration_residuals():
    from pine.model.uncertainty import VarianceHead, band_scale

    rng = np.random.default_rng(0)
    state = rng.normal(size=(4000, 2))
    true_std = 1.0 + 2.0 * np.abs(
        state[:, :1]
    )  # the error grows with |state|, heavy-tailed (Student t, 3 dof)
    resid = true_std * rng.standard_t(3, size=(4000, 3))
    c = band_scale(resid, np.ones_like(resid))
    assert np.allclose(np.mean(np.abs(resid) <= 1.959964 * c, axis=0), 0.95, atol=0.002)
    head = VarianceHead.fit(state, resid, np.zeros(3))
    inside = np.abs(resid) <= 1.959964 * head.std(state)
    assert np.allclose(inside.mean(axis=0), 0.95, atol=0.002)
    big = np.abs(state[:, 0]) > 1.0  # heteroscedastic: the band holds where the error is large as well
    assert np.all(inside[big].mean(axis=0) > 0.9)
    back = VarianceHead.from_dict(json.loads(json.dumps(head.to_dict())))
    assert np.allclose(back.std(state), head.std(state))


def test_a_window_model_exports_with_its_window_and_lag(study, tmp_path):
    from pine.deploy.registry import load_model
    from pine.stages import export
    from pine.stages.report import reported

    spec = study["models"][2.0].spec
    cfg = compose_config(
        "export",
        [
            f"source.path={study['out'] / 'models' / 'lag_2'}",
            f"tracking.uri={study['cfg'].tracking.uri}",
            "name=pine-kass-lag2",
            "onnx.enabled=false",
            "verify=false",
        ],
    )
    reported(export.run)(cfg, tmp_path / "exp")
    info = json.loads((tmp_path / "exp" / "export.json").read_text())
    model, deploy, _ = load_model(info["alias_uri"], cfg.tracking)
    assert deploy["trained_on"]["history_window"] == spec.history_samples - 1 > spec.k_lag
    # the calibration travels with the registered model
    assert np.allclose(model.uncertainty.scale, study["models"][2.0].uncertainty.scale)


@pytest.mark.parametrize(
    "states, words",
    [
        ("smoothed", ("zero-phase smoothed", "experiment=sim_realtime")),
        ("water-relative", ("water-relative", "voyage.current=off")),
    ],
)
def test_estimate_refuses_a_model_whose_inputs_a_stream_cannot_give(study, tmp_path, capsys, states, words):
    """Streaming equals training: a pointwise model trained on zero-phase smoothed u, v, r (sim_realistic, an
    offline estimator), or on a voyage's water-relative u, v (the current of an offline filter), is refused by
    pine estimate with one line and exit 2; a window model reads measured over-ground states."""
    from conftest import CONF_DIR
    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.model.fit import input_states
    from pine.runtime import run_stage

    model = study["models"][0.0]
    assert model.info["input_states"] == "measured" and "u_raw" in study["test"].columns
    assert input_states(None, study["test"]) == "smoothed"  # a pointwise spec on the smoothed table
    water = study["test"].drop(columns=["u_raw", "v_raw", "r_raw"]).assign(u_ground=0.0, v_ground=0.0)
    assert input_states(None, water) == "water-relative"  # u, v made water-relative, u_ground kept
    assert input_states(model.spec, water) == "measured"  # a window model's filter reads over ground
    model.info["input_states"] = states
    model.save(tmp_path / "offline")
    model.info["input_states"] = "measured"
    (tmp_path / "in.nmea").write_text("")
    cfg = compose(
        "estimate",
        [
            f"model_uri={tmp_path / 'offline'}",
            "source.kind=file",
            f"source.path={tmp_path / 'in.nmea'}",
            "backend=torch",
            "log_run=false",
            f"tracking.uri=sqlite:///{tmp_path}/m.db",
        ],
        CONF_DIR,
    )
    with pytest.raises(SystemExit) as stop:
        run_stage(stage_named("estimate"), cfg, tmp_path / "run")
    assert stop.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and all(w in err[0] for w in words), err


def test_fixed_lag_smoother_is_filter_at_lag_0_rts_at_full_lag_and_causal(study):
    from pine.ekf import run_ekf
    from pine.ekf.fixed_lag import fixed_lag_smooth
    from pine.ekf.model import settings
    from pine.model.window import measured

    cfg, test = study["cfg"], study["test"]
    ship = study["models"][0.0].spec.mass  # m, I_zz, x_G and the prime scale the filter needs
    z = pd.DataFrame({c: measured(test, c) for c in TIMED_STATE_COLUMNS})
    ekf = {**settings(cfg.ekf), "smoother": "rts"}
    res = run_ekf(z, ship, ekf, keep_filtered=True)
    T, lag = len(z), 20
    fl = fixed_lag_smooth(res, [0, lag, T])
    for f in FORCES:
        scale = np.abs(res.smoothed_forces[f]).max()
        np.testing.assert_allclose(fl[0][f], res.forces[f], rtol=0, atol=1e-9 * scale)
        np.testing.assert_allclose(fl[T][f], res.smoothed_forces[f], rtol=0, atol=1e-7 * scale)
        assert np.all(fl[lag][f + STD] <= fl[0][f + STD] + 1e-9 * scale)  # the future only shrinks P
    k_star = T // 2  # measurements after t* changed: no lag-20 estimate before t* - lag may change
    z2 = z.copy()
    z2.loc[k_star:, "u"] += 0.3
    fl2 = fixed_lag_smooth(run_ekf(z2, ship, ekf, keep_filtered=True), [lag])
    for f in FORCES:
        np.testing.assert_array_equal(fl2[lag][f][: k_star - lag], fl[lag][f][: k_star - lag])
        assert not np.allclose(fl2[lag][f][k_star - lag :], fl[lag][f][k_star - lag :])


@pytest.mark.parametrize("lag", LAGS)
@pytest.mark.parametrize("columns", [("u", "v", "r", "x", "y", "psi"), ("delta",), ("n",)])
def test_window_model_is_causal(study, lag, columns):
    """Change the measurements (the states; the rudder, which its rate also reads; the revolutions) after t*: no
    estimate for a time before t* - lag changes, later ones do. The trained correction of a residual model leaves
    the weights of an input that was constant in training (n in a zigzag) at zero: the weights are jittered, so
    every input reaches the estimate (causality is the window's structure, whatever the weights)."""
    import copy

    import torch

    model, test = copy.deepcopy(study["models"][lag]), study["test"]
    assert {"delta_rate", "n"} <= set(model.spec.inputs)  # the recipe took them from the data
    gen = torch.Generator().manual_seed(0)
    with torch.no_grad():
        for p in model.net.parameters():
            p.add_(0.01 * torch.randn(p.shape, generator=gen))
    t = test["t"].to_numpy(float)
    t_star = t[len(t) // 2]
    changed = test.copy()
    after = changed["t"] >= t_star
    for c in columns:
        col = c + "_raw" if c + "_raw" in changed.columns else c
        level = 0.4 * changed[col].abs().mean()
        spread = changed[col].std() if changed[col].std() > 1e-6 * level else level  # n: constant in a zigzag
        changed.loc[after, col] += 0.05 * spread
    a, b = model.predict(test), model.predict(changed)
    before = t < t_star - lag - 1e-9
    for f in FORCES:
        np.testing.assert_array_equal(a[f][before], b[f][before])
        later = ~before & np.isfinite(a[f])
        assert not np.allclose(a[f][later], b[f][later])
        assert np.isnan(a[f][t > t[-1] - lag + 1e-9]).all()  # their future has not arrived
        assert np.isfinite(a[f + STD][before]).all() and (a[f + STD][before] > 0).all()


def test_window_stream_equals_batch_features_for_every_channel(study):
    from pine.model.window import WindowSpec, WindowStream, measured

    base, test = study["models"][0.0].spec, study["test"].copy()
    test["delta"] = np.radians(10.0) * np.sin(test["t"] / 7.0)
    spec = WindowSpec(
        lag_s=1.0,
        window_s=1.5,
        step_s=0.3,
        inputs=["ekf", "ekf_rates", "delta_rate", "u", "delta"],
        dt=base.dt,
        ekf=base.ekf,
        mass=base.mass,
    )
    batch = spec.features(test)
    stream = WindowStream(spec)
    fed = pd.DataFrame({c: measured(test, c) for c in spec.columns})  # a stream carries the measured values
    got, flags = {}, {}
    for row in fed.to_dict("records"):
        for t_est, feats, valid in stream.push_flagged(row):
            got[round(t_est, 6)], flags[round(t_est, 6)] = feats, valid
    rows = np.isfinite(batch).all(axis=1)
    assert len(got) == rows.sum() == len(test) - spec.k_lag
    t = test["t"].to_numpy(float)
    streamed = np.array([got[round(v, 6)] for v in t[rows]])
    np.testing.assert_allclose(streamed, batch[rows], rtol=1e-9, atol=1e-9)
    # the stream flags the in-model filter's warm-up as the batch does: false at the start, true after
    warm = np.array([flags[round(v, 6)] for v in t[rows]])
    np.testing.assert_array_equal(warm, spec.warm_rows(test)[rows])
    assert not warm[0] and warm[-1]


@pytest.mark.parametrize("lag", LAGS)
def test_nmea_stream_of_the_test_run_equals_batch_and_emits_t_minus_lag_at_t(study, lag):
    from pine.deploy.frame import FrameSpec, log_from_states
    from pine.deploy.pyfunc import predict_frame
    from pine.deploy.streaming import StreamingEstimator
    from pine.ekf.model import start_samples
    from pine.metrics import r2_score
    from pine.model.window import measured
    from pine.voyage.nmea import NmeaAssembler, log_to_nmea

    model, test = study["models"][lag], study["test"].copy()
    # the rudder and the revolutions as RSA and RPM carry them (0.1 deg, 0.1 rev/min)
    test["delta"] = np.radians(np.round(np.degrees(test["delta"]), 1))
    test["n"] = np.round(test["n"] * 60.0, 1) / 60.0
    log = log_from_states(pd.DataFrame({c: measured(test, c) for c in model.spec.columns}))
    assert {"rudder", "rpm"} <= set(log.columns)
    stream = StreamingEstimator(model, FrameSpec(origin="first"), dt=model.spec.dt, backend="torch")
    t0 = log["time"].iloc[0].timestamp()
    emitted = []  # (arrival time of the fix, estimate)
    for fix in NmeaAssembler().feed_many(log_to_nmea(log)):
        for est in stream.push_fix(fix):
            emitted.append((fix.time - t0, est))
    batch = model.predict(test)
    t = test["t"].to_numpy(float)
    k_init = start_samples(t, model.spec.filter_settings["init"]) + model.spec.k_lag
    assert len(emitted) == len(t) - model.spec.k_lag
    for arrival, est in emitted[k_init:]:  # after the filter's initial samples: one estimate per sample
        assert abs(arrival - lag - (est[0] - t0)) < 1e-3
    est_t = np.array([e[0] - t0 for _, e in emitted])
    np.testing.assert_allclose(est_t, t[: len(est_t)], atol=1e-3)
    for i, f in enumerate(FORCES):
        streamed = np.array([e[1 + i] for _, e in emitted])
        assert r2_score(batch[f][: len(streamed)], streamed) > 0.9999, f
        std = np.array([e[4 + i] for _, e in emitted])
        np.testing.assert_allclose(std, batch[f + STD][: len(std)], rtol=0.05)
    # the served model's response (pyfunc, voyage schema): the same estimates, each with its std beside it
    served = predict_frame(model, {"frame": FrameSpec(origin="first").to_dict()}, log)
    assert list(served.columns) == ["row", *FORCES, *(f + STD for f in FORCES), "valid"]
    # the in-model filter's warm-up flagged (valid false), never left out, in the stream and the served model
    flags = np.array([e[-1] for _, e in emitted])
    assert not flags[0] and flags[-1] and flags.dtype == bool
    np.testing.assert_array_equal(served["valid"].to_numpy(), flags[served["row"].to_numpy()])
    rows = served["row"].to_numpy()
    assert len(rows) == np.isfinite(batch["X"]).sum()
    assert served.attrs["dropped"].get("lag", 0) == model.spec.k_lag  # the last rows wait for their future
    for f in FORCES:
        assert r2_score(batch[f][rows], served[f].to_numpy()) > 0.9999, f
        assert np.isfinite(served[f + STD]).all()


def test_estimate_refuses_a_stream_without_a_channel_the_model_reads(study, tmp_path, capsys):
    """A window model that reads the rudder (delta, its rate) and the revolutions is refused, one line and exit 2,
    by a stream that carries no RSA / RPM; a stream that does carry them is estimated."""
    from conftest import CONF_DIR
    from pine.config import compose
    from pine.config.stages import stage_named
    from pine.deploy.frame import log_from_states
    from pine.model.window import measured
    from pine.runtime import run_stage
    from pine.voyage.nmea import log_to_nmea

    model, test = study["models"][0.0], study["test"].iloc[:200]
    model.save(tmp_path / "model")

    def estimate(columns, name):
        log = log_from_states(pd.DataFrame({c: measured(test, c) for c in columns}))
        (tmp_path / f"{name}.nmea").write_text("\n".join(log_to_nmea(log)) + "\n")
        cfg = compose(
            "estimate",
            [
                f"model_uri={tmp_path / 'model'}",
                "source.kind=file",
                f"source.path={tmp_path / name}.nmea",
                "backend=torch",
                "log_run=false",
                f"dt={model.spec.dt}",
                f"output.path={tmp_path / name}.csv",
                f"tracking.uri=sqlite:///{tmp_path}/m.db",
            ],
            CONF_DIR,
        )
        return run_stage(stage_named("estimate"), cfg, tmp_path / name)

    estimate(model.spec.columns, "with")
    assert len(pd.read_csv(tmp_path / "with.csv")) > 100
    capsys.readouterr()
    for columns, lacking in (
        (TIMED_STATE_COLUMNS, ("delta", "n")),
        ((*TIMED_STATE_COLUMNS, "delta"), ("n",)),
    ):
        with pytest.raises(SystemExit) as stop:
            estimate(columns, "without")
        assert stop.value.code == 2
        err = capsys.readouterr().err.strip().splitlines()  # the stream's summary, then the refusal
        refusal = [line for line in err if "[rule channel_missing]" in line]
        named = re.search(r"the model reads \[([^\]]*)\]", err[-1])
        assert refusal == [err[-1]] and sorted(re.findall(r"'(\w+)'", named.group(1))) == list(lacking), err


def test_window_model_config_errors(study):
    from hydra.utils import instantiate

    from pine.config import ConfigError
    from pine.config.model import ModelConfig
    from pine.model.fit import model_spec

    cfg, test = study["cfg"], study["test"]
    ship = instantiate(cfg.ship)
    with pytest.raises(ConfigError, match="model.lag_s=0.05 s must be a non-negative multiple"):
        model_spec(ModelConfig(lag_s=0.05, outputs="standard"), ship, test, cfg.ekf)
    with pytest.raises(ConfigError, match="model.outputs must be standard"):
        model_spec(ModelConfig(lag_s=1.0, outputs="prime"), ship, test, cfg.ekf)
    with pytest.raises(ConfigError, match="window_inputs"):
        model_spec(ModelConfig(lag_s=1.0, outputs="standard", window_inputs=["rpm"]), ship, test, cfg.ekf)
