"""EKF noise that transfers between ships (issue 11): prime-system Q/P0, R from the data, ekf.tune=auto in every
stage that runs the EKF, and a tiny version of benchmarks/bench_cross_ship.py."""

from __future__ import annotations

import dataclasses
import importlib.util
import json
import math

import numpy as np
import pytest
from hydra.utils import instantiate
from omegaconf import OmegaConf

from conftest import ROOT, fresh_mlflow, group_option
from pine.data import read_dataset, write_dataset
from pine.ekf import model, run_ekf
from pine.schema import KNOT, STATE_COLUMNS
from pine.ship import ShipConfigError


def _bench():
    spec = importlib.util.spec_from_file_location(
        "bench_cross_ship", ROOT / "benchmarks" / "bench_cross_ship.py"
    )
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def _simulate(ship, maneuver: str, sensors: str = "ideal", duration: float | None = None):
    from pine.simulator import simulate_dataset

    man = instantiate(group_option("maneuver", maneuver))
    if duration:
        man.duration = duration
    table, meta, _, _ = simulate_dataset(ship, man, instantiate(group_option("sensors", sensors)), {})
    return table, meta


def test_prime_scale_is_the_mmg_prime_system(kvlcc2):
    s = model.PrimeScale.of(kvlcc2)
    U0 = 15.5 * KNOT
    assert (s.L, s.d, s.rho, s.U0) == (320.0, 20.8, 1025.0, pytest.approx(U0))
    assert s.force == pytest.approx(0.5 * 1025.0 * 320.0 * 20.8 * U0**2)
    assert s.moment == pytest.approx(s.force * 320.0) and s.time == pytest.approx(320.0 / U0)
    st = s.states(3)
    np.testing.assert_allclose(st[:6], [U0, U0, U0 / 320.0, 320.0, 320.0, 1.0])
    np.testing.assert_allclose(st[6:9], [s.force, s.force, s.moment])
    np.testing.assert_allclose(st[12:15], np.array([s.force, s.force, s.moment]) / s.time**2)


def test_prime_config_is_the_si_filter_it_converts_to(kass):
    """units=prime is units=si with every Q, P0 and floor entry multiplied by its prime unit: the same filter."""
    table, meta = _simulate(kass, "zigzag_10_10", "realistic", 200.0)
    prime = OmegaConf.to_container(group_option("ekf", "default"))
    scale = model.PrimeScale.of(kass)
    q_si = model.q_density(prime, scale)
    p0_si = model.p0_sigma(prime, np.ones(6), scale)
    si = json.loads(json.dumps(prime))
    si["units"] = "si"
    for i, ch in enumerate(STATE_COLUMNS):
        si["Q"][ch] = float(q_si[i])
        si["R"]["floor"][ch] = prime["R"]["floor"][ch] * float(scale.measured()[i])
    for c, f in enumerate("XYN"):
        si["Q"][f] = [float(q_si[6 + 3 * j + c]) for j in range(3)]
        si["P0"][f] = [float(p0_si[6 + 3 * j + c]) for j in range(3)]
    a = run_ekf(table, kass, prime, sensor_sigmas=meta["sensor_sigmas"])
    b = run_ekf(table, kass.mass_properties(), si, sensor_sigmas=meta["sensor_sigmas"])
    np.testing.assert_allclose(a.x, b.x, rtol=1e-12, atol=0)
    assert a.info["units"] == "prime" and b.info["units"] == "si" and a.info["prime_scale"]["L"] == kass.L
    # the SI densities follow the ship: force / sqrt(L/U0), ~1e-4 of the KASS-proxy's on the 7 m model
    l7 = model.PrimeScale.of(instantiate(group_option("ship", "kvlcc2_l7")))
    ratio = model.q_density(prime, l7)[6] / q_si[6]
    assert ratio == pytest.approx(l7.force / scale.force * math.sqrt(scale.time / l7.time)) and ratio < 1e-4


