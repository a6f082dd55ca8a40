"""Packed training: K fully connected PINE networks trained as one computation, each as if alone.

Every trial of a sweep is a tiny MLP (at most 5 x 15) trained full batch on the same ~9,000 samples. Trained one
by one through autograd, its time goes to per-operation overhead and to matrix products too thin for the BLAS
kernels. :class:`PackedMLP` trains networks side by side on the shared inputs:

- **Feature-major layout.** Activations are (units, samples), so a layer is ``W @ H`` with the samples as the
  long GEMM dimension: about 3.5x the rate of the (samples, units) layout of ``nn.Linear`` at width 15 on one
  core (``benchmarks/bench_sweep.py``).
- **Biases inside the GEMM.** Each activation buffer ends with a row of ones: ``[W | b] @ [H; 1]`` adds the bias,
  and the weight gradient ``dZ @ [H; 1]^T`` holds the bias gradient in its last column.
- **Tiles.** Networks of equal depth are stacked into tiles of at most ``tile_rows`` hidden units (one network
  wider than that is a tile of its own). A tile's hidden and output weights are block diagonal: the gradient of
  the off-diagonal blocks is masked to zero, so they stay zero and the networks never mix. Small networks then
  share one product.
- **One tile at a time.** Forward, loss and backward run tile after tile on scratch buffers that stay in cache
  (a member's gradient needs only its own loss); the weight gradients land in one flat buffer.
- **Manual backpropagation** of the MLP and of L = lambda_d L_d + lambda_p L_p (eq. 13-15, per network), and
  **Adam** as torch.optim.Adam computes it (per-network learning rate) on one flat buffer of all parameters: an
  optimizer step is a handful of elementwise operations for the whole pack.

A network's arithmetic depends only on its own parameters and the shared data, so its trajectory equals its
training alone up to float rounding (tested against ``nn.Sequential`` + autograd + torch.optim.Adam). A network
can leave the pack (:meth:`PackedMLP.without`) with its parameters and Adam state, e.g. when its trial is pruned.

:class:`PackedLightning` is the Lightning module of a pack (one Lightning step = the epochs up to the next
validation) and :func:`train_packed` runs it; ``pine.model.fit`` trains every packable network through it (a
pack of one), ``pine.model.fit_pack.train_models`` many at once. Networks that are not plain MLPs
(:func:`mlp_structure`) or optimizers other than Adam (:func:`adam_settings`) train through
:class:`pine.model.module.PineLightning` as before.
"""

from __future__ import annotations

import functools
import itertools
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import lightning as L
import torch
from torch import nn

from pine.model.module import fit_lightning, validation_metrics

ACTIVATIONS = ("linear", "tanh", "relu", "sigmoid")
_MODULE_ACT = {nn.Identity: "linear", nn.Tanh: "tanh", nn.ReLU: "relu", nn.Sigmoid: "sigmoid"}
# Hidden units per tile: 16 measured fastest of {1, 8, 16, 32} on the paper grid (benchmarks/bench_sweep.py)
DEFAULT_TILE_ROWS = 16


def mlp_structure(net: nn.Module) -> tuple[list[nn.Linear], str] | None:
    """(linear layers, activation) of a plain MLP ``Sequential(Linear, act, ..., Linear)`` with one activation
    kind (what ``pine.model.network.build_network`` makes without ``skip``); None for any other module."""
    if not isinstance(net, nn.Sequential):
        return None
    mods = list(net)
    if len(mods) % 2 != 1:
        return None
    linears, acts = mods[0::2], mods[1::2]
    if not all(type(m) is nn.Linear and m.bias is not None for m in linears):
        return None
    kinds = {_MODULE_ACT.get(type(a)) for a in acts}
    if None in kinds or len(kinds) > 1 or int(linears[-1].out_features) != 3:
        return None
    return list(linears), (kinds.pop() if kinds else "linear")


@dataclass(frozen=True)
class AdamSettings:
    """The Adam hyperparameters a pack shares (the learning rate is per network)."""

    betas: tuple[float, float] = (0.9, 0.999)
    eps: float = 1e-8
    weight_decay: float = 0.0


