"""A neural hydrodynamic model: the physics-structured PINE of ``pine identify`` (``identify.neural``) in the
simulator's place of the MMG equations.

The total force of eq. 1-3 is split as the MMG method splits it (Yasukawa & Yoshimura 2015), with the added
masses on their own and everything else learned:

    F = -M_A a + f(u, v, r, delta, n),        M_A = diag(m_x, m_y, J_z),  a = (du, dv, dr)

``f`` holds the hull, rudder and propeller forces and the added-mass Coriolis terms (m_y v r, -m_x u r): the
MMG forces of a baseline coefficient set (:func:`baseline_forces`, the identification's prior; or none) plus a
network's correction in the MMG prime system, q g_X, q g_Y and q L g_N with q = 0.5 rho L d U^2, g a small MLP
(plus a linear path) of [v', r', delta, U / U0, n / n_ref - 1], v' = v / U, r' = r L / U. The
prime scaling carries the speed dependence, so a turn that loses half its speed is not an extrapolation in
force magnitude. M_A starts at the empirical added masses of the main particulars and is learned, pulled
toward them by a prior: a run of one deterministic maneuver does not determine M_A apart from f (the
accelerations are themselves a function of the state and the controls), so the prior decides it.

With eq. 1-3 on the left (:mod:`pine.physics`: mass matrix M and the velocity terms C(u, v, r), the forces
at zero acceleration), the simulator's accelerations solve

    (M + M_A) a = f(u, v, r, delta, n) - C(u, v, r)

:class:`NeuralHydrodynamics` answers the calls the simulator makes of :class:`pine.simulator.mmg.MMGModel`
(``accelerations``, ``state_derivative``, ``self_propulsion_rps``), so ``pine simulate
simulator.hydrodynamics=<dir>`` runs any maneuver with it. SI units throughout.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import torch
from torch import nn

from pine import physics
from pine.errors import ConfigError
from pine.ship import MMGCoefficients, Ship
from pine.simulator.mmg import MMGModel

FEATURES = ("v_U", "rL_U", "delta", "U_U0", "n_nref")
_ACTIVATIONS = {"tanh": nn.Tanh, "relu": nn.ReLU, "sigmoid": nn.Sigmoid}
ACTIVATIONS = tuple(_ACTIVATIONS)
MODEL_FILE, CONFIG_FILE = "neural_hydrodynamics.pt", "neural_hydrodynamics.json"


class StructuredForces(nn.Module):
    """F = -M_A a + f(u, v, r, delta, n) (module docstring). Input rows [u, v, r, delta, n, du, dv, dr] (SI),
    output the forces (X, Y, N) [N, N, N m], both (n, 8) -> (n, 3).

    ``constants``: rho, L, d, U0 [m/s], n_ref [rps]; ``added_mass0``: the prior (m_x, m_y, J_z) [kg, kg, kg m^2];
    ``feature_mean``, ``feature_std`` (5,) standardize the features; ``prime_mean``, ``prime_std`` (3,) scale
    the network's output to the prime forces of the training run."""

    def __init__(
        self,
        constants: dict,
        added_mass0,
        feature_mean,
        feature_std,
        prime_mean,
        prime_std,
        hidden_layers: int,
        width: int,
        activation: str,
    ):
        super().__init__()
        if activation not in ACTIVATIONS:
            raise ConfigError(f"activation {activation!r}: one of {', '.join(ACTIVATIONS)}")
        self.constants = {k: float(constants[k]) for k in ("rho", "L", "d", "U0", "n_ref", "U_floor")}
        self.shape = {"hidden_layers": int(hidden_layers), "width": int(width), "activation": activation}
        as_t = lambda a: torch.as_tensor(np.asarray(a, dtype=float), dtype=torch.float32)  # noqa: E731
        self.register_buffer("added_mass0", as_t(added_mass0))
        self.register_buffer("feature_mean", as_t(feature_mean))
        self.register_buffer("feature_std", as_t(feature_std))
        self.register_buffer("prime_mean", as_t(prime_mean))
        self.register_buffer("prime_std", as_t(prime_std))
        self.log_added_mass = nn.Parameter(torch.zeros(3))  # M_A = M_A0 exp(.)
        layers, k = [], len(FEATURES)
        for _ in range(int(hidden_layers)):
            layers += [nn.Linear(k, int(width)), _ACTIVATIONS[activation]()]
            k = int(width)
        layers.append(nn.Linear(k, 3))
        self.mlp = nn.Sequential(*layers)  # float32: training speed (float64 tanh is 2x slower)
        self.linear = nn.Linear(len(FEATURES), 3, bias=False)  # the part that extrapolates linearly

    @property
    def added_mass(self) -> torch.Tensor:
        """(m_x, m_y, J_z) [kg, kg, kg m^2]."""
        return self.added_mass0 * torch.exp(self.log_added_mass)

    def features(self, u, v, r, delta, n) -> torch.Tensor:
        """The standardized features (n, 5) of states and controls (SI tensors of one shape)."""
        c = self.constants
        U = torch.clamp(torch.sqrt(u * u + v * v), min=c["U_floor"])
        raw = torch.stack([v / U, r * c["L"] / U, delta, U / c["U0"], n / c["n_ref"] - 1.0], -1)
        return (raw - self.feature_mean) / self.feature_std

    def prime_scale(self, u, v) -> torch.Tensor:
        """(q, q, q L) with q = 0.5 rho L d U^2: the prime system's force units, (..., 3)."""
        c = self.constants
        U = torch.clamp(torch.sqrt(u * u + v * v), min=c["U_floor"])
        q = 0.5 * c["rho"] * c["L"] * c["d"] * U * U
        return torch.stack([q, q, q * c["L"]], -1)

    def f(self, u, v, r, delta, n) -> torch.Tensor:
        """The learned part of f(u, v, r, delta, n) (the baseline's forces are added outside), (..., 3)
        [N, N, N m]."""
        z = self.features(u, v, r, delta, n)
        g = (self.mlp(z) + self.linear(z)) * self.prime_std + self.prime_mean
        return self.prime_scale(u, v) * g

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        """x (n, 8): the forces; x (n, 11): plus a fixed baseline f_0 (the last 3 columns, :func:`baseline_forces`)."""
        x = x.float()
        u, v, r, delta, n = (x[:, i] for i in range(5))
        F = self.f(u, v, r, delta, n) - self.added_mass * x[:, 5:8]
        return F + x[:, 8:11] if x.shape[1] == 11 else F

    def prior_penalty(self) -> torch.Tensor:
        """Sum of squared log ratios of the added masses to their prior."""
        return (self.log_added_mass**2).sum()

    # ---- files ----
    def save(self, path: Path, info: dict | None = None) -> Path:
        """Write the weights and the constructor arguments (JSON) into the directory ``path``."""
        path = Path(path)
        path.mkdir(parents=True, exist_ok=True)
        torch.save(self.state_dict(), path / MODEL_FILE)
        args = {
            "constants": self.constants,
            **{k: getattr(self, k).tolist() for k in ("added_mass0", "feature_mean", "feature_std")},
            **{k: getattr(self, k).tolist() for k in ("prime_mean", "prime_std")},
            **self.shape,
            "info": info or {},
        }
        (path / CONFIG_FILE).write_text(json.dumps(args, indent=1))
        return path

    @classmethod
    def load(cls, path: Path) -> tuple[StructuredForces, dict]:
        """(model, info) from a directory written by :meth:`save`; ConfigError when it is not one."""
        path = Path(str(path)).expanduser()
        if not (path / CONFIG_FILE).is_file() or not (path / MODEL_FILE).is_file():
            raise ConfigError(
                f"{path}: not a neural hydrodynamic model (no {CONFIG_FILE} and {MODEL_FILE}; "
                "`pine identify identify.neural.enabled=true` writes one into <run dir>/neural_model)"
            )
        try:  # files this code wrote: anything else (edited, truncated, another version) is one line
            args = json.loads((path / CONFIG_FILE).read_text())
            info = args.pop("info")
            model = cls(**args)
            model.load_state_dict(torch.load(path / MODEL_FILE, weights_only=True))
        except Exception as exc:
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else ""
            raise ConfigError(
                f"{path}: the neural hydrodynamic model does not load ({type(exc).__name__}: {first[:200]})"
            ) from None
        return model.eval(), info


