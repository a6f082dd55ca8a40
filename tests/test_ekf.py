"""EKF (pine.ekf): Jacobian, engines, accuracy on a zigzag, smoother, missing data, R sources, bad input."""

from __future__ import annotations

import io
import math
import sys

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

import pine.ekf.filter as ekf_filter_module
from conftest import group_option
from pine.data import DatasetError
from pine.ekf import EKFConfigError, EKFDivergedError, model, run_ekf
from pine.ekf.filter import PROGRESS_STEPS
from pine.ekf.kernel import NO_CONTROLS, NO_HULL, ekf_filter, filter_arrays, rk4_step, wrap_angle
from pine.metrics import r2_score
from pine.schema import STATE_COLUMNS
from pine.ship import ShipConfigError

NO_C = np.empty(0)  # the controls of one step without the ship model


def ekf_cfg(**over) -> dict:
    cfg = OmegaConf.to_container(group_option("ekf", "default"))
    cfg.update(over)
    return cfg


def simulated(
    ship, sensors: str = "ideal", duration: float = 300.0, maneuver: str = "zigzag_10_10", dt: float = 0.1
):
    from pine.simulator import simulate_dataset

    man = instantiate(group_option("maneuver", maneuver))
    man.duration = duration
    sen = instantiate(group_option("sensors", sensors))
    sim = OmegaConf.to_container(group_option("simulator", "mmg"))
    sim["dt"] = dt
    table, meta, _, _ = simulate_dataset(ship, man, sen, sim)
    return table, meta


@pytest.fixture(scope="module")
def zz_ideal(kass):
    return simulated(kass, "ideal", 400.0)


@pytest.fixture(scope="module")
def zz_realistic(kass):
    return simulated(kass, "realistic", 400.0)


@pytest.mark.parametrize("order", [3, 2])
@pytest.mark.parametrize("x_G", [0.0, 11.2])
def test_discrete_jacobian_matches_finite_differences(order, x_G):
    """F from the RK4 stage chain = central differences of the discrete transition (per column, scaled)."""
    rng = np.random.default_rng(1)
    n = model.n_states(order)
    m, I_zz = 3.0e8, 2.0e12 + 3.0e8 * x_G**2
    scale = np.array(
        [7.0, 0.8, 0.01, 100.0, 100.0, 1.0] + [s * 0.1**j for j in range(order) for s in (2e5, 2e6, 3e7)]
    )
    x = rng.normal(size=n) * scale
    x[0] = 7.0
    dt = 0.7
    work, vwork = np.empty((8, n, n)), np.empty((5, n))
    x1, F = np.empty(n), np.empty((n, n))
    rk4_step(x, dt, m, I_zz, x_G, order, NO_HULL, NO_C, x1, F, work, vwork)
    for j in range(n):
        h = 1e-6 * scale[j]
        xp, xm = x.copy(), x.copy()
        xp[j] += h
        xm[j] -= h
        yp, ym = np.empty(n), np.empty(n)
        rk4_step(xp, dt, m, I_zz, x_G, order, NO_HULL, NO_C, yp, np.empty((n, n)), work, vwork)
        rk4_step(xm, dt, m, I_zz, x_G, order, NO_HULL, NO_C, ym, np.empty((n, n)), work, vwork)
        fd = (yp - ym) / (2 * h)
        # compare in units of each row's scale: |dF| * scale_j / scale_i
        err = np.abs(F[:, j] - fd) * scale[j] / scale
        assert err.max() < 1e-6, (j, err.max())
    assert np.abs(F[0, 6] - 1.0 / m * dt) < 1e-3 * dt / m  # du/dX over one step ~ dt/m
    # the transition itself: RK4 over dt agrees with many small Euler-free RK4 steps (propagation accuracy)
    xs = x.copy()
    for _ in range(100):
        y = np.empty(n)
        rk4_step(xs, dt / 100, m, I_zz, x_G, order, NO_HULL, NO_C, y, np.empty((n, n)), work, vwork)
        xs = y
    assert np.max(np.abs(x1 - xs) / scale) < 1e-9


