"""Packed training (pine.model.packed): networks trained as one computation follow their own training alone."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from pine.model.network import build_network
from pine.model.packed import AdamSettings, Member, PackedMLP, mlp_structure

N_IN = 6
# (hidden layers, width, activation, lr, lambda_d, lambda_p): mixed depths, widths, activations, learning
# rates and loss weights, one network without labels (lambda_d = 0) and a linear model without hidden layers
NETS = [
    (5, 15, "tanh", 1e-3, 1.0, 1.0),
    (2, 3, "relu", 3e-3, 0.5, 2.0),
    (3, 9, "sigmoid", 1e-3, 1.0, 1.0),
    (1, 6, "linear", 2e-3, 0.0, 1.0),
    (3, 6, "tanh", 1e-3, 1.0, 1.0),
    (3, 3, "tanh", 5e-3, 2.0, 0.5),
    (3, 4, "relu", 1e-3, 1.0, 1.0),
    (0, 1, "linear", 1e-3, 1.0, 1.0),
]


@pytest.fixture(scope="module")
def data():
    g = torch.Generator().manual_seed(0)
    x = torch.randn(700, N_IN, generator=g)
    F_phys = torch.tanh(x[:, :3] * 1.5) + 0.3 * x[:, 3:] ** 2
    F_ekf = F_phys + 0.1 * torch.randn(700, 3, generator=g)
    return x, F_phys, F_ekf


def nets():
    out = []
    for i, (layers, width, act, *_) in enumerate(NETS):
        torch.manual_seed(i)
        out.append(build_network(N_IN, layers, width, act))
    return out


def alone(net, spec, data, epochs, **adam):
    """The reference: nn.Sequential + autograd + torch.optim.Adam on L = lambda_d L_d + lambda_p L_p."""
    x, F_phys, F_ekf = data
    _, _, _, lr, lambda_d, lambda_p = spec
    net = copy.deepcopy(net)
    opt = torch.optim.Adam(net.parameters(), lr=lr, **adam)
    losses = []
    for _ in range(epochs):
        opt.zero_grad()
        F = net(x)
        L_p = ((F - F_phys) ** 2).sum(1).mean()
        L_d = ((F - F_ekf) ** 2).sum(1).mean() if lambda_d > 0 else torch.zeros(())
        loss = lambda_d * L_d + lambda_p * L_p
        loss.backward()
        opt.step()
        losses.append([float(loss), float(L_d), float(L_p)])
    return net, losses


def relative(a: list[torch.Tensor], b: list[torch.Tensor]) -> float:
    num = sum(float(((x - y) ** 2).sum()) for x, y in zip(a, b))
    return (num / sum(float((y**2).sum()) for y in b)) ** 0.5


def weights(net) -> list[torch.Tensor]:
    return [t for lin in mlp_structure(net)[0] for t in (lin.weight.detach(), lin.bias.detach())]


def packed_weights(pack: PackedMLP, i: int) -> list[torch.Tensor]:
    return [t for W, b in pack.member(i).layers for t in (W, b)]


def members(networks):
    return [Member.from_net(n, s[4], s[5], s[3], True) for n, s in zip(networks, NETS)]


@pytest.mark.parametrize("tile_rows", [1, 16])
def test_a_pack_trains_each_network_as_alone(data, tile_rows):
    """Mixed widths, depths and activations, per-network lr and loss weights, with and without shared tiles: after
    60 epochs every network's weights agree with its own autograd training to 1e-5 (relative), and so do the
    losses the pack reports (asked for every third epoch: the other epochs skip them)."""
    epochs = 60
    networks = nets()
    pack = PackedMLP(members(networks), N_IN, tile_rows=tile_rows)
    assert tile_rows == 1 or any(len(t.members) > 1 for t in pack.tiles)  # some networks share a tile
    pack.bind(*data)
    steps = [pack.epoch(losses=e % 3 == 0) for e in range(epochs)]
    assert all((s is None) == (e % 3 != 0) for e, s in enumerate(steps))
    losses = torch.stack(steps[::3])  # (epochs / 3, K, 3)
    for i, (net, spec) in enumerate(zip(networks, NETS)):
        ref, ref_losses = alone(net, spec, data, epochs)
        assert relative(packed_weights(pack, i), weights(ref)) < 1e-5, spec
        np.testing.assert_allclose(
            losses[:, i].numpy(), ref_losses[::3], rtol=1e-5, atol=1e-7, err_msg=str(spec)
        )
        x = data[0]
        np.testing.assert_allclose(pack.predict(x)[i].numpy(), ref(x).detach().numpy(), rtol=1e-4, atol=1e-5)


def test_a_pack_on_two_threads_trains_as_on_one(data):
    """trainer.pack_threads: the tiles split into two lanes run by two Python threads; the same updates."""
    one, two = PackedMLP(members(nets()), N_IN), PackedMLP(members(nets()), N_IN)
    one.bind(*data)
    two.bind(*data, threads=2)
    assert len(two._lanes) == 2
    for _ in range(20):
        np.testing.assert_allclose(two.epoch().numpy(), one.epoch().numpy(), rtol=1e-6, atol=1e-9)
    for i in range(len(NETS)):
        assert relative(packed_weights(two, i), packed_weights(one, i)) < 1e-6


def test_adam_weight_decay_and_betas_as_torch(data):
    adam = dict(betas=(0.8, 0.99), eps=1e-6, weight_decay=1e-2)
    networks = nets()[:3]
    pack = PackedMLP(members(networks), N_IN, AdamSettings(**adam))
    pack.bind(*data)
    for _ in range(40):
        pack.epoch()
    for i, (net, spec) in enumerate(zip(networks, NETS)):
        ref, _ = alone(net, spec, data, 40, **adam)
        assert relative(packed_weights(pack, i), weights(ref)) < 1e-5


def test_a_network_leaves_the_pack_with_its_parameters_and_adam_state(data):
    """After 30 epochs two networks leave; the others go on for 30 more and still equal their 60 epochs alone;
    one that left resumes from its state in a pack of its own and equals its 60 epochs alone too."""
    networks = nets()
    pack = PackedMLP(members(networks), N_IN)
    pack.bind(*data)
    for _ in range(30):
        pack.epoch()
    left = pack.member(1)
    rest = pack.without([1, 4])
    assert rest.K == len(NETS) - 2 and rest.step == 30
    rest.bind(*data)
    solo = PackedMLP([left], N_IN, step=pack.step)
    solo.bind(*data)
    for _ in range(30):
        rest.epoch()
        solo.epoch()
    remaining = [i for i in range(len(NETS)) if i not in (1, 4)]
    for pos, i in enumerate(remaining):
        ref, _ = alone(networks[i], NETS[i], data, 60)
        assert relative(packed_weights(rest, pos), weights(ref)) < 1e-5, NETS[i]
    ref, _ = alone(networks[1], NETS[1], data, 60)
    assert relative(packed_weights(solo, 0), weights(ref)) < 1e-5


def test_only_plain_mlps_and_adam_are_packable():
    from functools import partial

    from pine.model.packed import adam_settings

    assert mlp_structure(build_network(N_IN, 2, 4, "tanh"))[1] == "tanh"
    assert mlp_structure(build_network(N_IN, 2, 4, "tanh", skip=True)) is None
    assert (
        mlp_structure(torch.nn.Sequential(torch.nn.Linear(6, 4), torch.nn.GELU(), torch.nn.Linear(4, 3)))
        is None
    )
    assert adam_settings(partial(torch.optim.Adam, lr=0.01)) == (0.01, AdamSettings())
    assert adam_settings(partial(torch.optim.Adam, lr=0.01, amsgrad=True)) is None
    assert adam_settings(partial(torch.optim.SGD, lr=0.01)) is None


@pytest.fixture(scope="module")
def tiny(request):
    from conftest import compose_config, tiny_study
    from pine.simulated import prepare_simulation

    cfg = compose_config(
        "simulation", tiny_study(150, 60, epochs=60, val_every=20, figures="false", log_models="false")
    )
    return cfg, prepare_simulation(cfg)


def test_train_models_equals_train_model_per_config(tiny):
    """pine.model.fit_pack.train_models on the configs of several trials: each result equals that config's own
    train_model (weights to 1e-5, the same metric names and epochs); a network that cannot be packed (skip)
    trains alone; a callback that raises stops its own network only."""
    import optuna

    from pine.model import train_model
    from pine.model.fit_pack import train_models

    cfg, data = tiny
    trials = [
        {"model": {"hidden_layers": 3, "width": 9, "activation": "tanh"}},
        {"model": {"hidden_layers": 1, "width": 3, "activation": "relu"}, "loss": {"lambda_d": 0.0}},
        {
            "model": {"hidden_layers": 2, "width": 6, "activation": "sigmoid"},
            "trainer": {"optimizer": {"lr": 0.01}},
        },
        {"model": {"hidden_layers": 2, "width": 6, "activation": "tanh", "skip": True}},
        {"model": {"hidden_layers": 2, "width": 3, "activation": "tanh"}, "seed": 7},
    ]
    cfgs = [OmegaConf.merge(cfg, t) for t in trials]
    seen = []

    def prune_at_40(epoch, metrics):
        seen.append(epoch)
        if epoch == 40:
            raise optuna.TrialPruned("pruned at 40")

    callbacks = [[], [], [prune_at_40], [], []]
    results = train_models(cfgs, data, callbacks=callbacks)
    assert isinstance(results[2], optuna.TrialPruned) and seen == [20, 40]
    for i in (0, 1, 3, 4):
        ref = train_model(cfgs[i], data, log_to_mlflow=False)
        got = results[i]
        assert relative(weights_of(got), weights_of(ref)) < 1e-5, trials[i]
        assert sorted(got.history) == sorted(ref.history) and got.history["val/loss"][-1][0] == 60
        assert got.metrics["val/nrmse_mean"] == pytest.approx(ref.metrics["val/nrmse_mean"], rel=1e-5)
        assert got.model.info == ref.model.info
    assert results[1].metrics["val/loss_d"] == 0.0  # no L_d without lambda_d, as alone


def weights_of(result) -> list[torch.Tensor]:
    return [p.detach() for p in result.model.net.parameters()]


def test_fit_pine_trains_a_plain_mlp_as_a_pack_of_one_and_autograd_on_request(tiny):
    from pine.model import train_model

    cfg, data = tiny
    fast = train_model(cfg, data, log_to_mlflow=False)
    slow = train_model(OmegaConf.merge(cfg, {"trainer": {"engine": "autograd"}}), data, log_to_mlflow=False)
    assert relative(weights_of(fast), weights_of(slow)) < 1e-5
    assert sorted(fast.history) == sorted(slow.history)
    assert [e for e, _ in fast.history["train/loss"]] == [e for e, _ in slow.history["train/loss"]]
    for key in ("val/loss", "val/nrmse_mean", "train/loss"):
        assert fast.metrics[key] == pytest.approx(slow.metrics[key], rel=1e-5), key
