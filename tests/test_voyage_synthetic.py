"""Synthetic voyage: the compiled MMG equations are MMGModel's, the log is consistent with the truth it comes with."""

from __future__ import annotations

import dataclasses
import math

import numba
import numpy as np
import pandas as pd
import pytest

from pine.metrics import r2_score
from pine.physics import forces_from_motion
from pine.simulator import MMGModel
from pine.simulator.mmg import accelerations
from pine.voyage import log_to_states
from pine.voyage.synthetic import simulate_voyage


@numba.njit
def _compiled_accelerations(p, u, v, r, delta, n):
    return accelerations(p, u, v, r, delta, n)


@pytest.mark.parametrize("wake_model", ["yasukawa2015", "exp4"])
def test_compiled_mmg_equations_are_mmg_model(kass, wake_model):
    """The voyage's RK4 loop runs the MMG equations compiled by numba (libm, branches); MMGModel runs them
    in numpy (its own exp, np.where): the same function must give the same accelerations."""
    ship = dataclasses.replace(kass, mmg=dataclasses.replace(kass.mmg, wake_model=wake_model))
    model = MMGModel(ship)
    rng = np.random.default_rng(1)
    for _ in range(20):
        st = (
            rng.uniform(2, 9),
            rng.uniform(-1, 1),
            rng.uniform(-0.01, 0.01),
            rng.uniform(-0.6, 0.6),
            rng.uniform(0.5, 4),
        )
        ref = np.array([float(a) for a in model.accelerations(*st)])
        np.testing.assert_allclose(_compiled_accelerations(model.params, *st), ref, rtol=1e-12, atol=1e-15)


def test_short_voyage_log_matches_truth(kass):
    log, truth, info = simulate_voyage(
        kass,
        duration_s=3600.0,
        start_time="2025-05-17T12:00:00Z",
        speed_kn=12.0,
        gaps=[{"start": "2025-05-17T12:30:00Z", "hours": 0.1}],
    )
    assert info["samples"] == 3601 - 360 and len(log) == len(truth)
    assert list(log.columns) == ["time", "lat", "lon", "sog", "cog", "hdg", "rot"]
    assert log["hdg"].between(0, 360).all() and log["cog"].between(0, 360).all()
    # exact truth: eq. 1-3 from finite differences of the exact states reproduce X, Y, N
    seg = truth.iloc[:1800]
    du, dv, dr = (np.gradient(seg[c].to_numpy(), 1.0) for c in ("u", "v", "r"))
    X, Y, N = forces_from_motion(
        kass.m, kass.I_zz, kass.x_G, seg["u"].to_numpy(), seg["v"].to_numpy(), seg["r"].to_numpy(), du, dv, dr
    )
    assert (
        r2_score(seg["Y"].to_numpy()[5:-5], Y[5:-5]) > 0.99
        and r2_score(seg["N"].to_numpy()[5:-5], N[5:-5]) > 0.99
    )
    # the voyage transform recovers the true states (grid heading: psi in the simulation's UTM grid)
    st = log_to_states(
        log, {"dt": 1.0, "max_gap": 5.0, "min_segment": 60.0, "heading": "grid", "rot": "field"}
    )
    assert st["segment"].nunique() == 2 and len(st) == len(log)
    dpsi = np.angle(
        np.exp(1j * (st["psi"].to_numpy() - truth["psi"].to_numpy()))
    )  # same heading up to whole turns
    assert np.abs(dpsi).max() < math.radians(0.6)
    assert np.abs(st["u"].to_numpy() - truth["u"].to_numpy()).std() < 0.05
    assert np.abs(st["x"].to_numpy() - truth["x"].to_numpy()).max() < 6.0


def test_the_voyage_data_recorder_adds_rudder_and_rpm_and_changes_nothing_else(kass):
    """synthetic.recorder: the log gains the rudder [deg] and rpm a VDR records (rounded, no noise drawn), which
    reach the states as delta [rad] and n [rps]; every other column is the same as without it."""
    args = {"duration_s": 600.0, "start_time": "2025-05-17T12:00:00Z", "speed_kn": 12.0}
    plain, truth, _ = simulate_voyage(kass, **args)
    vdr, _, _ = simulate_voyage(kass, **args, recorder={"enabled": True})
    assert list(vdr.columns) == [*plain.columns, "rudder", "rpm"]
    pd.testing.assert_frame_equal(vdr[list(plain.columns)], plain)
    np.testing.assert_allclose(vdr["rudder"], np.degrees(truth["delta"]), atol=0.05 + 1e-9)
    np.testing.assert_allclose(vdr["rpm"], 60.0 * truth["n"], atol=0.05 + 1e-9)
    st = log_to_states(
        vdr, {"dt": 1.0, "max_gap": 5.0, "min_segment": 60.0, "heading": "grid", "rot": "field"}
    )
    assert {"delta", "n"} <= set(st.columns)
    np.testing.assert_allclose(st["n"], truth["n"], atol=0.001)
    assert np.abs(st["delta"] - truth["delta"]).max() < math.radians(0.06)