def test_kvlcc2_csv_without_metadata_with_defaults(kvlcc2, tmp_path, mlflow_template):
    """The issue's case: an independent KVLCC2 20/20 zigzag (clean states, a CSV without its sidecar metadata)
    through `pine ekf` with every default. Before: R from the sea-going preset and Q in KASS-proxy SI units gave
    forward-EKF R^2 X/Y/N 0.926/0.958/0.10 here; measured now 0.9832/0.9999/0.9951."""
    from conftest import compose_config
    from pine.stages import ekf as stage
    from pine.stages.report import reported

    table, _ = _simulate(kvlcc2, "zigzag_20_20")
    path = tmp_path / "kvlcc2_2020.csv"
    write_dataset(table, path, {})
    (tmp_path / "kvlcc2_2020.csv.json").unlink(missing_ok=True)
    assert read_dataset(path)[1] == {}
    uri = fresh_mlflow(mlflow_template, tmp_path)
    cfg = compose_config("ekf", [f"data.path={path}", "ship=kvlcc2", "figure=false", f"tracking.uri={uri}"])
    metrics = reported(stage.run)(cfg, tmp_path / "run")
    r2 = {f: metrics[f"ekf/{f}/r2"] for f in "XYN"}
    assert all(v > 0.97 for v in r2.values()), r2
    assert metrics["ekf/R/source/data"] == 1.0 and "ekf/tune/trials" not in metrics
    _, meta = read_dataset(tmp_path / "run" / "dataset_ekf.parquet")
    assert meta["ekf"]["R_source"] == "data" and meta["ekf"]["units"] == "prime"


def test_a_ship_without_what_the_prime_scale_needs_is_one_line_and_exit_2(kass, compose, tmp_path, capsys):
    """A measured dataset with a ship config that lacks U0 (the simulator is not involved): one line naming the
    key, exit code 2, before any MLflow run (the stage wrapper of every `pine <stage>`)."""
    from pine.config.stages import stage_named
    from pine.runtime import run_stage

    table, _ = _simulate(kass, "zigzag_10_10", duration=30.0)
    write_dataset(table, tmp_path / "run.csv", {})
    cfg = compose(
        "ekf",
        [f"data.path={tmp_path / 'run.csv'}", "ship.U0_kn=null", f"tracking.uri=sqlite:///{tmp_path}/m.db"],
    )
    with pytest.raises(SystemExit) as stop:
        run_stage(stage_named("ekf"), cfg, tmp_path / "run")
    assert stop.value.code == 2 and not (tmp_path / "m.db").exists()
    assert capsys.readouterr().err.strip().splitlines() == [
        "pine ekf: ship config 'kass': 'U0_kn' must be a positive number, got None (ekf.units=prime scales the "
        "EKF noise by the ship's L, d, rho and U0; or set ekf.units=si)"
    ]


def test_ship_configs_for_the_benchmark_compose_and_simulate():
    """The 7 m model and the 29 m small-vessel proxy: their particulars, and a zigzag that reverses."""
    l7 = instantiate(group_option("ship", "kvlcc2_l7"))
    small = instantiate(group_option("ship", "gunnerus"))
    kv = instantiate(group_option("ship", "kvlcc2"))
    assert (l7.L, l7.B, l7.d, l7.m, l7.x_G) == (7.0, 1.27, 0.46, 3270.0, 0.25) and l7.mmg == kv.mmg
    assert small.L == 28.9 and small.mmg == kv.mmg and "ESTIMATED" in small.notes["mass_assumption"]
    # Froude-scaled speed: the model's Froude number is full scale's
    assert l7.U0 / math.sqrt(9.81 * l7.L) == pytest.approx(kv.U0 / math.sqrt(9.81 * kv.L), rel=1e-3)
    from pine.simulator.mmg import MMGModel

    assert 10.0 < MMGModel(l7).self_propulsion_rps() < 14.0  # the model's propeller turns ~12 rps


@pytest.mark.parametrize("ship", ["kvlcc2_l7", "gunnerus"])
def test_cross_ship_tiny_one_default_config(ship):
    """A tiny cross-ship benchmark: 400 s of the 10/10 zigzag, the one default EKF, no per-ship tuning.
    Measured (forward EKF R^2 X/Y/N): KVLCC2 L7 ideal 0.987/0.9995/0.971, Gunnerus-proxy realistic RTS
    0.985/0.9993/0.994 (full 1200 s runs: docs/cross_ship.md)."""
    bench = _bench()
    ideal = bench.ekf_case(ship, "zigzag_10_10", "ideal", ["maneuver.duration=400"])
    assert all(ideal[f"ekf/{f}/r2"] > 0.9 for f in "XYN"), ideal
    realistic = bench.ekf_case(ship, "zigzag_10_10", "realistic", ["maneuver.duration=400"])
    assert all(realistic[f"rts/{f}/r2"] > 0.9 for f in "XYN"), realistic