def adam_settings(optimizer_factory) -> tuple[float, AdamSettings] | None:
    """(lr, settings) when ``optimizer_factory`` (the ``trainer.optimizer`` partial) is torch.optim.Adam without
    amsgrad, decoupled decay or maximize; None otherwise (such a training is not packable)."""
    if not isinstance(optimizer_factory, functools.partial) or optimizer_factory.func is not torch.optim.Adam:
        return None
    kw = dict(optimizer_factory.keywords)
    if optimizer_factory.args or any(
        kw.pop(k, False) for k in ("amsgrad", "maximize", "decoupled_weight_decay")
    ):
        return None
    for k in ("foreach", "fused", "differentiable", "capturable"):  # implementation choices, same arithmetic
        kw.pop(k, None)
    lr = float(kw.pop("lr", 1e-3))
    betas = tuple(float(b) for b in kw.pop("betas", (0.9, 0.999)))
    settings = AdamSettings(betas, float(kw.pop("eps", 1e-8)), float(kw.pop("weight_decay", 0.0)))
    return (lr, settings) if not kw else None


@dataclass
class Member:
    """One network of a pack: ``layers`` [(W (out, in), b (out,)), ...] (hidden layers, then the output layer),
    its activation, loss weights, learning rate, whether it has EKF labels (L_d; without, L_d is reported 0) and
    optionally its Adam state ``exp_avg``, ``exp_avg_sq`` (shaped like ``layers``)."""

    layers: list[tuple[torch.Tensor, torch.Tensor]]
    activation: str
    lambda_d: float
    lambda_p: float
    lr: float
    labels: bool
    exp_avg: list[tuple[torch.Tensor, torch.Tensor]] | None = None
    exp_avg_sq: list[tuple[torch.Tensor, torch.Tensor]] | None = None

    @property
    def depth(self) -> int:
        return len(self.layers) - 1

    @property
    def width(self) -> int:
        return int(self.layers[0][0].shape[0]) if self.depth else 0

    @classmethod
    def from_net(cls, net: nn.Module, lambda_d: float, lambda_p: float, lr: float, labels: bool) -> Member:
        structure = mlp_structure(net)
        if structure is None:
            raise ValueError(f"{type(net).__name__} is not a plain MLP; it cannot be packed")
        linears, act = structure
        layers = [(m.weight.detach().clone().float(), m.bias.detach().clone().float()) for m in linears]
        return cls(layers, act, float(lambda_d), float(lambda_p), float(lr), bool(labels and lambda_d > 0))


@dataclass
class _Tile:
    """Networks of one depth whose hidden units are stacked: pack positions, widths, activations, and the runs
    (activation, first row, end row) of non-linear units."""

    depth: int
    members: list[int] = field(default_factory=list)
    widths: list[int] = field(default_factory=list)
    acts: list[str] = field(default_factory=list)
    runs: list[tuple[str, int, int]] = field(default_factory=list)

    @property
    def rows(self) -> int:
        return sum(self.widths)


def _tiles(members: Sequence[Member], tile_rows: int) -> list[_Tile]:
    """Greedy tiling: equal depth, sorted by (depth, activation, width), each tile filled up to ``tile_rows``."""
    order = sorted(
        range(len(members)),
        key=lambda i: (-members[i].depth, ACTIVATIONS.index(members[i].activation), members[i].width, i),
    )
    tiles: list[_Tile] = []
    for i in order:
        m = members[i]
        t = tiles[-1] if tiles else None
        if t is None or t.depth != m.depth or not m.depth or t.rows + m.width > tile_rows:
            t = _Tile(m.depth)
            tiles.append(t)
        t.members.append(i)
        t.widths.append(m.width)
        t.acts.append(m.activation)
    for t in tiles:
        r = 0
        for w, a in zip(t.widths, t.acts):
            if a != "linear":
                if t.runs and t.runs[-1][0] == a and t.runs[-1][2] == r:
                    t.runs[-1] = (a, t.runs[-1][1], r + w)
                else:
                    t.runs.append((a, r, r + w))
            r += w
    return tiles