def test_wrap_angle_half_open_interval():
    assert wrap_angle(math.pi) == pytest.approx(math.pi)
    assert wrap_angle(-math.pi) == pytest.approx(math.pi)
    assert wrap_angle(3 * math.pi + 0.1) == pytest.approx(-math.pi + 0.1)
    assert wrap_angle(-0.2) == pytest.approx(-0.2)
    assert wrap_angle(2 * math.pi - 0.05) == pytest.approx(-0.05)


def test_psi_innovation_is_wrapped(zz_ideal, kass):
    """A heading measurement off by whole turns gives the same innovation (and estimates) as the exact one."""
    table, _ = zz_ideal
    cfg = ekf_cfg()
    z = table[["u", "v", "r", "x", "y", "psi"]].to_numpy()[:300].copy()
    mp = kass.mass_properties()
    outs = []
    for shift in (0.0, 1.0):
        zz = z.copy()
        zz[100::7, 5] += shift * 2 * math.pi * np.where(np.arange(len(zz[100::7])) % 2, 1, -1)
        n = model.n_states(3)
        T = len(zz)
        rs = np.array([1e-3, 1e-3, 1e-5, 1e-2, 1e-2, 1e-4])
        out = filter_arrays(T, n, store_full=False)
        x0 = np.zeros(n)
        x0[:6] = zz[0]
        scale = model.PrimeScale.of(kass)
        P0 = np.diag(model.p0_sigma(cfg, rs, scale) ** 2)
        mass = (mp["m"], mp["I_zz"], mp["x_G"])
        status, _ = ekf_filter(
            zz,
            np.full(T, 0.1),
            x0,
            P0,
            model.q_density(cfg, scale),
            rs,
            mass,
            3,
            NO_HULL,
            NO_CONTROLS,
            True,
            False,
            out,
        )
        assert status == 0
        outs.append(out)
    np.testing.assert_allclose(outs[1].innov, outs[0].innov, rtol=0, atol=1e-9)
    np.testing.assert_allclose(outs[1].xs[:, 6:9], outs[0].xs[:, 6:9], rtol=1e-6, atol=1e-3)


def test_engines_agree(zz_realistic, kass):
    """filterpy reference and the numba kernel: same filter and smoother to 1e-8 relative."""
    table, meta = zz_realistic
    tab = table.iloc[:400].reset_index(drop=True)
    tab.loc[150:154, "r"] = np.nan  # the skipped-update path too
    out = {}
    for engine in ("fast", "filterpy"):
        out[engine] = run_ekf(
            tab,
            kass,
            ekf_cfg(engine=engine, smoother="rts"),
            sensor_sigmas=meta["sensor_sigmas"],
        )
    a, b = out["fast"], out["filterpy"]
    scale = np.max(np.abs(b.x), axis=0)
    assert np.max(np.abs(a.x - b.x) / scale) < 1e-8
    assert np.max(np.abs(a.P_diag - b.P_diag) / np.max(np.abs(b.P_diag), axis=0)) < 1e-8
    assert np.max(np.abs(a.x_smooth - b.x_smooth) / scale) < 1e-8
    assert a.metrics["ekf/skipped_updates"] == b.metrics["ekf/skipped_updates"] == 5
    for k in ("ekf/innovation/nll", "ekf/innovation/nis"):
        assert a.metrics[k] == pytest.approx(b.metrics[k], rel=1e-8)


class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def _chunked_run(monkeypatch, tab, kass, meta, chunk: int, progress_above: int = PROGRESS_STEPS):
    monkeypatch.setattr(ekf_filter_module, "CHUNK_STEPS", chunk)
    monkeypatch.setattr(ekf_filter_module, "PROGRESS_STEPS", progress_above)
    return run_ekf(
        tab, kass, ekf_cfg(smoother="rts"), sensor_sigmas=meta["sensor_sigmas"], keep_filtered=True
    )