def test_auto_tune_in_pine_ekf_and_simulation(kass, compose):
    """ekf.tune.mode=auto: a bounded, seeded Optuna study on the innovations; the best is never worse than the
    config (it is the first trial); prepare_simulation tunes once on the training run."""
    from pine.ekf.tune import auto_tune
    from pine.simulated import prepare_simulation

    table, meta = _simulate(kass, "zigzag_10_10", "realistic", 150.0)
    cfg = {**OmegaConf.to_container(group_option("ekf", "default")), "tune": {"mode": "auto", "n_trials": 5}}
    tuned, m = auto_tune(table, kass, cfg, meta["sensor_sigmas"])
    assert m["ekf/tune/trials"] == 5 and m["ekf/tune/best_nll"] <= m["ekf/tune/base_nll"]
    assert tuned["tune"]["mode"] == "off" and tuned["Q"]["u"] == cfg["Q"]["u"]  # only the force chains move
    assert (tuned["Q"] != model.settings(cfg)["Q"]) == (m["ekf/tune/best_nll"] < m["ekf/tune/base_nll"])
    again, m2 = auto_tune(table, kass, cfg, meta["sensor_sigmas"])
    assert again == tuned and m2["ekf/tune/best_nll"] == m["ekf/tune/best_nll"]  # seeded: deterministic
    off, none = auto_tune(table, kass, {**cfg, "tune": {"mode": "off"}})
    assert none == {} and off["Q"] == model.settings(cfg)["Q"]
    with pytest.raises(model.EKFConfigError, match="ekf.tune.mode must be one of off, auto, em"):
        auto_tune(table, kass, {**cfg, "tune": {"mode": "always"}})

    study = compose(
        "simulation",
        [
            "experiment=paper_sim",
            "train_maneuver.duration=150",
            "test_maneuver.duration=100",
            "ekf.tune.mode=auto",
            "ekf.tune.n_trials=3",
        ],
    )
    data = prepare_simulation(study)
    assert data.metrics["ekf/tune/trials"] == 3 and np.isfinite(data.metrics["ekf/test/N/r2"])


def test_auto_tune_at_the_voyage_call_site(compose, tmp_path):
    from pine.voyage.prepare import prepare_voyage

    cfg = compose(
        "voyage",
        [
            f"data.path={tmp_path / 'voyage_log.parquet'}",
            f"data.truth={tmp_path / 'voyage_truth.parquet'}",
            "data.synthetic.duration_h=0.6",
            "data.synthetic.speed_kn=12.0",
            "data.synthetic.gaps=[]",
            "voyage.train.start=2025-05-17T12:02:00Z",
            "voyage.train.end=2025-05-17T12:25:00Z",
            "voyage.test.start=2025-05-17T12:26:00Z",
            "voyage.test.end=2025-05-17T12:35:00Z",
            "ekf.tune.mode=auto",
            "ekf.tune.n_trials=3",
        ],
    )
    data = prepare_voyage(cfg)
    assert data.metrics["ekf/tune/trials"] == 3
    assert data.metrics["ekf/tune/best_nll"] <= data.metrics["ekf/tune/base_nll"]


def test_dataclass_replace_keeps_ship_checks(kass):
    """A ship lacking U0 fails in the EKF with the key named (the stage's exit-2 path), not deep in the kernel."""
    with pytest.raises(ShipConfigError, match="'U0_kn' must be a positive number"):
        model.PrimeScale.of(dataclasses.replace(kass, U0_kn=None))


def test_body_frame_surge_feature_is_the_acceleration_of_g():
    """With history_frame=body the surge feature is du - v r - x_G r^2 (eq. 1 divided by m), so a linear model
    can represent X on a ship with x_G != 0; a model saved without x_G loads with x_G = 0 (the earlier feature)."""
    import pandas as pd

    from pine.model.features import FeatureSpec

    t = np.arange(5) * 0.1
    tab = pd.DataFrame({"t": t, "u": 5.0 + 0.2 * t, "v": 0.3 + 0 * t, "r": 0.02 + 0.01 * t})
    plain = FeatureSpec("no_positions", history=1, history_frame="body").features(tab)
    at_g = FeatureSpec("no_positions", history=1, history_frame="body", x_G=11.2).features(tab)
    r = tab["r"].to_numpy()
    np.testing.assert_allclose(at_g[1:, 3], plain[1:, 3] - 11.2 * r[1:] ** 2)
    np.testing.assert_allclose(at_g[:, [4, 5]], plain[:, [4, 5]])
    old = FeatureSpec(**{k: v for k, v in FeatureSpec(x_G=3.0).to_dict().items() if k != "x_G"})
    assert old.x_G == 0.0 and FeatureSpec(**FeatureSpec(x_G=3.0).to_dict()).x_G == 3.0
