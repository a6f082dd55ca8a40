"""Roofline of the sweeps: the measured matmul rate of this machine, the FLOPs of the workload, and the fraction of
that rate the trainings reach, for one training (5 x 15 tanh) and for the whole paper grid (100 trainings),
packed (pine.model.packed) and unpacked (nn.Sequential + autograd + torch.optim.Adam through PineLightning, the
loop before packing), measured back to back in one run on the paper's data (10/10 zigzag, EKF labels).

    .venv/bin/python benchmarks/bench_sweep.py                 # everything; the unpacked grid is extrapolated
    .venv/bin/python benchmarks/bench_sweep.py --full          # ... the unpacked grid trained in full (~12 min)
    .venv/bin/python benchmarks/bench_sweep.py --epochs 300    # a quick look (figures scale with the epochs)
    .venv/bin/python benchmarks/bench_sweep.py --variants      # packing variants: torch.func vmap, dense block-diagonal, tiles
    .venv/bin/python benchmarks/bench_sweep.py --threads 2     # packed trainings on 2 Python threads (trainer.pack_threads)

FLOPs count the products of each network's own weights (forward, weight gradients, input gradients but of the
first layer; validation forwards included), not activations or biases, and not the zeros that packing computes.
The matmul rate is torch.mm of 1024 x 1024 float32 on one thread (and on the threads used, if more).
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

import torch

ROOT = Path(__file__).resolve().parents[1]
GRID = [
    (d, w, a)
    for d in (1, 2, 3, 4, 5)
    for w in (3, 6, 9, 12, 15)
    for a in ("linear", "tanh", "relu", "sigmoid")
]


def mm_rate(threads: int, n: int = 1024, seconds: float = 2.0) -> float:
    """Best GFLOP/s of torch.mm (n x n float32) over repeated one-second rounds."""
    torch.set_num_threads(threads)
    a, b = torch.randn(n, n), torch.randn(n, n)
    torch.mm(a, b)
    best, t_end = 0.0, time.perf_counter() + seconds
    while time.perf_counter() < t_end:
        t0, reps = time.perf_counter(), 0
        while time.perf_counter() - t0 < 0.25:
            torch.mm(a, b)
            reps += 1
        best = max(best, 2 * n**3 * reps / (time.perf_counter() - t0) / 1e9)
    torch.set_num_threads(1)
    return best


def workload_flops(cells, n_in: int, n: int, n_val: int, epochs: int, val_every: int) -> float:
    from pine.model.packed import mlp_flops

    total = 0.0
    for depth, width, _ in cells:
        shapes = [(width, n_in)] + [(width, width)] * (depth - 1) + [(3, width)] if depth else [(3, n_in)]
        forward_val = 2.0 * n_val * sum(o * i for o, i in shapes)
        total += epochs * mlp_flops(shapes, n) + -(-epochs // val_every) * forward_val
    return total


def cell_cfg(base, cell, engine: str, epochs: int, val_every: int, threads: int = 1, history_every: int = 1):
    from omegaconf import OmegaConf

    depth, width, act = cell
    trainer = {"epochs": epochs, "val_every": val_every, "engine": engine, "pack_threads": threads}
    return OmegaConf.merge(
        base,
        {
            "model": {"hidden_layers": depth, "width": width, "activation": act},
            "trainer": {**trainer, "history_every": history_every},
        },
    )


def report(label: str, wall: float, flops: float, rate: float, note: str = "") -> None:
    achieved = flops / wall / 1e9
    print(
        f"  {label:<34} {wall:9.1f} s  {flops / 1e12:7.3f} TFLOP  {achieved:6.1f} GFLOP/s  "
        f"{100 * achieved / rate:5.1f} % of mm  {note}"
    )


def variants(data, epochs: int = 30) -> None:
    """ms per epoch of one depth-3 group of the grid (20 networks) packed three ways."""
    from pine.model.network import build_network
    from pine.model.packed import Member, PackedMLP

    x, F_phys, F_ekf = data
    n_in = x.shape[1]
    cells = [(3, w, a) for w in (3, 6, 9, 12, 15) for a in ("linear", "tanh", "relu", "sigmoid")]
    acts = {"linear": lambda z: z, "tanh": torch.tanh, "relu": torch.relu, "sigmoid": torch.sigmoid}

    def timed(step) -> float:
        step()
        t0 = time.perf_counter()
        for _ in range(epochs):
            step()
        return 1e3 * (time.perf_counter() - t0) / epochs

    def loss_of(F):  # (K, n, 3) -> sum over networks of L_d + L_p
        return (((F - F_phys) ** 2).sum(-1).mean(-1) + ((F - F_ekf) ** 2).sum(-1).mean(-1)).sum()

    # (a) torch.func: stack_module_state + vmap over functional_call, one vmap per activation, widths padded
    # to 15 with masked weights
    from torch.func import functional_call, stack_module_state, vmap

    groups = []
    for act in acts:
        nets, masks = [], []
        for _, w, a in cells:
            if a != act:
                continue
            torch.manual_seed(0)
            net = build_network(n_in, 3, 15, act)
            m = {k: torch.zeros_like(v) for k, v in net.named_parameters()}
            for k, v in m.items():
                if v.dim() == 2:
                    v[: (3 if k.startswith("6") else w), : (n_in if k.startswith("0") else w)] = 1
                else:
                    v[: (3 if k.startswith("6") else w)] = 1
            with torch.no_grad():
                for k, p in net.named_parameters():
                    p.mul_(m[k])
            nets.append(net)
            masks.append(m)
        params, buffers = stack_module_state(nets)
        mask = {k: torch.stack([m[k] for m in masks]) for k in params}
        template = nets[0]
        groups.append((template, params, buffers, mask))
    opt = torch.optim.Adam([p for _, params, _, _ in groups for p in params.values()], lr=1e-3)

    def vmap_step():
        opt.zero_grad()
        total = 0.0
        for template, params, buffers, mask in groups:
            masked = {k: v * mask[k] for k, v in params.items()}
            F = vmap(lambda p, b, net=template: functional_call(net, (p, b), (x,)))(masked, buffers)
            total = total + loss_of(F)
        total.backward()
        opt.step()

    # (b) dense block diagonal: all 20 networks in one (180 x 180) matrix per layer, masked, autograd
    widths = [w for _, w, _ in cells]
    R = sum(widths)
    offs = [sum(widths[:i]) for i in range(len(widths))]
    block = torch.zeros(R, R)
    out_mask = torch.zeros(3 * len(cells), R)
    for k, (o, w) in enumerate(zip(offs, widths)):
        block[o : o + w, o : o + w] = 1
        out_mask[3 * k : 3 * k + 3, o : o + w] = 1
    Ws = [torch.randn(R, n_in) * 0.3, torch.randn(R, R) * 0.1 * block, torch.randn(R, R) * 0.1 * block]
    Wo = torch.randn(3 * len(cells), R) * 0.1 * out_mask
    bs = [torch.zeros(R) for _ in range(3)] + [torch.zeros(3 * len(cells))]
    dense = [*Ws, Wo, *bs]
    for p in dense:
        p.requires_grad_(True)
    opt_d = torch.optim.Adam(dense, lr=1e-3)
    act_masks = {a: torch.zeros(R) for a in acts}  # per-network activation masks over the stacked units
    for k, (o, w) in enumerate(zip(offs, widths)):
        act_masks[cells[k][2]][o : o + w] = 1

    def dense_step():
        opt_d.zero_grad()
        h = x
        for layer in range(3):
            W = Ws[layer] if layer == 0 else Ws[layer] * block
            z = h @ W.t() + bs[layer]
            h = sum(act_masks[a] * f(z) for a, f in acts.items())
        F = (h @ (Wo * out_mask).t() + bs[3]).view(-1, len(cells), 3).transpose(0, 1)
        loss_of(F).backward()
        opt_d.step()

    # (c) pine.model.packed: tiles of at most 16 units, feature-major, manual backpropagation, flat Adam
    members = []
    for _, w, a in cells:
        torch.manual_seed(0)
        members.append(Member.from_net(build_network(n_in, 3, w, a), 1.0, 1.0, 1e-3, True))
    pack = PackedMLP(members, n_in)
    pack.bind(x, F_phys, F_ekf)

    print(
        f"packing variants: the depth-3 group of the paper grid (20 networks, widths 3..15 x 4 activations), {epochs} epochs"
    )
    for label, step in (
        ("torch.func vmap (padded to 15)", vmap_step),
        ("dense block-diagonal + act. masks", dense_step),
        ("pine.model.packed tiles", pack.epoch),
    ):
        print(f"  {label:<34} {timed(step):8.2f} ms/epoch")


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--epochs", type=int, default=3000)
    ap.add_argument(
        "--full", action="store_true", help="train the unpacked grid in full instead of extrapolating"
    )
    ap.add_argument(
        "--sample", type=int, default=300, help="epochs per cell of the extrapolated unpacked grid"
    )
    ap.add_argument("--threads", type=int, default=1, help="trainer.pack_threads of the packed grid")
    ap.add_argument("--variants", action="store_true", help="only the packing variants")
    args = ap.parse_args()
    os.environ.setdefault("MLFLOW_DISABLE_TELEMETRY", "true")
    torch.set_num_threads(1)
    import logging

    logging.getLogger("pine").setLevel(logging.WARNING)
    from pine.config import compose
    from pine.model import train_model
    from pine.model.fit import fit_setup, training_tensors
    from pine.model.fit_pack import train_models
    from pine.simulated import prepare_simulation

    base = compose("simulation", ["experiment=paper_sim", "figures=false", "log_models=false"])
    t0 = time.perf_counter()
    data = prepare_simulation(base)
    st = fit_setup(data.train, data.val, data.ship, base.model, base.loss, base.trainer, base.physics)
    batch, _ = training_tensors(st.tr, st.va, st.norm)
    n, n_in, n_val = batch[0].shape[0], batch[0].shape[1], len(data.val)
    print(
        f"bench_sweep: {n} training / {n_val} validation samples, {n_in} features, data in {time.perf_counter() - t0:.1f} s"
    )
    print(
        f"  machine: {os.cpu_count()} CPUs, torch {torch.__version__}, load average {os.getloadavg()[0]:.2f} (1 min)"
    )
    if args.variants:
        variants(batch)
        return 0
    rate1 = mm_rate(1)
    print(f"  torch.mm 1024^3 float32: {rate1:.1f} GFLOP/s on 1 thread", end="")
    rate = rate1
    if args.threads > 1:
        rate = mm_rate(args.threads)
        print(f", {rate:.1f} GFLOP/s on {args.threads} threads", end="")
    print()
    E, V = args.epochs, int(base.trainer.val_every)

    print(f"one training: 5 x 15 tanh, {E} epochs, validation every {V} (the simulation study's training)")
    one = [(5, 15, "tanh")]
    f_one = workload_flops(one, n_in, n, n_val, E, V)
    walls = {}
    for engine in ("autograd", "auto"):
        t = time.perf_counter()
        train_model(cell_cfg(base, one[0], engine, E, V), data, log_to_mlflow=False)
        walls[engine] = time.perf_counter() - t
    report("unpacked (autograd, PineLightning)", walls["autograd"], f_one, rate1)
    report(
        "packed engine (pack of one)",
        walls["auto"],
        f_one,
        rate1,
        f"{walls['autograd'] / walls['auto']:.2f}x faster",
    )

    VG, HG = 500, 10  # the paper grid's validation / report epochs; train/* recorded as `pine search` does
    print(f"paper grid: {len(GRID)} trainings x {E} epochs, validation every {VG}")
    f_grid = workload_flops(GRID, n_in, n, n_val, E, VG)
    t = time.perf_counter()
    for start in range(0, len(GRID), 25):  # packs of 25 cells, as search.pack_size=auto
        cfgs = [cell_cfg(base, c, "auto", E, VG, args.threads, HG) for c in GRID[start : start + 25]]
        results = train_models(cfgs, data)
        assert not any(isinstance(r, BaseException) for r in results), results
    packed_wall = time.perf_counter() - t
    if args.full:
        t = time.perf_counter()
        for c in GRID:
            train_model(cell_cfg(base, c, "autograd", E, VG, 1, HG), data, log_to_mlflow=False)
        unpacked_wall, note = time.perf_counter() - t, "trained in full"
    else:  # every cell for --sample epochs, scaled to E (the loop's cost per epoch is constant)
        S = min(args.sample, E)
        t = time.perf_counter()
        for c in GRID:
            train_model(cell_cfg(base, c, "autograd", S, min(VG, S), 1, HG), data, log_to_mlflow=False)
        unpacked_wall, note = (time.perf_counter() - t) * E / S, f"extrapolated from {S} epochs per cell"
    report("unpacked, one by one (autograd)", unpacked_wall, f_grid, rate1, note)
    report(
        f"packed, 4 packs of 25 ({args.threads} thread{'s' if args.threads > 1 else ''})",
        packed_wall,
        f_grid,
        rate,
        f"{unpacked_wall / packed_wall:.1f}x faster",
    )
    print(f"  load average after: {os.getloadavg()[0]:.2f} (1 min)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