def test_chunked_passes_equal_one_call_to_the_bit(zz_realistic, kass, monkeypatch):
    """The fast engine's passes called in chunks (x, P carried; the smoother backwards) give exactly the numbers
    of one kernel call, a missing stretch across a chunk boundary included."""
    table, meta = zz_realistic
    tab = table.iloc[:600].reset_index(drop=True)
    tab.loc[250:254, "u"] = np.nan  # 7 x 36 = 252: a chunk starts inside the stretch
    one = _chunked_run(monkeypatch, tab, kass, meta, chunk=10**9)
    chunked = _chunked_run(monkeypatch, tab, kass, meta, chunk=7)
    for name, a in one.filtered._asdict().items():
        assert np.array_equal(a, getattr(chunked.filtered, name), equal_nan=True), name
    assert np.array_equal(one.x_smooth, chunked.x_smooth) and np.array_equal(
        one.P_diag_smooth, chunked.P_diag_smooth
    )
    assert one.metrics == chunked.metrics and one.metrics["ekf/skipped_updates"] == 5
    # and the one call is the kernel's own single-call filter
    out = filter_arrays(len(tab), one.x.shape[1], store_full=True)
    z = tab[list(STATE_COLUMNS)].to_numpy()
    dts = np.concatenate([[0.0], np.diff(tab["t"].to_numpy())])
    c = model.settings(ekf_cfg(smoother="rts"))
    mass, _ = model.ship_numbers(kass, c["units"])
    P0 = np.diag(one.info["P0_sigma"] ** 2)
    status, _ = ekf_filter(
        z, dts, one.info["x0"], P0, one.q_density, one.r_sigma, mass, 3, NO_HULL, NO_CONTROLS, True, True, out
    )
    assert status == 0 and np.array_equal(out.xs, one.x) and np.array_equal(out.Ps, one.filtered.Ps)


def test_long_pass_draws_a_progress_line_at_a_terminal_only(zz_realistic, kass, monkeypatch):
    table, meta = zz_realistic
    tab = table.iloc[:300].reset_index(drop=True)
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    _chunked_run(monkeypatch, tab, kass, meta, chunk=100, progress_above=299)
    lines = tty.getvalue().split("\n")
    assert lines[0].startswith("\rEKF (300 samples): 100/300") and "\rEKF (300 samples): 300/300" in lines[0]
    # the smoother starts from the filtered last sample: 1 + 100 done after its first call
    assert lines[1].startswith("\rRTS smoother (300 samples): 101/300") and "300/300" in lines[1]
    assert lines[2:] == [""]
    tty.seek(0)
    tty.truncate()
    _chunked_run(monkeypatch, tab, kass, meta, chunk=100, progress_above=300)  # not over the threshold
    assert tty.getvalue() == ""
    log = io.StringIO()  # a log: silent however long the pass
    monkeypatch.setattr(sys, "stderr", log)
    _chunked_run(monkeypatch, tab, kass, meta, chunk=100, progress_above=0)
    assert log.getvalue() == ""


def test_ekf_tracks_truth_and_smoother_improves(zz_ideal, kass):
    """Default (hand-set) Q on an ideal 10/10 zigzag beats the paper's EKF (R^2 0.572 / 0.976 / 0.948); RTS >= EKF."""
    table, meta = zz_ideal
    res = run_ekf(table, kass, ekf_cfg(smoother="rts"), sensor_sigmas=meta["sensor_sigmas"])
    r2 = {f: r2_score(table[f], res.forces[f]) for f in "XYN"}
    r2s = {f: r2_score(table[f], res.smoothed_forces[f]) for f in "XYN"}
    assert r2["X"] > 0.9 and r2["Y"] > 0.976 and r2["N"] > 0.9, r2
    for f in "XYN":
        assert r2s[f] >= r2[f] - 1e-3, (f, r2s, r2)
    assert np.all(res.P_diag_smooth[:, 6:9] <= res.P_diag[:, 6:9] * (1 + 1e-9))
    assert res.metrics["ekf/updates"] == len(table) and res.metrics["ekf/skipped_updates"] == 0
    assert set(res.metrics) >= {"ekf/innovation/nll", "ekf/innovation/nis", "ekf/innovation/u/rms"}
    lab = res.label(table)
    assert {"X_ekf", "Y_ekf", "N_ekf", "X_rts", "Y_rts", "N_rts"} <= set(lab.columns)
    np.testing.assert_array_equal(lab["X_ekf"].to_numpy(), res.forces["X"])
    assert "X_ekf" not in table.columns


