"""The non-dimensional MMG regressors: the MMG equations written as labels = sum of coefficient x column.

With the total forces of eq. 1-3 (what the labels are) the MMG equations of :mod:`pine.simulator.mmg` read

    X = X_H + X_P + X_R - m_x du + m_y v r
    Y = Y_H + Y_R - m_y dv - m_x u r
    N = N_H + N_R - J_z dr

(the x_G terms cancel). Divided by 0.5 rho L d U^2 (X, Y) and 0.5 rho L^2 d U^2 (N) every term is a coefficient
times a column of the data. The linear parameters are the 17 hull coefficients, the added masses, the thrust
factor 1 - t_P and the three rudder products (1 - t_R) f_alpha, (1 + a_H) f_alpha, (x_R + a_H x_H) f_alpha; the
rudder normal force per unit f_alpha and the thrust per unit 1 - t_P are computed with the held coefficients
(inflow, wake, K_T). Each column comes from the MMG functions themselves (a unit coefficient in the parameter
tuple), so the regression fits exactly the model the simulator runs.

The accelerations du, dv, dr are the ones the labels imply (eq. 1-3 solved for them,
:func:`pine.physics.motion_from_forces`), so a label source and its accelerations never disagree.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from pine.physics import motion_from_forces
from pine.schema import FORCES
from pine.ship import MMGCoefficients, Ship
from pine.simulator import mmg

HULL = (
    "R0", "X_vv", "X_vr", "X_rr", "X_vvvv",
    "Y_v", "Y_r", "Y_vvv", "Y_vvr", "Y_vrr", "Y_rrr",
    "N_v", "N_r", "N_vvv", "N_vvr", "N_vrr", "N_rrr",
)  # fmt: skip
ADDED_MASSES = ("m_x", "m_y", "J_z")
RUDDER = ("f_alpha", "t_R", "x_R")  # identified through the three rudder products below
PROPELLER = ("t_P",)  # identified through the thrust factor 1 - t_P
GROUPS = {"hull": HULL, "added_masses": ADDED_MASSES, "rudder": RUDDER, "propeller": PROPELLER}
# linear parameter -> the coefficient names it is made of
RUDDER_PRODUCTS = {"(1-t_R)f_alpha": "X", "(1+a_H)f_alpha": "Y", "(x_R+a_H x_H)f_alpha": "N"}
THRUST_FACTOR = "1-t_P"


def with_coefficients(ship: Ship, values: dict) -> Ship:
    """A copy of ``ship`` whose MMG set is ``values`` (every MMGCoefficients field)."""
    fields = {f.name for f in dataclasses.fields(MMGCoefficients)}
    return dataclasses.replace(ship, mmg=MMGCoefficients(**{k: v for k, v in values.items() if k in fields}))


def linear_parameters(free: set[str]) -> list[str]:
    """The linear parameters the free coefficient names ``free`` make, in a fixed order."""
    out = [c for c in (*HULL, *ADDED_MASSES) if c in free]
    if set(RUDDER) & free:
        out += list(RUDDER_PRODUCTS)
    if "t_P" in free:
        out.append(THRUST_FACTOR)
    return out


def parameter_values(values: dict, L: float) -> dict[str, float]:
    """Every linear parameter's value for the coefficient set ``values`` (x_R, x_H prime)."""
    out = {c: float(values[c]) for c in (*HULL, *ADDED_MASSES)}
    f = float(values["f_alpha"])
    out["(1-t_R)f_alpha"] = (1.0 - values["t_R"]) * f
    out["(1+a_H)f_alpha"] = (1.0 + values["a_H"]) * f
    out["(x_R+a_H x_H)f_alpha"] = (values["x_R"] + values["a_H"] * values["x_H"]) * f
    out[THRUST_FACTOR] = 1.0 - float(values["t_P"])
    return out


def coefficients_from(theta: dict, held: dict) -> dict[str, float]:
    """Coefficient names from linear parameters ``theta`` (the held a_H, x_H split the rudder products)."""
    out = {c: float(theta[c]) for c in (*HULL, *ADDED_MASSES) if c in theta}
    if "(1+a_H)f_alpha" in theta:
        a_H, x_H = float(held["a_H"]), float(held["x_H"])
        f = theta["(1+a_H)f_alpha"] / (1.0 + a_H)
        out["f_alpha"] = f
        out["t_R"] = 1.0 - theta["(1-t_R)f_alpha"] / f
        out["x_R"] = theta["(x_R+a_H x_H)f_alpha"] / f - a_H * x_H
    if THRUST_FACTOR in theta:
        out["t_P"] = 1.0 - theta[THRUST_FACTOR]
    return out


