"""The sea-current filter (pine.ekf.current) and its use in the voyage preparation (issue 23)."""

from __future__ import annotations

import numpy as np
import pytest

from pine.config.voyage import CurrentFilter
from pine.ekf.current import body_current, run_current_filter
from pine.schema import KNOT


def _track(psi: np.ndarray, c_north: float, c_east: float, scale: float, seed: int = 0):
    """A ship at 5 m/s through the water on the headings psi (T,) [rad], 1 s apart, in a constant current; the
    log reads (1 + scale) u_water + noise. Returns (t, u over ground, psi, stw)."""
    rng = np.random.default_rng(seed)
    t = np.arange(len(psi), dtype=float)
    u_w = 5.0 + 0.5 * np.sin(t / 400.0)  # speed changes separate the scale from the current
    c_u, _ = body_current(c_north, c_east, psi)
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
    assert res.updates == len(t) and res.rejected == 0


def test_cross_heading_current_stays_at_its_prior_on_a_straight_track():
    cfg = CurrentFilter()
    t, u, psi, stw = _track(np.zeros(1800), c_north=0.3, c_east=0.5, scale=0.0)  # due north: c_E unseen
    res = run_current_filter(t, u, psi, stw, cfg)
    prior = cfg.sigma_kn * KNOT
    assert res.std[-1, 1] == pytest.approx(prior, rel=1e-6)  # the cross-heading component: never seen
    assert abs(res.x[-1, 1]) < 1e-9
    assert res.std[-1, 0] < 0.5 * prior  # the along-heading one is measured (with k, b through the prior)


def test_missing_and_unused_readings_only_predict():
    t, u, psi, stw = _track(np.zeros(100), 0.2, 0.0, 0.0)
    stw[10:20] = np.nan
    use = np.ones(100, bool)
    use[50:] = False
    res = run_current_filter(t, u, psi, stw, CurrentFilter(), use=use)
    assert res.updates == 40
    assert np.all(np.diff(res.std[50:, 0]) >= 0)  # no reading: the current's std grows towards its prior