def test_initial_forces_from_eq_1_3(zz_ideal, kass):
    """init.method=savgol (the start before init.method=fit): the mean of eq. 1-3 over the first samples."""
    table, meta = zz_ideal
    cfg = ekf_cfg(init={"method": "savgol", "samples": 21})
    res = run_ekf(table.iloc[:50], kass, cfg, sensor_sigmas=meta["sensor_sigmas"])
    x0 = res.info["x0"]
    np.testing.assert_allclose(x0[:6], table[["u", "v", "r", "x", "y", "psi"]].iloc[0].to_numpy())
    from pine.physics import physics_targets

    X, Y, N = physics_targets(
        kass.m,
        kass.I_zz,
        kass.x_G,
        *(table[c].to_numpy()[:21] for c in "uvr"),
        0.1,
        method="savgol",
        window=21,
        order=2,
    )
    assert x0[6:9] == pytest.approx([X.mean(), Y.mean(), N.mean()])
    assert np.all(x0[9:] == 0)


def test_start_up_fit_gives_eq_1_3_forces_and_a_noisy_start_a_larger_force_p0(zz_ideal, kass):
    """init.method=fit: lines through u, v, r over the first samples; eq. 1-3 at their intercepts and slopes
    give x0's forces, and the lines' standard errors a force std that widens P0 (a noisy start is not trusted)."""
    table, meta = zz_ideal
    k = 101
    cfg = ekf_cfg()
    assert cfg["init"]["method"] == "fit" and cfg["init"]["fit_s"] == 10.0  # 101 samples at 10 Hz
    assert model.start_samples(table["t"].to_numpy(), cfg["init"]) == k
    head = table.iloc[:k]
    tau = head["t"].to_numpy() - head["t"].iloc[0]
    (a_u, b_u), (a_v, b_v), (a_r, b_r) = (np.polyfit(tau, head[c].to_numpy(), 1)[::-1] for c in "uvr")
    from pine.physics import forces_from_motion

    expected = forces_from_motion(kass.m, kass.I_zz, kass.x_G, a_u, a_v, a_r, b_u, b_v, b_r)
    clean = run_ekf(table.iloc[:300], kass, cfg, sensor_sigmas=meta["sensor_sigmas"])
    np.testing.assert_allclose(clean.info["x0"][6:9], expected, rtol=1e-6)
    np.testing.assert_allclose(clean.info["x0"][:3], [a_u, a_v, a_r], rtol=1e-9, atol=1e-12)
    rng = np.random.default_rng(0)
    noisy = table.iloc[:300].copy()
    for c, sig in (("u", 0.15), ("v", 0.15), ("r", 2.6e-3)):
        noisy[c] += rng.normal(0.0, sig, len(noisy))
    sigmas = {**meta["sensor_sigmas"], "u": 0.15, "v": 0.15, "r": 2.6e-3}
    loud = run_ekf(noisy, kass, cfg, sensor_sigmas=sigmas)
    p0_cfg = model.p0_sigma(model.settings(cfg), clean.r_sigma, model.PrimeScale.of(kass))[6:9]
    # the force prior: at least the config's, wider for the noisy start, and by its own std
    assert np.all(clean.info["P0_sigma"][6:9] >= p0_cfg)
    assert np.all(loud.info["P0_sigma"][6:9] > clean.info["P0_sigma"][6:9])
    assert loud.info["P0_sigma"][6] > 1.5 * clean.info["P0_sigma"][6]  # X: the config's P0 is the smallest
    # std_factor=0: the config's P0 alone, whatever the start
    off = run_ekf(noisy, kass, ekf_cfg(init={"std_factor": 0.0}), sensor_sigmas=sigmas)
    np.testing.assert_allclose(off.info["P0_sigma"][6:9], p0_cfg)
    with pytest.raises(EKFConfigError, match="ekf.init.method must be one of fit, savgol, central"):
        run_ekf(table.iloc[:300], kass, ekf_cfg(init={"method": "mean"}))