@dataclass
class Regressors:
    """The three equations of one run in the prime system: ``y`` (3, T) the labels, ``columns`` name -> (3, T)
    (zero rows where a parameter does not enter an equation), ``t`` (T,) [s]. The rudder and thrust columns
    depend on the held inflow coefficients: :meth:`with_inflow` recomputes them (and only them) for another set."""

    t: np.ndarray
    y: np.ndarray
    columns: dict[str, np.ndarray]
    ship: Ship
    motion: tuple  # u, v, r, delta, n (T,) each

    def design(self, names) -> np.ndarray:
        """(3, T, k) columns of ``names``."""
        return np.stack([self.columns[n] for n in names], axis=-1)

    def held_part(self, values: dict) -> np.ndarray:
        """(3, T) contribution of parameters held at ``values`` (name -> value)."""
        out = np.zeros_like(self.y)
        for name, value in values.items():
            out += value * self.columns[name]
        return out

    def with_inflow(self, held: dict) -> Regressors:
        """The same run with the rudder and thrust columns of the held coefficient set ``held``."""
        return dataclasses.replace(
            self, columns={**self.columns, **_inflow_columns(self.ship, held, *self.motion)}
        )

    def rows(self, index) -> Regressors:
        """The samples ``index`` (an index array or boolean mask) only."""
        return dataclasses.replace(
            self,
            t=self.t[index],
            y=self.y[:, index],
            columns={k: v[:, index] for k, v in self.columns.items()},
            motion=tuple(a[index] for a in self.motion),
        )


def _prime_scale(ship: Ship, u, v):
    U2 = np.maximum(u * u + v * v, 1e-12)
    qX = 0.5 * ship.rho * ship.L * ship.d * U2
    return U2, qX, np.stack([qX, qX, qX * ship.L])


def _inflow_columns(ship: Ship, held: dict, u, v, r, delta, n) -> dict[str, np.ndarray]:
    """Rudder-product and thrust-factor columns: the normal force per unit f_alpha and the thrust per unit
    1 - t_P with the held inflow, wake and K_T."""
    p = mmg.MMGModel(with_coefficients(ship, held)).params
    _, qX, _ = _prime_scale(ship, u, v)
    zero = np.zeros_like(u)
    F_N = mmg.rudder_normal_force(p._replace(f_alpha=1.0), u, v, r, delta, n) / qX
    thrust = mmg.propeller_force(p._replace(t_P=0.0), u, v, r, n)[0] / qX
    return {
        "(1-t_R)f_alpha": np.stack([-F_N * np.sin(delta), zero, zero]),
        "(1+a_H)f_alpha": np.stack([zero, -F_N * np.cos(delta), zero]),
        "(x_R+a_H x_H)f_alpha": np.stack([zero, zero, -F_N * np.cos(delta)]),
        THRUST_FACTOR: np.stack([thrust, zero, zero]),
    }


def regressors(ship: Ship, held: dict, t, u, v, r, delta, n, forces: dict) -> Regressors:
    """Labels and MMG columns of one run. ``held``: a complete coefficient set (the prior) that fixes what is not
    a linear parameter (inflow, wake, K_T; a_H, x_H); u, v, r [m/s, rad/s], delta [rad], n [rps] (T,);
    ``forces``: {X, Y, N} total forces (T,) [N, N m]."""
    u, v, r, delta, n = (np.asarray(a, dtype=float) for a in (u, v, r, delta, n))
    p = mmg.MMGModel(with_coefficients(ship, held)).params
    L = float(ship.L)
    U2, qX, scale = _prime_scale(ship, u, v)
    y = np.stack([np.asarray(forces[f], dtype=float) for f in FORCES]) / scale
    mp = ship.mass_properties()
    du, dv, dr = motion_from_forces(mp["m"], mp["I_zz"], mp["x_G"], u, v, r, *(y * scale))
    zero = np.zeros_like(u)

    def unit(name):
        unit_p = p._replace(**{c: float(c == name) for c in HULL})
        return np.stack(mmg.hull_forces(unit_p, u, v, r)) / scale

    cols = {c: unit(c) for c in HULL}
    cols["m_x"] = np.stack([-L * du / U2, -L * u * r / U2, zero])
    cols["m_y"] = np.stack([L * v * r / U2, -L * dv / U2, zero])
    cols["J_z"] = np.stack([zero, zero, -L * L * dr / U2])
    cols.update(_inflow_columns(ship, held, u, v, r, delta, n))
    return Regressors(np.asarray(t, dtype=float), y, cols, ship, (u, v, r, delta, n))
