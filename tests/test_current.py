"""The sea-current filter (pine.ekf.current) and its use in the voyage preparation (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest
from test_voyage_prepare import _short_voyage

from pine.config.voyage import CurrentFilter
from pine.ekf.current import run_current_filter
from pine.schema import KNOT
from pine.voyage.frames import earth_to_body


def _track(psi: np.ndarray, c_north: float, c_east: float, scale: float, seed: int = 0):
    """A ship at 5 m/s through the water on the headings psi (T,) [rad], 1 s apart, in a constant current; the
    log reads (1 + scale) u_water + noise. Returns (t, u over ground, psi, stw)."""
    rng = np.random.default_rng(seed)
    t = np.arange(len(psi), dtype=float)
    u_w = 5.0 + 0.5 * np.sin(t / 400.0)  # speed changes separate the scale from the current
    c_u, _ = earth_to_body(c_north, c_east, psi)
    u_g = u_w + c_u
    stw = (1.0 + scale) * u_w + 0.05 * KNOT * rng.standard_normal(len(t))
    return t, u_g, psi, stw


def test_recovers_a_constant_current_and_the_log_scale_on_a_track_with_heading_changes():
    t = np.arange(3600.0)
    # legs of 200 s on 0, 120, 240 deg: a zigzag symmetric about one course would leave the current along it
    # inseparable from the log offset (both legs see it alike)
    psi = np.radians(120.0) * (np.floor(t / 200.0) % 3)
    t, u, psi, stw = _track(psi, c_north=0.4, c_east=-0.3, scale=0.03)
    res = run_current_filter(t, u, psi, stw, CurrentFilter())
    last = res.x[-600:].mean(axis=0)
    assert last[0] == pytest.approx(0.4, abs=0.05) and last[1] == pytest.approx(-0.3, abs=0.05)
    assert last[2] == pytest.approx(0.03, abs=0.01)
    assert res.std[-1, 0] < 0.1 and res.std[-1, 1] < 0.1  # from the prior 0.51 m/s
    assert res.updates == len(t) // CurrentFilter().average_s and res.rejected == 0  # one per block
    # the forward estimate steps at each block's update; the RTS-smoothed one PINE's inputs use is continuous
    step = lambda x: np.abs(np.diff(x[600:, :2], axis=0)).max()  # noqa: E731
    assert step(res.x) < 0.2 * step(res.x_filtered)


def test_cross_heading_current_stays_at_its_prior_on_a_straight_track():
    cfg = CurrentFilter()
    t, u, psi, stw = _track(np.zeros(1800), c_north=0.3, c_east=0.5, scale=0.0)  # due north: c_E unseen
    res = run_current_filter(t, u, psi, stw, cfg)
    prior = cfg.sigma_kn * KNOT
    assert res.std[-1, 1] == pytest.approx(prior, rel=0.02)  # the cross-heading component: never seen
    assert abs(res.x[-1, 1]) < 1e-9
    assert res.std[-1, 0] < 0.5 * prior  # the along-heading one is measured (with k, b through the prior)


def test_missing_and_unused_readings_only_predict():
    t, u, psi, stw = _track(np.zeros(100), 0.2, 0.0, 0.0)
    stw[10:20] = np.nan
    use = np.ones(100, bool)
    use[50:] = False
    res = run_current_filter(t, u, psi, stw, CurrentFilter(average_s=0.0), use=use)  # every sample
    assert res.updates == 40
    assert np.all(np.diff(res.std[50:, 0]) >= 0)  # no reading: the current's std grows towards its prior


def _short_current_voyage(tmp_path, *extra: str) -> list[str]:
    """data=synthetic_current as a 1.5 h scenario sailed into tmp_path, ranges in it (test_voyage_prepare's)."""
    return ["data=synthetic_current", *_short_voyage(tmp_path), *extra]


def test_water_relative_inputs_with_stw_and_over_ground_labels(compose, tmp_path):
    from pine.voyage.prepare import prepare_voyage

    data = prepare_voyage(compose("voyage", _short_current_voyage(tmp_path)))
    assert data.metrics["current/estimated"] == 1.0
    lab = (
        data.train_lab
    )  # smoothed as PINE sees it, then the current taken off (at the heading smoothed like r)
    c_u, c_v = earth_to_body(lab["c_north"], lab["c_east"], lab["psi"])
    np.testing.assert_allclose(lab["u_ground"] - lab["u"], c_u, atol=0.03)
    np.testing.assert_allclose(lab["v_ground"] - lab["v"], c_v, atol=0.03)
    assert (lab["u_ground"] - lab["u"]).abs().mean() > 0.1  # the current is 0.2-0.7 m/s here
    assert not lab["X_ekf"].isna().any()  # the labels: the over-ground EKF's
    for col in ("c_north", "c_east", "c_north_std", "log_scale", "c_north_true"):
        assert col in data.train.columns
    assert np.isfinite(data.metrics["current/rmse_after_10min_ms"])
    assert any("forces from water-relative velocities" in n for n in data.notes)


def test_no_stw_keeps_the_over_ground_velocities_and_current_on_is_refused(compose, tmp_path):
    from pine.errors import VoyageInputError
    from pine.voyage.prepare import prepare_voyage

    no_log = _short_current_voyage(tmp_path, "data.synthetic.log.enabled=false")
    data = prepare_voyage(compose("voyage", no_log))
    assert "stw" not in data.states and not {"c_north", "u_water", "u_ground"} & set(data.train.columns)
    assert any("over-ground velocities (no STW in the log)" in n for n in data.notes)
    with pytest.raises(VoyageInputError) as err:
        prepare_voyage(compose("voyage", [*no_log, "voyage.current=on"]))
    msg = str(err.value)
    assert "\n" not in msg and str(tmp_path / "voyage_log.parquet") in msg and "voyage.current=on" in msg


def test_real_log_with_stw_reports_a_finite_current_with_its_figure(
    compose, tracking_overrides, shared_voyage, tmp_path
):
    """The canboat NMEA 2000 figure-8 (a DST810 speed log, PGN 128259): the current is estimated, finite and
    under 3 m/s, with its std; current.png and the note are written."""
    from pine.stages.voyage import run_voyage

    log = shared_voyage / "canboat_furuno-130842-figure8-fast.raw"
    cfg = compose("voyage", [*tracking_overrides, "data=auto", f"data.path={log}", "trainer.epochs=20"])
    res = run_voyage(cfg, tmp_path / "run")
    m = res.metrics
    assert m["current/estimated"] == 1.0 and m["current/updates"] >= 3  # 6 min in 120 s blocks
    assert np.isfinite(m["current/speed_max_ms"]) and m["current/speed_max_ms"] < 3.0
    assert 0 < m["current/c_north_std_final_ms"] < CurrentFilter().sigma_kn * KNOT
    assert "current.png" in res.figures
    assert "forces from water-relative velocities" in res.texts["voyage_notes.txt"]


def test_the_drift_reading_resolves_the_cross_heading_current_on_a_straight_leg():
    """One heading for an hour: STW sees the current along it only. With the drift reading (the over-ground
    sway on a steady leg is the cross-heading current) the cross component is found; without it its std stays
    at the prior."""
    psi = np.full(3600, np.radians(30.0))
    t, u, psi, stw = _track(psi, c_north=0.4, c_east=-0.3, scale=0.0)
    _, c_v = earth_to_body(0.4, -0.3, psi)
    v = c_v + 0.02 * np.random.default_rng(5).standard_normal(len(t))  # no sway through the water
    r = np.zeros(len(t))
    prior = CurrentFilter().sigma_kn * KNOT
    alone = run_current_filter(t, u, psi, stw, CurrentFilter())
    both = run_current_filter(t, u, psi, stw, CurrentFilter(), v=v, r=r)
    cross = lambda res: earth_to_body(res.x[-1, 0], res.x[-1, 1], psi[-1])[1]  # noqa: E731
    assert cross(both) == pytest.approx(c_v[-1], abs=0.02)
    assert abs(cross(alone) - c_v[-1]) > 0.1
    # the std of the cross component (the last filtered covariance): near the prior alone, small with the drift
    h = np.array([-np.sin(psi[-1]), np.cos(psi[-1]), 0.0, 0.0])
    std_cross = lambda res: float(np.sqrt(h @ res.P @ h))  # noqa: E731
    assert std_cross(alone) > 0.8 * prior and std_cross(both) < 0.1 * prior, (
        std_cross(alone),
        std_cross(both),
    )
    # a turning block gives no drift reading: r above the steady limit everywhere = STW alone
    turning = run_current_filter(t, u, psi, stw, CurrentFilter(), v=v, r=np.full(len(t), 0.01))
    np.testing.assert_allclose(turning.x, alone.x)


def test_filters_read_the_over_ground_velocities_of_a_water_relative_piece():
    """water_relative makes PINE's u, v water-relative; a filter's kinematics (the window model's in-model EKF,
    the lag study's classical estimators) must still read the measured over-ground ones, smoothed table or not."""
    import pandas as pd

    from pine.model.window import measured
    from pine.voyage.current import water_relative

    rng = np.random.default_rng(2)
    n = 50
    piece = pd.DataFrame(
        {
            "u": 5.0 + rng.normal(0, 0.1, n),
            "v": rng.normal(0, 0.1, n),
            "psi": np.linspace(0.0, 1.0, n),
            "c_north": np.full(n, 0.3),
            "c_east": np.full(n, -0.2),
            "u_water": np.zeros(n),  # marks a piece with the current (overwritten)
        }
    )
    plain = water_relative(piece)
    assert not np.allclose(plain["u"], piece["u"])  # PINE's u is water-relative
    smoothed = piece.assign(u_raw=piece["u"] + 0.05, v_raw=piece["v"] - 0.05)
    both = water_relative(smoothed)
    for c in ("u", "v"):
        np.testing.assert_allclose(measured(plain, c), piece[c])
        np.testing.assert_allclose(measured(both, c), smoothed[c + "_raw"])