_FORWARD = {"tanh": torch.Tensor.tanh_, "sigmoid": torch.Tensor.sigmoid_, "relu": torch.Tensor.relu_}
_BACKWARD = {
    "tanh": lambda g, y: torch.ops.aten.tanh_backward.grad_input(g, y, grad_input=g),
    "sigmoid": lambda g, y: torch.ops.aten.sigmoid_backward.grad_input(g, y, grad_input=g),
    "relu": lambda g, y: torch.ops.aten.threshold_backward.grad_input(g, y, 0.0, grad_input=g),
}  # g <- g * act'(z), from the activation's output y, in place


def _ones_buffer(rows: int, n: int) -> torch.Tensor:
    """(rows + 1, n) float32 whose last row is ones (the bias input of the next layer)."""
    buf = torch.empty(rows + 1, n)
    buf[rows].fill_(1.0)
    return buf


def _balance(costs: Sequence[float], lanes: int) -> list[list[int]]:
    """Indices of ``costs`` split into ``lanes`` groups of nearly equal total (largest first, to the lightest)."""
    groups: list[list[int]] = [[] for _ in range(lanes)]
    totals = [0.0] * lanes
    for i in sorted(range(len(costs)), key=lambda i: -costs[i]):
        k = totals.index(min(totals))
        groups[k].append(i)
        totals[k] += costs[i]
    return [sorted(g) for g in groups]


@functools.cache
def _thread_pool(workers: int):
    from concurrent.futures import ThreadPoolExecutor

    return ThreadPoolExecutor(max_workers=workers, thread_name_prefix="pine-pack")


def augment(x: torch.Tensor) -> torch.Tensor:
    """Inputs (n, k) -> feature-major (k + 1, n) float32 with a last row of ones."""
    out = _ones_buffer(x.shape[1], x.shape[0])
    out[:-1].copy_(x.t())
    return out


