"""The neural variant of pine identify (F = -M_A a + f(u, v, r, delta, n)): its float64 simulator form equals the
trained network, its Python integrator equals the compiled MMG one, it learns a run's forces, and it is a
simulator model (saved, loaded, refused outside its revolutions)."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest
import torch
from hydra.utils import instantiate

from pine.config import typed
from pine.config.identify import IdentifyConfig
from pine.errors import ConfigError
from pine.identify.neural import fit_neural
from pine.identify.predict import _rk4_python, predict_history
from pine.simulated import read_or_simulate
from pine.simulator import simulate_dataset
from pine.simulator.mmg import MMGModel
from pine.simulator.neural import NeuralHydrodynamics, StructuredForces


@pytest.fixture(scope="module")
def run_and_fit():
    """(cfg, ship, table, fit): a 400 s 10/10 zigzag of the KASS-proxy at 2 Hz with exact forces, and a short
    training (400 epochs) of the structured model on it."""
    from conftest import compose_config

    cfg = compose_config("identify", ["maneuver.duration=400", "simulator.dt=0.5"])
    ship = instantiate(cfg.ship)
    table, _, _ = read_or_simulate(cfg, ship, None, cfg.maneuver)
    icfg = typed(IdentifyConfig, {"labels": "truth", "neural": {"enabled": True, "epochs": 1500}})
    return cfg, ship, table, fit_neural(table, ship, icfg, 0.1, 1.0)


def test_the_simulator_form_equals_the_trained_network(run_and_fit):
    _, ship, table, fit = run_and_fit
    rng = np.random.default_rng(0)
    u, v, r = ship.U0 * rng.uniform(0.5, 1.1, 50), rng.normal(0, 0.3, 50), rng.normal(0, 0.01, 50)
    delta, n = rng.uniform(-0.6, 0.6, 50), np.full(50, float(table["n"].iloc[0]))
    a = rng.normal(0, 0.01, (50, 3))
    base = fit.hydro.baseline
    x = np.column_stack([u, v, r, delta, n, a])
    with torch.no_grad():  # the network's total force, with the MMG baseline of the prior it corrects
        F_net = fit.net(torch.as_tensor(np.column_stack([x, _baseline(base, u, v, r, delta, n)]))).numpy()
    F_sim = fit.hydro.f(u, v, r, delta, n) - fit.net.added_mass.detach().double().numpy() * a
    assert np.allclose(F_sim, F_net, rtol=1e-4, atol=1e-4 * np.abs(F_net).max(0))


def _baseline(model, u, v, r, delta, n):
    from pine.simulator.neural import baseline_forces

    return baseline_forces(model, u, v, r, delta, n)


def _untrained(ship, activation, baseline, seed=0):
    """(net, hydro): an untrained 2 x 8 structured model of ``ship`` with random weights and output statistics."""
    torch.manual_seed(seed)
    rng = np.random.default_rng(seed)
    c = {"rho": ship.rho, "L": ship.L, "d": ship.d, "U0": ship.U0, "n_ref": 2.0, "U_floor": 0.1}
    net = StructuredForces(
        c, [1e5, 1e6, 1e9], rng.normal(0, 0.1, 5), rng.uniform(0.5, 2, 5), rng.normal(0, 1e-3, 3),
        rng.uniform(1e-3, 1e-2, 3), 2, 8, activation,
    )  # fmt: skip
    info = {"n_range_rps": [2.0, 2.0], "U_range_m_s": [0.5 * ship.U0, ship.U0]}
    return net, NeuralHydrodynamics(net, ship, info, MMGModel(ship) if baseline else None)


@pytest.mark.parametrize("activation", ["tanh", "relu", "sigmoid"])
@pytest.mark.parametrize("baseline", [True, False])
def test_the_numpy_form_equals_the_network_for_every_activation(run_and_fit, activation, baseline):
    _, ship, _, _ = run_and_fit
    net, hydro = _untrained(ship, activation, baseline)
    rng = np.random.default_rng(1)
    u, v, r = ship.U0 * rng.uniform(0.3, 1.1, 40), rng.normal(0, 0.5, 40), rng.normal(0, 0.02, 40)
    delta, n = rng.uniform(-0.6, 0.6, 40), rng.uniform(1.5, 2.5, 40)
    with torch.no_grad():
        F = net.f(*(torch.as_tensor(a, dtype=torch.float32) for a in (u, v, r, delta, n))).double().numpy()
    if baseline:
        F = F + _baseline(MMGModel(ship), u, v, r, delta, n)
    assert np.allclose(hydro.f(u, v, r, delta, n), F, rtol=1e-4, atol=1e-5 * np.abs(F).max(0))


def test_with_no_correction_it_is_the_mmg_it_corrects(run_and_fit):
    """A zero network over the ship's own MMG, with the MMG's added masses: the simulator's accelerations are the
    MMG's (the mass-matrix solve of the module docstring against pine.simulator.mmg)."""
    _, ship, _, _ = run_and_fit
    mmg = MMGModel(ship)
    net, _ = _untrained(ship, "tanh", True)
    with torch.no_grad():
        (
            net.mlp[-1].weight.zero_(),
            net.mlp[-1].bias.zero_(),
            net.linear.weight.zero_(),
            net.prime_mean.zero_(),
        )
        net.added_mass0.copy_(torch.tensor([mmg.m_x, mmg.m_y, mmg.J_z]))
    hydro = NeuralHydrodynamics(net, ship, {"n_range_rps": [2.0, 2.0], "U_range_m_s": [1.0, 9.0]}, mmg)
    rng = np.random.default_rng(2)
    args = (ship.U0 * rng.uniform(0.5, 1.0, 30), rng.normal(0, 0.3, 30), rng.normal(0, 0.01, 30))
    args += (rng.uniform(-0.6, 0.6, 30), np.full(30, mmg.self_propulsion_rps()))
    for got, want in zip(hydro.accelerations(*args), mmg.accelerations(*args)):
        assert np.allclose(got, want, rtol=1e-5, atol=1e-9)


