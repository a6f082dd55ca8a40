"""pine identify from several runs: the runs are stacked without anything crossing their seam, each run's end is
held out for the choice of the regularisation, and the identifiability report flags what the data cannot tell."""

from __future__ import annotations

import numpy as np
import pytest
from hydra.utils import instantiate

from pine.config import load_option, typed
from pine.config.identify import IdentifyConfig
from pine.identify import identify, labelled_runs
from pine.identify.identifiability import dependence, warning
from pine.identify.regressors import regressors
from pine.schema import FORCES
from pine.simulator import simulate_dataset


def _run(ship, maneuver: str, duration: float = 300.0):
    man = instantiate(load_option("maneuver", maneuver))
    man.duration = duration
    sensors = instantiate(load_option("sensors", "ideal"))
    table, _, _, _ = simulate_dataset(ship, man, sensors, {"dt": 0.5})
    return table


@pytest.fixture(scope="module")
def two_runs(kass):
    """The 10/10 and the -10/-10 of the KASS-proxy, 300 s each at 2 Hz, exact forces."""
    return [(_run(kass, "zigzag_10_10"), "zz10"), (_run(kass, "zigzag_m10_m10"), "zzm10")]


def _cfg(**keys) -> IdentifyConfig:
    return typed(IdentifyConfig, {"labels": "truth", "bootstrap": 20, "lambdas": [1e-6, 1e-3], **keys})


def test_stacked_runs_have_each_runs_own_columns_and_hold_out_each_runs_end(kass, two_runs):
    """No column of the regression crosses the seam: stacked, they are each run's own columns side by side."""
    data = labelled_runs(two_runs, "truth", 10.0)
    (a0, a1), (b0, b1) = data.bounds
    assert a0 == 0 and a1 == b0 and b1 == len(data.arrays[0])
    prior = {**vars(kass.require_mmg())}
    stacked = regressors(kass, prior, *data.arrays[:6], dict(zip(FORCES, data.arrays[6:])))
    for (table, source), (lo, hi) in zip(two_runs, data.bounds):
        own = labelled_runs([(table, source)], "truth", 10.0)
        alone = regressors(kass, prior, *own.arrays[:6], dict(zip(FORCES, own.arrays[6:])))
        np.testing.assert_array_equal(stacked.y[:, lo:hi], alone.y)
        for name, col in alone.columns.items():
            np.testing.assert_array_equal(stacked.columns[name][:, lo:hi], col)
    train, val = data.split(0.25)
    assert set(train).isdisjoint(val) and len(train) + len(val) == b1
    for lo, hi in data.bounds:  # each run's own last quarter is held out
        held = val[(val >= lo) & (val < hi)]
        assert held.min() == lo + round((hi - lo) * 0.75) and held.max() == hi - 1


def test_identify_from_two_runs_uses_both(kass, two_runs):
    one = identify(two_runs[0][0], kass, _cfg(), "zz10")
    both = identify(two_runs, kass, _cfg())
    assert both.metrics["fit/runs"] == 2.0 and one.metrics["fit/runs"] == 1.0
    assert both.metrics["fit/samples"] > 1.9 * one.metrics["fit/samples"]
    assert both.coefficients != one.coefficients
    for f in FORCES:
        assert both.metrics[f"fit/{f}/r2"] > 0.99


def test_semi_empirical_rudder_holds_the_rudder_model_at_the_prior(kass, two_runs):
    fitted = identify(two_runs, kass, _cfg(bootstrap=0))
    fixed = identify(two_runs, kass, _cfg(bootstrap=0, rudder="semi_empirical"))
    status = fixed.table.set_index("name").status
    assert (status[["f_alpha", "t_R", "x_R", "gamma_R_plus", "l_R"]] == "held").all()
    assert status["Y_v"] == "identified" and status["w_P0"] == "identified"
    assert fitted.table.set_index("name").status["f_alpha"] == "identified"


def test_the_identifiability_report_flags_a_coefficient_made_collinear_on_purpose(kass, two_runs):
    """A run whose yaw rate is a fixed multiple of its sway velocity cannot separate Y_v from Y_r."""
    table = two_runs[0][0]
    collinear = table.copy()
    for suffix in ("", "_true"):
        collinear["r" + suffix] = 0.01 * collinear["v" + suffix]
    cfg = _cfg(free=["hull"], inflow=[], bootstrap=30)
    sound = identify(table, kass, cfg).identifiability
    broken = identify(collinear, kass, cfg).identifiability
    assert not {"Y_v", "Y_r"} & set(sound.undetermined())
    assert {"Y_v", "Y_r"} <= set(broken.undetermined())
    assert broken.condition_number > 1e3 * sound.condition_number
    assert sound.correlation.shape == (len(sound.table), len(sound.table))
    share = sound.table.set_index("parameter").data_share
    assert ((share >= 0) & (share <= 1)).all() and share["Y_v"] > 0.5


def test_the_warning_names_what_a_prediction_depends_on(kass, two_runs):
    """A 10/10 leaves the hull's cubic terms collinear (small drift and yaw rate); the turning prediction depends
    on them and the warning names exactly those; a 20/20 among the training runs separates them (a turning circle
    does not: one steady turn holds v / r fixed)."""
    zigzag = two_runs[0][0]
    turning = _run(kass, "turning_35", 300.0)
    res = identify(zigzag, kass, _cfg(bootstrap=0))
    report = res.identifiability
    weak = set(report.undetermined())
    assert weak
    arrays = labelled_runs([(turning, "tc")], "truth", 10.0).arrays
    depends = dependence(res.coefficients, list(report.table.parameter), kass, *arrays[:6])
    assert {"N_vvr", "N_vrr"} <= set(depends)  # the turn's large drift and yaw rate need the cubic terms
    line = warning(report, depends, "turning_35")
    assert line is not None and "turning_35" in line and line.count("\n") == 0
    named = {p for p in report.table.parameter if f"{p} (" in line}
    assert named and named == weak & set(depends)
    assert warning(report, {}, "turning_35") is None
    hull = _cfg(bootstrap=0, free=["hull"], inflow=[])
    alone = identify(zigzag, kass, hull).identifiability
    zz20 = _run(kass, "zigzag_20_20", 300.0)
    both = identify([(zigzag, "zz"), (zz20, "zz20")], kass, hull).identifiability
    assert {"Y_vvr", "N_vrr"} <= set(alone.undetermined())
    assert both.undetermined() == [] and both.condition_number < 0.1 * alone.condition_number