class PackedMLP:
    """K MLPs (:class:`Member`, pack positions 0..K-1) on shared inputs, trained together; see the module
    docstring. Inputs (n, k) and targets (n, 3) as in :mod:`pine.model.fit`; ``step``: Adam steps taken (every
    member has taken the same number)."""

    def __init__(
        self,
        members: Sequence[Member],
        n_in: int,
        adam: AdamSettings = AdamSettings(),
        step: int = 0,
        tile_rows: int = DEFAULT_TILE_ROWS,
    ):
        if not members:
            raise ValueError("a pack needs at least one network")
        self.members, self.K, self.n_in = list(members), len(members), int(n_in)
        self.adam, self.step, self.tile_rows = adam, int(step), int(tile_rows)
        for m in self.members:
            if m.activation not in ACTIVATIONS:
                raise ValueError(f"activation {m.activation!r}: one of {ACTIVATIONS}")
            if int(m.layers[0][0].shape[1]) != self.n_in or int(m.layers[-1][0].shape[0]) != 3:
                raise ValueError(f"every network of a pack maps the same {self.n_in} inputs to 3 outputs")
        self.tiles = _tiles(self.members, self.tile_rows)
        slots = [i for t in self.tiles for i in t.members]  # the member in each output slot
        self._position_order = torch.tensor([slots.index(i) for i in range(self.K)])
        self._layout()
        self._load()
        self._bound_n = None

    # ---- parameters: one flat buffer; a [W | b] view per tile and layer ----
    def _layout(self) -> None:
        shapes, offset = [], 0
        for t in self.tiles:
            prev, t_shapes = self.n_in, []
            for layer in range(t.depth + 1):
                rows = t.rows if layer < t.depth else 3 * len(t.members)
                t_shapes.append((offset, rows, prev + 1))
                offset += rows * (prev + 1)
                prev = t.rows
            shapes.append(t_shapes)
        self._shapes = shapes
        self.n_params = offset
        self.P, self.G, self.m, self.v = (torch.zeros(offset) for _ in range(4))
        self.W, self.GW = self._views(self.P), self._views(self.G)
        mask = torch.ones(offset)
        self.masked = False
        for ti, t in enumerate(self.tiles):
            if len(t.members) > 1:  # block diagonal: a member sees only its own units of the layer below
                for layer in range(1, t.depth + 1):
                    block = self._views(mask)[ti][layer]
                    block.zero_()
                    for _, rows, cols in self._blocks(t, layer):
                        block[rows, cols] = 1.0
                        block[rows, -1] = 1.0
                    self.masked = True
        self.mask = mask

    def _views(self, buf: torch.Tensor) -> list[list[torch.Tensor]]:
        return [[buf[o : o + r * c].view(r, c) for o, r, c in ts] for ts in self._shapes]

    def _blocks(self, t: _Tile, layer: int):
        """(position, row slice, column slice) of each member's block in tile ``t``'s layer ``layer``."""
        r = 0
        for k, (i, w) in enumerate(zip(t.members, t.widths)):
            rows = slice(r, r + w) if layer < t.depth else slice(3 * k, 3 * k + 3)
            prev_w = t.widths[k] if layer else self.n_in
            cols = slice(r, r + prev_w) if layer else slice(0, self.n_in)
            yield i, rows, cols
            r += w

    def _member_views(self, views, i: int) -> list[tuple[torch.Tensor, torch.Tensor]]:
        for ti, t in enumerate(self.tiles):
            if i in t.members:
                out = []
                for layer in range(t.depth + 1):
                    _, rows, cols = next(b for b in self._blocks(t, layer) if b[0] == i)
                    out.append((views[ti][layer][rows, cols], views[ti][layer][rows, -1]))
                return out
        raise KeyError(i)

    def _load(self) -> None:
        lr = torch.zeros(self.n_params)
        for i, mem in enumerate(self.members):
            for buf, state in ((self.P, mem.layers), (self.m, mem.exp_avg), (self.v, mem.exp_avg_sq)):
                for (W, b), src in zip(self._member_views(self._views(buf), i), state or []):
                    W.copy_(src[0])
                    b.copy_(src[1])
            for W, b in self._member_views(self._views(lr), i):
                W.fill_(mem.lr)
                b.fill_(mem.lr)
        lrs = {m.lr for m in self.members}
        self.uniform_lr = lrs.pop() if len(lrs) == 1 else None
        # unequal learning rates: Adam's step divides by -1/lr per element (zero blocks: any finite value)
        self.neg_inv_lr = None if self.uniform_lr is not None else -1.0 / torch.where(lr > 0, lr, 1.0)
        slots = [i for t in self.tiles for i in t.members]
        self.lambda_p = torch.tensor([self.members[i].lambda_p for i in slots])
        self.lambda_d = torch.tensor(
            [self.members[i].lambda_d if self.members[i].labels else 0.0 for i in slots]
        )
        self.labels = torch.tensor([float(self.members[i].labels) for i in slots])

    # ---- members out ----
    def member(self, i: int) -> Member:
        """Member at position ``i`` with its current parameters and Adam state (copies)."""
        src = self.members[i]
        state = lambda buf: [(W.clone(), b.clone()) for W, b in self._member_views(self._views(buf), i)]  # noqa: E731
        return Member(
            state(self.P),
            src.activation,
            src.lambda_d,
            src.lambda_p,
            src.lr,
            src.labels,
            state(self.m),
            state(self.v),
        )

    def without(self, positions: Sequence[int]) -> PackedMLP | None:
        """A pack of the other members (in their order), each with its parameters and Adam state; None when
        nobody is left. Its inputs must be bound again (:meth:`bind`)."""
        drop = set(positions)
        keep = [self.member(i) for i in range(self.K) if i not in drop]
        return PackedMLP(keep, self.n_in, self.adam, self.step, self.tile_rows) if keep else None

    def write_back(self, i: int, net: nn.Module) -> None:
        """Copy the parameters of the member at position ``i`` into ``net`` (its ``nn.Sequential``)."""
        linears, _ = mlp_structure(net)
        with torch.no_grad():
            for lin, (W, b) in zip(linears, self._member_views(self.W, i)):
                lin.weight.copy_(W)
                lin.bias.copy_(b)

    # ---- arithmetic ----
    def _tile_forward(self, ti: int, xa: torch.Tensor, H: Sequence[torch.Tensor], out: torch.Tensor) -> None:
        t = self.tiles[ti]
        h = xa
        for layer in range(t.depth):
            z = H[layer][: t.rows]
            torch.mm(self.W[ti][layer], h, out=z)
            for act, r0, r1 in t.runs:
                _FORWARD[act](z[r0:r1])
            h = H[layer]
        torch.mm(self.W[ti][t.depth], h, out=out)

    @torch.no_grad()
    def predict(self, x: torch.Tensor) -> torch.Tensor:
        """Outputs (K, n, 3) of every member (pack positions) for inputs x (n, k)."""
        xa = augment(x)
        n = xa.shape[1]
        OUT = torch.empty(3 * self.K, n)
        row = 0
        for ti, t in enumerate(self.tiles):
            k3 = 3 * len(t.members)
            self._tile_forward(ti, xa, [_ones_buffer(t.rows, n) for _ in range(t.depth)], OUT[row : row + k3])
            row += k3
        return OUT.view(self.K, 3, n).transpose(1, 2)[self._position_order]

    def bind(
        self, x: torch.Tensor, F_phys: torch.Tensor, F_ekf: torch.Tensor | None, threads: int = 1
    ) -> None:
        """Fix the training data of :meth:`epoch`: inputs x (n, k), targets F_phys, F_ekf (n, 3) (F_ekf None:
        no member has labels); precompute every buffer, view and constant an epoch uses. ``threads`` > 1 splits
        the tiles into that many lanes (balanced by their arithmetic), each with its own scratch, run by as many
        Python threads (torch releases the GIL in its kernels; every kernel stays single-threaded)."""
        xa, n = augment(x), x.shape[0]
        F_phys = F_phys.t().contiguous().float()
        F_ekf = F_ekf.t().contiguous().float() if F_ekf is not None and bool(self.labels.any()) else None
        self._sums = torch.zeros(2, self.K)  # norms of F - F_ekf, F - F_phys per output slot
        first_slot = list(itertools.accumulate([0] + [len(t.members) for t in self.tiles]))
        lanes = _balance(
            [self._tile_cost(t, n) for t in self.tiles], max(1, min(int(threads), len(self.tiles)))
        )
        self._lanes = [self._lane_plan(tiles, first_slot, xa, n, F_phys, F_ekf) for tiles in lanes if tiles]
        self._F_phys, self._F_ekf, self._bound_n = F_phys, F_ekf, n
        self._pool = _thread_pool(len(self._lanes) - 1) if len(self._lanes) > 1 else None

    def _tile_cost(self, t: _Tile, n: int) -> float:
        """Estimated work of a tile per epoch: its products plus a few passes over its activations."""
        flops = sum(
            2.0 * n * r * (2 * c + (c - 1 if layer else 0))
            for layer, (_, r, c) in enumerate(self._shapes[self.tiles.index(t)])
        )
        return flops + 40.0 * n * (t.rows * t.depth + 3 * len(t.members))

    def _lane_plan(self, tiles: list[int], first_slot: list[int], xa, n: int, F_phys, F_ekf) -> list[tuple]:
        """The epoch's steps for the tiles of one lane, on that lane's scratch buffers."""
        chosen = [self.tiles[ti] for ti in tiles]
        scratch = {(layer, t.rows): _ones_buffer(t.rows, n) for t in chosen for layer in range(t.depth)}
        depth, rows = max(t.depth for t in chosen), max(t.rows for t in chosen)
        dH = [torch.empty(rows, n) for _ in range(depth)]
        k3 = 3 * max(len(t.members) for t in chosen)
        out, g, E = torch.empty(k3, n), torch.empty(k3, n), torch.empty(k3, n)
        plan = []
        for ti in tiles:
            t, slot = self.tiles[ti], first_slot[ti]
            m = len(t.members)
            H = [scratch[(layer, t.rows)] for layer in range(t.depth)]
            # dL/dF = c_p (F - F_phys) + c_d (F - F_ekf), c = 2 lambda / n per member (eq. 13-15)
            c_p = (2.0 / n) * self.lambda_p[slot : slot + m].view(m, 1, 1)
            c_d = (2.0 / n) * self.lambda_d[slot : slot + m].view(m, 1, 1)
            layers, h = [], xa
            for layer in range(t.depth):
                z, d = H[layer][: t.rows], dH[layer][: t.rows]
                layers.append(
                    (
                        self.W[ti][layer],
                        h,
                        h.t(),
                        z,
                        [(_FORWARD[a], z[r0:r1]) for a, r0, r1 in t.runs],
                        d,
                        [(_BACKWARD[a], d[r0:r1], z[r0:r1]) for a, r0, r1 in t.runs],
                        self.GW[ti][layer],
                        self.W[ti][layer][:, : t.rows].t() if layer else None,
                        dH[layer - 1][: t.rows] if layer else None,
                    )
                )
                h = H[layer]
            W_out = self.W[ti][t.depth]
            plan.append(
                (
                    layers,
                    W_out,
                    W_out[:, : t.rows].t() if t.depth else None,
                    dH[t.depth - 1][: t.rows] if t.depth else None,
                    self.GW[ti][t.depth],
                    h,
                    h.t(),
                    out[: 3 * m],
                    out[: 3 * m].view(m, 3, n),
                    c_p,
                    c_d,
                    g[: 3 * m],
                    g[: 3 * m].view(m, 3, n),
                    E[: 3 * m].view(m, 3, n),
                    E[: 3 * m].view(m, 3 * n),
                    self._sums[0, slot : slot + m],
                    self._sums[1, slot : slot + m],
                )
            )
        return plan

    def epoch(self, losses: bool = True) -> torch.Tensor | None:
        """One full-batch Adam step of every member on the data of :meth:`bind`. Returns the (K, 3) losses
        [L, L_d, L_p] before the step (pack positions); ``losses=False``: None, and the loss values are not
        computed (the gradients need only the residuals: an epoch whose losses nobody records skips the norms).

        Tile after tile: forward, loss, backward, on scratch that stays in cache (a member's gradient needs only
        its own loss); the lanes of :meth:`bind` in parallel; then one Adam step for the whole pack."""
        if self._pool is None:
            self._run_lane(self._lanes[0], losses)
        else:
            futures = [self._pool.submit(self._run_lane, lane, losses) for lane in self._lanes[1:]]
            self._run_lane(self._lanes[0], losses)
            for f in futures:
                f.result()
        if self.masked:
            self.G.mul_(self.mask)
        self._adam()
        if not losses:
            return None
        L_d = self._sums[0].square() * self.labels / self._bound_n
        L_p = self._sums[1].square() / self._bound_n
        return torch.stack([self.lambda_d * L_d + self.lambda_p * L_p, L_d, L_p], 1)[self._position_order]

    def _run_lane(self, plan: list[tuple], losses: bool = True) -> None:
        mm, norm, F_phys, F_ekf = torch.mm, torch.linalg.vector_norm, self._F_phys, self._F_ekf
        for (
            layers,
            W_out,
            W_out_T,
            dH_top,
            GW_out,
            h,
            h_T,
            out,
            F,
            c_p,
            c_d,
            g,
            g3,
            E,
            E_flat,
            S_d,
            S_p,
        ) in plan:
            for W, h_in, _h_in_T, z, runs, *_ in layers:
                mm(W, h_in, out=z)
                for act, zr in runs:
                    act(zr)
            mm(W_out, h, out=out)
            # L_p, L_d (eq. 14-15) as norms per member (squared in epoch) and the output gradient g
            torch.sub(F, F_phys, out=E)
            if losses:
                norm(E_flat, dim=1, out=S_p)
            torch.mul(E, c_p, out=g3)
            if F_ekf is not None:
                torch.sub(F, F_ekf, out=E)
                if losses:
                    norm(E_flat, dim=1, out=S_d)
                g3.addcmul_(E, c_d)
            mm(g, h_T, out=GW_out)
            if W_out_T is not None:
                mm(W_out_T, g, out=dH_top)
            for _W, _h_in, h_in_T, _z, _runs, d, d_runs, GW, W_T, below in reversed(layers):
                for act_backward, dr, zr in d_runs:
                    act_backward(dr, zr)
                mm(d, h_in_T, out=GW)
                if W_T is not None:
                    mm(W_T, d, out=below)

    def _adam(self) -> None:
        """torch.optim.Adam's update (its single-tensor form, L2 weight decay) on the flat buffers."""
        beta1, beta2 = self.adam.betas
        self.step += 1
        grad = self.G
        if self.adam.weight_decay:
            grad = grad.add(self.P, alpha=self.adam.weight_decay)
            if self.masked:
                grad.mul_(self.mask)
        self.m.lerp_(grad, 1 - beta1)
        self.v.mul_(beta2).addcmul_(grad, grad, value=1 - beta2)
        bias_correction1 = 1 - beta1**self.step
        bias_correction2 = 1 - beta2**self.step
        denom = (self.v.sqrt() / bias_correction2**0.5).add_(self.adam.eps)
        if self.uniform_lr is not None:
            self.P.addcdiv_(self.m, denom, value=-self.uniform_lr / bias_correction1)
        else:
            self.P.addcdiv_(self.m, denom.mul_(self.neg_inv_lr), value=1.0 / bias_correction1)

    def flops_per_epoch(self, n: int, useful: bool = True) -> float:
        """FLOPs of the products of one epoch on n samples (forward, weight gradients, input gradients but of the
        first layer): ``useful`` counts each member's own weights (:func:`mlp_flops`), else the products as
        computed (the bias columns and the zero blocks of tiles included)."""
        if useful:
            return sum(mlp_flops([W.shape for W, _ in m.layers], n) for m in self.members)
        total = 0.0
        for ts in self._shapes:
            for layer, (_, rows, cols) in enumerate(ts):
                total += 2.0 * n * rows * (2 * cols + ((cols - 1) if layer else 0))
        return total