def test_warm_up_rows_are_flagged_until_the_force_std_settles(zz_realistic, kass):
    """EKFResult.valid: false from the start until the force std has settled (ekf.warmup), true after; the
    time it took is warmup_s (and the metric ekf/warmup_s); the labelled table carries it as ekf_valid."""
    table, meta = zz_realistic
    tab = table.iloc[:1200]  # 120 s at 10 Hz
    res = run_ekf(tab, kass, ekf_cfg(), sensor_sigmas=meta["sensor_sigmas"])
    t = tab["t"].to_numpy()
    w = ekf_cfg()["warmup"]
    assert w["window_s"] <= res.warmup_s < 60.0 and res.metrics["ekf/warmup_s"] == res.warmup_s
    np.testing.assert_array_equal(res.valid, t - t[0] >= res.warmup_s - 1e-9)
    # at the first valid row the std of X, Y, N moved less than the ratio over the window; not so a row before
    std = np.sqrt(res.P_diag[:, 6:9])
    i = int(np.argmax(res.valid))
    span = std[(t >= t[i] - w["window_s"]) & (t <= t[i])]
    assert np.all(span.max(axis=0) <= w["ratio"] * span.min(axis=0))
    span = std[(t >= t[i - 1] - w["window_s"]) & (t <= t[i - 1])]
    assert not np.all(span.max(axis=0) <= w["ratio"] * span.min(axis=0))
    np.testing.assert_array_equal(res.label(tab)["ekf_valid"].to_numpy(), res.valid)
    # a rule the covariance cannot meet: nothing valid, warmup_s NaN
    never = run_ekf(tab, kass, ekf_cfg(warmup={"ratio": 1.0 + 1e-12}), sensor_sigmas=meta["sensor_sigmas"])
    assert not never.valid.any() and math.isnan(never.warmup_s)


def test_online_filter_flags_the_warm_up_as_the_batch_does(zz_realistic, kass):
    """OnlineEKF.push_flagged, one sample at a time: the batch run's states and valid flags (false at the start,
    true after); a reset (a gap in the stream) warms up again."""
    from pine.ekf.online import OnlineEKF

    table, meta = zz_realistic
    tab = table.iloc[:700]
    settings = model.resolve(ekf_cfg(), kass, meta["sensor_sigmas"])
    batch = run_ekf(tab, settings)
    stream = OnlineEKF(settings)
    z = tab[list(STATE_COLUMNS)].to_numpy()
    t = tab["t"].to_numpy()
    got = [stream.push_flagged(t[k], z[k]) for k in range(len(t))]
    xs = np.concatenate([x for x, _ in got])
    valid = np.concatenate([v for _, v in got])
    np.testing.assert_array_equal(xs, batch.x)
    np.testing.assert_array_equal(valid, batch.valid)
    assert not valid[0] and valid[-1] and stream.warmup.warmup_s == batch.warmup_s
    stream.reset()
    again = np.concatenate([stream.push_flagged(t[k], z[k])[1] for k in range(200)])
    assert not again.any()  # 20 s after the restart: still warming up


def test_missing_measurements_skip_update(zz_realistic, kass):
    table, meta = zz_realistic
    tab = table.iloc[:1000].copy()
    tab.loc[200:249, "u"] = np.nan
    tab.loc[600, "psi"] = np.nan
    res = run_ekf(tab, kass, ekf_cfg(), sensor_sigmas=meta["sensor_sigmas"])
    assert res.metrics["ekf/skipped_updates"] == 51
    assert res.metrics["ekf/missing_updates"] == 51
    assert np.all(np.isfinite(res.x))
    assert np.isnan(res.innovations[200:250]).all() and np.isfinite(res.innovations[250:600]).all()
    # the covariance grows while predicting only
    assert res.P_diag[249, 0] > res.P_diag[199, 0]