def baseline_forces(model: MMGModel, u, v, r, delta, n) -> np.ndarray:
    """The f of an MMG model (hull, propeller and rudder forces and its added-mass Coriolis terms m_y v r and
    -m_x u r), (..., 3) [N, N, N m]: the physics the network corrects (``identify.neural.baseline``)."""
    X_H, Y_H, N_H = model.hull(u, v, r)
    X_P = model.propeller(u, v, r, n)[0]
    X_R, Y_R, N_R = model.rudder(u, v, r, delta, n)
    return np.stack([X_H + X_P + X_R + model.m_y * v * r, Y_H + Y_R - model.m_x * u * r, N_H + N_R], -1)


def trained_for(ship: Ship) -> dict:
    """What a saved model records of the ship it was trained for, and checks against the ship it is loaded for:
    the particulars of the prime scaling and the baseline, and eq. 1-3's mass properties."""
    return {"L": float(ship.L), "d": float(ship.d), "rho": float(ship.rho), **ship.mass_properties()}


class NeuralHydrodynamics:
    """The simulator's interface (that of :class:`pine.simulator.mmg.MMGModel`) over a :class:`StructuredForces`
    for ``ship``'s mass properties; numpy in and out, broadcasting like MMGModel. ``info``: what the training
    recorded (``n_range_rps``, ``U_range_m_s``: the revolutions and speeds it saw; a model of a
    constant-revolutions run answers for that n only); ``baseline``: the MMG model whose
    :func:`baseline_forces` the network corrects, or None."""

    def __init__(self, net: StructuredForces, ship: Ship, info: dict, baseline: MMGModel | None = None):
        self.net, self.ship, self.baseline = net, ship, baseline  # the weights are copied below
        self.n_range = tuple(float(a) for a in info["n_range_rps"])
        self.U_range = tuple(float(a) for a in info["U_range_m_s"])
        # f in float64 numpy: one sample per call in the integrators, where torch's per-call cost would be
        # 5x the arithmetic (a test holds it equal to StructuredForces.f)
        as_np = lambda t: t.detach().double().numpy()  # noqa: E731
        self._layers = [(as_np(m.weight), as_np(m.bias)) for m in net.mlp if isinstance(m, nn.Linear)]
        self._act = {"tanh": np.tanh, "relu": lambda a: np.maximum(a, 0.0), "sigmoid": _sigmoid}[
            net.shape["activation"]
        ]
        self._W_linear = as_np(net.linear.weight)
        self._stats = [
            as_np(getattr(net, k)) for k in ("feature_mean", "feature_std", "prime_mean", "prime_std")
        ]
        self._c = dict(net.constants)
        self._mass = ship.mass_properties()
        M = physics.mass_matrix(**self._mass) + np.diag(net.added_mass.detach().double().numpy())
        self.M_inv = np.linalg.inv(M)

    @classmethod
    def load(cls, path, ship: Ship) -> NeuralHydrodynamics:
        """The model saved in ``path`` for ``ship``; ConfigError when ``ship`` is not the ship it was trained for
        (its mass properties and particulars are in the model: another ship's would silently mix two ships)."""
        net, info = StructuredForces.load(path)
        trained, here = info["ship_particulars"], trained_for(ship)
        differs = [k for k in here if not np.isclose(here[k], trained[k], rtol=1e-6)]
        if differs:
            raise ConfigError(
                f"{path}: the neural model was trained for ship {info['ship']!r}; ship {ship.name!r} differs in "
                + ", ".join(f"{k} ({trained[k]:.6g} there, {here[k]:.6g} here)" for k in differs)
                + f": use ship={info['ship']}"
            )
        coefficients = info["baseline_coefficients"]
        baseline = None
        if coefficients is not None:
            baseline = MMGModel(dataclasses.replace(ship, mmg=MMGCoefficients(**coefficients)))
        return cls(net, ship, info, baseline)

    def f(self, u, v, r, delta, n) -> np.ndarray:
        """:meth:`StructuredForces.f` in float64 numpy, plus the baseline's forces: (..., 3) [N, N, N m]."""
        c = self._c
        mean, std, p_mean, p_std = self._stats
        U = np.maximum(np.sqrt(u * u + v * v), c["U_floor"])
        z = (np.stack([v / U, r * c["L"] / U, delta, U / c["U0"], n / c["n_ref"] - 1.0], -1) - mean) / std
        h = z
        for W, b in self._layers[:-1]:
            h = self._act(h @ W.T + b)
        W, b = self._layers[-1]
        g = (h @ W.T + b + z @ self._W_linear.T) * p_std + p_mean
        q = 0.5 * c["rho"] * c["L"] * c["d"] * U * U
        F = np.stack([q * g[..., 0], q * g[..., 1], q * c["L"] * g[..., 2]], -1)
        return F if self.baseline is None else F + baseline_forces(self.baseline, u, v, r, delta, n)

    def accelerations(self, u, v, r, delta, n):
        """(du, dv, dr) [m/s^2, m/s^2, rad/s^2] of the states and controls (arrays or floats)."""
        u, v, r, delta, n = np.broadcast_arrays(*(np.asarray(a, dtype=float) for a in (u, v, r, delta, n)))
        C = np.stack(physics.forces_from_motion(**self._mass, u=u, v=v, r=r, du=0.0, dv=0.0, dr=0.0), -1)
        du, dv, dr = np.moveaxis((self.f(u, v, r, delta, n) - C) @ self.M_inv.T, -1, 0)
        return du, dv, dr

    def state_derivative(self, u, v, r, psi, delta, n):
        """Time derivative of [u, v, r, x, y, psi] (kinematics in the North-East frame)."""
        du, dv, dr = self.accelerations(u, v, r, delta, n)
        cpsi, spsi = np.cos(psi), np.sin(psi)
        return du, dv, dr, u * cpsi - v * spsi, u * spsi + v * cpsi, r

    def self_propulsion_rps(self, U: float | None = None) -> float:
        """The revolutions of the training run when it kept them constant (the model knows no other; refused
        for an approach speed outside the speeds it saw), else those within its range at which du = 0
        straight ahead at speed U."""
        lo, hi = self.n_range
        U = self.ship.U0 if U is None else U
        if hi - lo <= 1e-6 * max(abs(hi), 1.0):
            u_lo, u_hi = self.U_range
            if not 0.98 * u_lo <= U <= 1.02 * u_hi:
                raise ConfigError(
                    f"the neural model was trained at n = {lo:.4g} rps only, at speeds {u_lo:.3f}..{u_hi:.3f} m/s: "
                    f"its self-propulsion point at U = {U:.3f} m/s is unknown (simulator.U0_kn)"
                )
            return lo
        from scipy.optimize import brentq

        surge = lambda n: float(self.accelerations(U, 0.0, 0.0, 0.0, n)[0])  # noqa: E731
        if surge(lo) * surge(hi) > 0:
            raise ConfigError(
                f"the neural model has no self-propulsion point at U = {U:.3f} m/s within its trained "
                f"revolutions {lo:.3g}..{hi:.3g} rps: give simulator.n_rps"
            )
        return float(brentq(surge, lo, hi, xtol=1e-12))

    def check_revolutions(self, n: float) -> None:
        """ConfigError when ``n`` [rps] lies outside the trained range by more than 2 %."""
        lo, hi = self.n_range
        if not (lo * 0.98 - 1e-9 <= n <= hi * 1.02 + 1e-9):
            raise ConfigError(
                f"simulator.n_rps={n:g}: the neural model was trained on {lo:.4g}..{hi:.4g} rps and does not "
                "know the propeller elsewhere"
            )


def _sigmoid(a):
    return 1.0 / (1.0 + np.exp(-a))


def load_hydrodynamics(path, ship: Ship) -> NeuralHydrodynamics:
    """The simulator's model of ``simulator.hydrodynamics`` (a saved :class:`StructuredForces` directory)."""
    return NeuralHydrodynamics.load(path, ship)


__all__ = ["FEATURES", "NeuralHydrodynamics", "StructuredForces", "load_hydrodynamics"]