def test_the_python_integrator_is_the_compiled_one(run_and_fit):
    """predict_with's RK4 (any model) and predict_history's numba RK4 (the MMG) give one trajectory."""
    _, ship, table, _ = run_and_fit
    model = MMGModel(ship)
    t = table["t"].to_numpy()[:200]
    delta, n = table["delta"].to_numpy()[:200], table["n"].to_numpy()[:200]
    s0 = np.array([ship.U0, 0.0, 0.0, 0.0, 0.0, 0.0])
    out = np.full((200, 6), np.nan)
    assert _rk4_python(model.state_derivative, t, delta, n, s0, 0.2, out) == 200
    ref = predict_history(model.params, pd.DataFrame({"t": t, "delta": delta, "n": n}), s0, 0.2).table
    assert np.allclose(out, ref[["u", "v", "r", "x", "y", "psi"]].to_numpy(), rtol=1e-10, atol=1e-9)


def test_it_learns_the_run_and_keeps_the_added_masses_at_their_prior(run_and_fit):
    _, _, _, fit = run_and_fit
    for f in ("X", "Y", "N"):
        assert fit.metrics[f"fit/train/{f}/r2"] > 0.95, fit.metrics
    for k in ("m_x", "m_y", "J_z"):  # one maneuver does not move them away from the prior
        assert 0.8 < fit.metrics[f"added_mass/{k}_over_prior"] < 1.25


def test_it_is_a_simulator_model(run_and_fit, tmp_path):
    from conftest import compose_config

    cfg, ship, table, fit = run_and_fit
    path = fit.net.save(tmp_path / "neural_model", fit.info)
    loaded = NeuralHydrodynamics.load(path, ship)
    args = (ship.U0, 0.1, 0.002, 0.1, float(table["n"].iloc[0]))
    assert np.allclose(loaded.accelerations(*args), fit.hydro.accelerations(*args), rtol=1e-12)
    sim = compose_config("simulate", [f"simulator.hydrodynamics={path}", "simulator.dt=0.5"])
    maneuver = instantiate({**sim.maneuver, "duration": 60.0})
    out, meta, _, _ = simulate_dataset(ship, maneuver, instantiate(sim.sensors), sim.simulator)
    assert np.isfinite(out[["u", "v", "r", "X", "Y", "N"]].to_numpy()).all()
    assert meta["hydrodynamics"] == str(path) and meta["n_rps"] == pytest.approx(table["n"].iloc[0])
    with pytest.raises(ConfigError, match=r"simulator.n_rps=4: the neural model was trained on"):
        simulate_dataset(ship, maneuver, instantiate(sim.sensors), {**sim.simulator, "n_rps": 4.0})
    with pytest.raises(ConfigError, match="not a neural hydrodynamic model"):
        NeuralHydrodynamics.load(tmp_path, ship)
    other = instantiate(compose_config("simulate", ["ship=kvlcc2"]).ship)
    with pytest.raises(
        ConfigError, match=r"trained for ship 'kass'; ship 'kvlcc2' differs in L .*use ship=kass"
    ):
        NeuralHydrodynamics.load(path, other)
    (path / "neural_hydrodynamics.json").write_text('{"constants": ')  # a truncated file
    with pytest.raises(ConfigError, match=r"does not load \(JSONDecodeError"):
        NeuralHydrodynamics.load(path, ship)