def test_R_sources(zz_realistic, zz_ideal, kass):
    """R.source=auto (default): the dataset's sigmas, else estimated; floored in prime units; recorded."""
    table, meta = zz_realistic
    sig = meta["sensor_sigmas"]
    res = run_ekf(table.iloc[:300], kass, ekf_cfg(), sensor_sigmas=sig)
    np.testing.assert_allclose(res.r_sigma, [sig[c] for c in STATE_COLUMNS])
    assert res.info["R_source"] == "sensors" and res.metrics["ekf/R/source/sensors"] == 1.0
    ideal, imeta = zz_ideal
    res = run_ekf(ideal.iloc[:300], kass, ekf_cfg(), sensor_sigmas=imeta["sensor_sigmas"])
    floor = ekf_cfg()["R"]["floor"]
    unit = model.PrimeScale.of(kass).measured()  # u, v by U0, r by U0/L, x, y by L
    np.testing.assert_allclose(res.r_sigma, [floor[c] * unit[i] for i, c in enumerate(STATE_COLUMNS)])
    est = model.estimate_sigmas(table[list(STATE_COLUMNS)].to_numpy())
    for c in ("u", "v", "x", "y", "psi", "r"):
        assert est[c] == pytest.approx(sig[c], rel=0.05), (c, est[c], sig[c])
    # at 0.5 Hz the signal leaks into low-order differences; the smallest of orders 3-6 stays close
    est = model.estimate_sigmas(table[list(STATE_COLUMNS)].to_numpy()[::20])
    assert all(est[c] == pytest.approx(sig[c], rel=0.15) for c in STATE_COLUMNS), est
    # no sigmas in the file: auto estimates them (never the config's sea-going preset), sensors falls back
    res = run_ekf(table.iloc[:2000], kass, ekf_cfg())
    assert res.info["R_source"] == "data" and res.metrics["ekf/R/source/data"] == 1.0
    assert res.r_sigma[3] == pytest.approx(sig["x"], rel=0.15)
    res = run_ekf(ideal.iloc[:2000], kass, ekf_cfg())  # clean data: the floor
    assert res.r_sigma[3] == pytest.approx(floor["x"] * kass.L)
    res = run_ekf(table.iloc[:300], kass, ekf_cfg(), sensor_sigmas={"x": 2.0, "y": 2.0})
    assert res.info["R_source"] == "sensors+data" and res.r_sigma[3] == 2.0
    cfg = ekf_cfg()
    cfg["R"]["source"] = "sensors"
    res = run_ekf(table.iloc[:300], kass, cfg)
    assert res.info["R_source"].startswith("config") and res.r_sigma[3] == cfg["R"]["sigma"]["x"]
    cfg["R"]["source"] = "preset"
    with pytest.raises(EKFConfigError, match="ekf.R.source must be one of auto, sensors, data, config"):
        run_ekf(table.iloc[:50], kass, cfg)


def test_order_is_configurable(zz_ideal, kass):
    table, meta = zz_ideal
    cfg = ekf_cfg(order=2)
    cfg["Q"] = {**cfg["Q"], "X": [10.0, 100.0], "Y": [100.0, 1000.0], "N": [1e3, 1e4]}
    res = run_ekf(table.iloc[:500], kass, cfg, sensor_sigmas=meta["sensor_sigmas"])
    assert res.x.shape == (500, 12) and res.state_names[-1] == "dN"
    with pytest.raises(EKFConfigError, match=r"ekf.Q.X has 2 value"):
        run_ekf(table.iloc[:50], kass, {**cfg, "order": 3, "P0": ekf_cfg()["P0"]})