def mlp_flops(shapes: Sequence[tuple[int, int]], n: int) -> float:
    """Useful FLOPs of one full-batch epoch of an MLP with weight ``shapes`` [(out, in), ...] on n samples:
    forward 2 n |W| and weight gradients 2 n |W| for every layer, input gradients 2 n |W| for all but the first
    (biases and activations not counted)."""
    sizes = [int(o) * int(i) for o, i in shapes]
    return 2.0 * n * (2 * sum(sizes) + sum(sizes[1:]))


# ------------------------------------------------------------------------------ the Lightning loop


@dataclass
class MemberRun:
    """What a member's training leaves: ``history`` name -> [(epoch, value)] (train/* every ``history_every``
    epochs, val/* at each validation) and ``last_val`` (the last validation's metrics), the attributes of
    :class:`pine.model.module.PineLightning` that ``pine.model.fit`` reads; ``error``: the exception its
    callback raised, after which it left the pack at epoch ``stopped_at``."""

    history: dict[str, list[tuple[int, float]]] = field(default_factory=dict)
    last_val: dict[str, float] = field(default_factory=dict)
    error: BaseException | None = None
    stopped_at: int | None = None


class PackedLightning(L.LightningModule):
    """The Lightning module of a pack. One Lightning step trains every member from one validation epoch to the
    next (manual optimization: :meth:`PackedMLP.epoch` is the forward, backward and Adam step of all members),
    then validates each member on ``val_data`` (the metrics of :func:`pine.model.module.validation_metrics`),
    records its history and calls its callbacks ``callbacks[i](epoch, metrics)``. A callback that raises takes
    its member out of the pack (``isolate``) or stops the training with that exception (not ``isolate``).
    ``nets[i]`` receives member i's parameters when it leaves and at the end."""

    def __init__(
        self,
        pack: PackedMLP,
        nets: Sequence[nn.Module],
        batch: tuple,
        val_data: dict,
        epochs: int,
        val_every: int,
        history_every: int = 1,
        callbacks: Sequence[Sequence[Callable]] | None = None,
        isolate: bool = True,
        threads: int = 1,
    ):
        super().__init__()
        self.automatic_optimization = False
        self.pack, self.nets = pack, list(nets)
        self.epochs, self.val_every = int(epochs), max(1, int(val_every))
        self.history_every = max(1, int(history_every))
        self.val_data, self.isolate = val_data, bool(isolate)
        self.callbacks = [list(c) for c in (callbacks or [[] for _ in nets])]
        self.runs = [MemberRun() for _ in nets]
        self.active = list(range(pack.K))  # member index at each pack position
        self.done = 0
        self.batch, self.threads = batch, int(threads)
        pack.bind(*batch, threads=self.threads)

    @property
    def steps(self) -> int:
        """Lightning steps of the whole training: one per validation interval."""
        return math.ceil(self.epochs / self.val_every)

    def configure_optimizers(self):
        return None  # the pack is its own optimizer: per-member Adam on flat buffers

    def training_step(self, batch, batch_idx):
        start = self.done
        stop = min(self.epochs, (start // self.val_every + 1) * self.val_every)
        recorded = [e for e in range(start + 1, stop + 1) if e % self.history_every == 0 or e == self.epochs]
        record = set(recorded)
        steps = [self.pack.epoch(losses=e in record) for e in range(start + 1, stop + 1)]
        losses = (
            torch.stack([s for s in steps if s is not None]).tolist() if recorded else []
        )  # (recorded, K, 3)
        self.done = stop
        for pos, i in enumerate(self.active):
            hist = self.runs[i].history
            for e, values in zip(recorded, losses):
                for key, val in zip(("train/loss", "train/loss_d", "train/loss_p"), values[pos]):
                    hist.setdefault(key, []).append((e, val))
        self._validate(stop)
        if stop >= self.epochs or not self.active:  # manual optimization: global_step does not count
            self.trainer.should_stop = True

    def _validate(self, epoch: int) -> None:
        z = self.pack.predict(self.val_data["x"])
        leave = []
        for pos, i in enumerate(self.active):
            member, run = self.pack.members[pos], self.runs[i]
            vd = self.val_data if member.labels else {**self.val_data, "F_ekf": None}
            metrics = validation_metrics(z[pos], vd, member.lambda_d, member.lambda_p)
            for key, val in metrics.items():
                run.history.setdefault(key, []).append((epoch, val))
            run.last_val = metrics
            try:
                for cb in self.callbacks[i]:
                    cb(epoch, dict(metrics))
            except Exception as exc:
                if not self.isolate:
                    self.write_back()
                    raise
                run.error, run.stopped_at = exc, epoch
                leave.append(pos)
        if leave:
            for pos in leave:
                self.pack.write_back(pos, self.nets[self.active[pos]])
            self.active = [i for pos, i in enumerate(self.active) if pos not in set(leave)]
            self.pack = self.pack.without(leave)
            if self.pack is not None:
                self.pack.bind(*self.batch, threads=self.threads)

    def write_back(self) -> None:
        """Copy the parameters of the members still in the pack into their networks."""
        for pos, i in enumerate(self.active):
            self.pack.write_back(pos, self.nets[i])


def train_packed(
    nets: Sequence[nn.Module],
    members: Sequence[Member],
    batch: tuple,
    val_data: dict,
    epochs: int,
    val_every: int,
    history_every: int = 1,
    callbacks: Sequence[Sequence[Callable]] | None = None,
    isolate: bool = True,
    adam: AdamSettings = AdamSettings(),
    tile_rows: int = DEFAULT_TILE_ROWS,
    progress_bar: bool = False,
    threads: int = 1,
) -> tuple[list[MemberRun], float]:
    """Train ``members`` (made from ``nets`` by :meth:`Member.from_net`) as one pack through Lightning on the
    full ``batch`` (x, F_phys, F_ekf or None) with validation on ``val_data`` every ``val_every`` epochs (see
    :class:`PackedLightning`) on ``threads`` Python threads. The trained parameters are written back into
    ``nets`` (left in eval mode).
    Returns (one :class:`MemberRun` per member, wall time [s])."""
    n_in = int(batch[0].shape[1])
    module = PackedLightning(
        PackedMLP(members, n_in, adam, tile_rows=tile_rows),
        nets,
        batch,
        val_data,
        epochs,
        val_every,
        history_every,
        callbacks,
        isolate,
        threads,
    )
    wall = fit_lightning(module, module.steps, progress_bar)
    module.write_back()
    for net in nets:
        net.eval()
    return module.runs, wall