@pytest.mark.parametrize(
    "path, value, match",
    [
        (("Q", "X"), [10.0, 10.0, 0.0], r"ekf\.Q\.X\[2\]"),
        (("Q", "r"), -1e-6, r"ekf\.Q\.r must be positive"),
        (("R", "floor", "psi"), 0.0, r"ekf\.R\.floor\.psi"),
        (("R", "sigma", "u"), -0.1, r"ekf\.R\.sigma\.u"),
        (("P0", "N"), [1e7, 0.0, 1e4], r"ekf\.P0\.N\[1\]"),
        (("engine",), "gpu", r"ekf\.engine"),
    ],
)
def test_bad_noise_config_names_the_entry(zz_ideal, kass, path, value, match):
    table, meta = zz_ideal
    cfg = ekf_cfg()
    node = cfg
    for key in path[:-1]:
        node = node[key]
    node[path[-1]] = value
    if path[:2] == ("R", "sigma"):
        cfg["R"]["source"] = "config"  # R.sigma is read only where it is used
    with pytest.raises(EKFConfigError, match=match):
        run_ekf(table.iloc[:50], kass, cfg)
    if path[:2] == ("R", "sigma"):  # the same check on sigmas that come with the dataset
        with pytest.raises(EKFConfigError, match=r"dataset sensor_sigmas\.u"):
            run_ekf(table.iloc[:50], kass, ekf_cfg(), sensor_sigmas={"u": value})


def test_bad_ship_and_data(zz_ideal, kass):
    table, _ = zz_ideal
    mp = kass.mass_properties()
    with pytest.raises(ShipConfigError, match="'I_zz' is missing"):
        run_ekf(table.iloc[:50], {"m": mp["m"], "x_G": 0.0}, ekf_cfg())
    with pytest.raises(ShipConfigError, match="'m' must be positive"):
        run_ekf(table.iloc[:50], {**mp, "m": 0.0}, ekf_cfg())
    # the prime-system noise needs L, d, rho and U0: a mapping without them, or a ship config lacking one
    with pytest.raises(ShipConfigError, match="'L' must be a positive number.*ekf.units=si"):
        run_ekf(table.iloc[:50], mp, ekf_cfg())
    assert run_ekf(table.iloc[:50], mp, ekf_cfg(units="si")).info["prime_scale"] is None
    import dataclasses

    for key, bad_value in (("d", None), ("U0_kn", None), ("rho", 0.0)):
        with pytest.raises(ShipConfigError, match=f"ship config 'kass': '{key}' must be a positive number"):
            run_ekf(table.iloc[:50], dataclasses.replace(kass, **{key: bad_value}), ekf_cfg())
    # a mapping with the scale works too
    mp = {**mp, "L": kass.L, "d": kass.d, "rho": kass.rho, "U0": kass.U0}
    with pytest.raises(DatasetError, match="column 'psi'"):
        run_ekf(table.iloc[:50].drop(columns=["psi"]), mp, ekf_cfg())
    bad = table.iloc[:50].copy()
    bad["psi"] = np.degrees(bad["psi"])
    bad.loc[10, "t"] = bad.loc[9, "t"]
    with pytest.raises(DatasetError, match="column 't', row 10"):
        run_ekf(bad, mp, ekf_cfg())
    bad = table.iloc[:50].copy()
    bad.loc[7, "u"] = np.inf
    with pytest.raises(DatasetError, match="column 'u', row 7"):
        run_ekf(bad, mp, ekf_cfg())
    bad = table.iloc[:50].copy()
    bad.loc[0, "v"] = np.nan
    with pytest.raises(DatasetError, match="row 0"):
        run_ekf(bad, mp, ekf_cfg())


def test_divergence_is_an_error_naming_the_step(zz_ideal, kass):
    table, _ = zz_ideal
    bad = table.iloc[:200].copy()
    bad.loc[120, "u"] = 1e200  # finite, so the contract passes; the filter cannot survive it
    with pytest.raises(EKFDivergedError, match=r"EKF diverged at step 12\d \(t = "):
        run_ekf(bad, kass, ekf_cfg())
