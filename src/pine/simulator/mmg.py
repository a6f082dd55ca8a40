"""3-DOF MMG standard method (Yasukawa & Yoshimura 2015), midship-origin form.

Hull (H), propeller (P) and rudder (R) forces, with added masses on the left-hand side:

    (m + m_x) du - (m + m_y) v r - x_G m r^2          = X_H + X_P + X_R
    (m + m_y) dv + (m + m_x) u r + x_G m dr           = Y_H + Y_R
    (I_zz + J_z) dr + x_G m dv + x_G m u r            = N_H + N_R

with I_zz = I_zG + m x_G^2 about midship. Conventions: x North, y East, psi clockwise from North,
v to starboard, positive rudder angle turns the ship to starboard.
SI units (m/s, rad, rad/s, rps, N, N m).

One implementation: the functions below take an :class:`MMGParams` and broadcast over numpy arrays (or
numpy scalars); :class:`MMGModel` calls them for the maneuver simulator, and compiled numba code (the
synthetic voyage's RK4 loop) calls the same functions on floats (``register_jitable``: numba compiles them
where they are called from compiled code, ``select`` becoming a plain branch there).
"""

from __future__ import annotations

import dataclasses
import math
from typing import NamedTuple

import numpy as np
from numba.extending import overload, register_jitable
from scipy.optimize import brentq

from pine.ship import MMGCoefficients, Ship, ShipConfigError

WAKE_MODELS = ("yasukawa2015", "exp4")


# Dimensional numbers of one ship [SI] (the added masses m_x, m_y and the lever arms x_R, x_H replace their
# prime coefficients; M_inv_* is the inverse of the sway/yaw mass matrix), then the prime coefficients of
# pine.ship.MMGCoefficients, then the wake model as a flag (yasukawa2015, else exp4).
_DIMENSIONAL = ("rho", "L", "d", "D_P", "A_R", "m", "x_G", "m_x", "m_y", "eta", "x_R", "x_H")
_MASS_MATRIX_INVERSE = ("M_inv_vv", "M_inv_vr", "M_inv_rv", "M_inv_rr")
_PRIME = tuple(
    f.name for f in dataclasses.fields(MMGCoefficients) if f.name not in (*_DIMENSIONAL, "J_z", "wake_model")
)
MMGParams = NamedTuple(
    "MMGParams",
    [(k, float) for k in (*_DIMENSIONAL, *_MASS_MATRIX_INVERSE, *_PRIME)] + [("yasukawa_wake", bool)],
)
MMGParams.__doc__ = "Every number the MMG equations need for one ship (built by :class:`MMGModel`)."


# --- the equations (numpy, and numba where called from compiled code) ---------------------------------
def select(cond, a, b):
    """``a`` where ``cond`` else ``b``, elementwise."""
    return np.where(cond, a, b)


@overload(select)
def _select_scalar(cond, a, b):
    return lambda cond, a, b: a if cond else b


@register_jitable
def _odd_polynomial(c_v, c_r, c_vvv, c_vvr, c_vrr, c_rrr, vp, rp):
    """The hull's sway-force and yaw-moment polynomial in v', r' (third order)."""
    return c_v * vp + c_r * rp + c_vvv * vp**3 + c_vvr * vp**2 * rp + c_vrr * vp * rp**2 + c_rrr * rp**3


@register_jitable
def hull_forces(p, u, v, r):
    """Hull forces (X_H, Y_H, N_H) [N, N, N m]."""
    U = np.sqrt(u * u + v * v)
    U_safe = np.maximum(U, 1e-9)
    vp = v / U_safe
    rp = r * p.L / U_safe
    qX = 0.5 * p.rho * p.L * p.d * U * U
    qN = qX * p.L
    X_H = qX * (-p.R0 + p.X_vv * vp**2 + p.X_vr * vp * rp + p.X_rr * rp**2 + p.X_vvvv * vp**4)
    Y_H = qX * _odd_polynomial(p.Y_v, p.Y_r, p.Y_vvv, p.Y_vvr, p.Y_vrr, p.Y_rrr, vp, rp)
    N_H = qN * _odd_polynomial(p.N_v, p.N_r, p.N_vvv, p.N_vvr, p.N_vrr, p.N_rrr, vp, rp)
    return X_H, Y_H, N_H


@register_jitable
def propeller_force(p, u, v, r, n):
    """(X_P [N], 1 - w_P, J_P, K_T) for propeller revolutions n [rps]."""
    U = np.maximum(np.sqrt(u * u + v * v), 1e-9)
    beta_P = np.arctan2(-v, u) - p.x_P * r * p.L / U
    if p.yasukawa_wake:
        C2 = select(beta_P > 0.0, p.C2_plus, p.C2_minus)
        one_minus_w = (1.0 - p.w_P0) * (1.0 + (1.0 - np.exp(-p.C1 * np.abs(beta_P))) * (C2 - 1.0))
    else:
        one_minus_w = 1.0 - p.w_P0 * np.exp(-4.0 * beta_P**2)
    J_P = u * one_minus_w / (n * p.D_P)
    K_T = p.k0 + p.k1 * J_P + p.k2 * J_P**2
    X_P = (1.0 - p.t_P) * p.rho * n**2 * p.D_P**4 * K_T
    return X_P, one_minus_w, J_P, K_T


@register_jitable
def _normal_force(p, u, v, r, delta, one_minus_w, J_P, K_T):
    """Rudder normal force F_N [N] behind the propeller's (1 - w_P, J_P, K_T)."""
    U = np.maximum(np.sqrt(u * u + v * v), 1e-9)
    beta_R = np.arctan2(-v, u) - p.l_R * r * p.L / U
    gamma_R = select(beta_R < 0.0, p.gamma_R_minus, p.gamma_R_plus)
    v_R = U * gamma_R * beta_R
    slip = np.sqrt(1.0 + 8.0 * K_T / (math.pi * J_P**2))
    u_R = p.epsilon * u * one_minus_w * np.sqrt(p.eta * (1.0 + p.kappa * (slip - 1.0)) ** 2 + (1.0 - p.eta))
    alpha_R = delta - np.arctan2(v_R, u_R)
    return 0.5 * p.rho * p.A_R * (u_R**2 + v_R**2) * p.f_alpha * np.sin(alpha_R)


@register_jitable
def _rudder_behind(p, u, v, r, delta, one_minus_w, J_P, K_T):
    """Rudder forces (X_R, Y_R, N_R) behind the propeller's (1 - w_P, J_P, K_T)."""
    F_N = _normal_force(p, u, v, r, delta, one_minus_w, J_P, K_T)
    X_R = -(1.0 - p.t_R) * F_N * np.sin(delta)
    Y_R = -(1.0 + p.a_H) * F_N * np.cos(delta)
    N_R = -(p.x_R + p.a_H * p.x_H) * F_N * np.cos(delta)
    return X_R, Y_R, N_R


@register_jitable
def rudder_forces(p, u, v, r, delta, n):
    """Rudder forces (X_R, Y_R, N_R) for rudder angle delta [rad] and revolutions n [rps]."""
    _, one_minus_w, J_P, K_T = propeller_force(p, u, v, r, n)
    return _rudder_behind(p, u, v, r, delta, one_minus_w, J_P, K_T)


@register_jitable
def rudder_normal_force(p, u, v, r, delta, n):
    """Rudder normal force F_N [N] (X_R, Y_R, N_R are its components through t_R, a_H, x_R, x_H)."""
    _, one_minus_w, J_P, K_T = propeller_force(p, u, v, r, n)
    return _normal_force(p, u, v, r, delta, one_minus_w, J_P, K_T)


@register_jitable
def accelerations(p, u, v, r, delta, n):
    """(du, dv, dr) from the MMG equations [m/s^2, m/s^2, rad/s^2]."""
    X_H, Y_H, N_H = hull_forces(p, u, v, r)
    X_P, one_minus_w, J_P, K_T = propeller_force(p, u, v, r, n)
    X_R, Y_R, N_R = _rudder_behind(p, u, v, r, delta, one_minus_w, J_P, K_T)
    m = p.m
    du = (X_H + X_P + X_R + (m + p.m_y) * v * r + p.x_G * m * r * r) / (m + p.m_x)
    b_v = Y_H + Y_R - (m + p.m_x) * u * r
    b_r = N_H + N_R - p.x_G * m * u * r
    return du, p.M_inv_vv * b_v + p.M_inv_vr * b_r, p.M_inv_rv * b_v + p.M_inv_rr * b_r


@register_jitable
def state_derivative(p, u, v, r, psi, delta, n):
    """Time derivative of [u, v, r, x, y, psi] (kinematics in the North-East frame)."""
    du, dv, dr = accelerations(p, u, v, r, delta, n)
    cpsi, spsi = np.cos(psi), np.sin(psi)
    return du, dv, dr, u * cpsi - v * spsi, u * spsi + v * cpsi, r


# --- the model of one ship ------------------------------------------------------------------------
class MMGModel:
    """Right-hand side of the MMG equations for one ship; every method broadcasts over numpy arrays."""

    def __init__(self, ship: Ship):
        c = ship.require_mmg()
        if c.wake_model not in WAKE_MODELS:
            raise ShipConfigError(
                f"ship {ship.name!r}: unknown mmg.wake_model {c.wake_model!r} ({' or '.join(WAKE_MODELS)})"
            )
        self.ship, self.c = ship, c
        rho, L, d = ship.rho, ship.L, ship.d
        self.m = ship.m
        self.x_G = ship.x_G
        self.I_zz = ship.I_zz
        self.m_x = c.m_x * 0.5 * rho * L**2 * d
        self.m_y = c.m_y * 0.5 * rho * L**2 * d
        self.J_z = c.J_z * 0.5 * rho * L**4 * d
        self.eta = ship.D_P / ship.H_R
        self.x_R = c.x_R * L
        self.x_H = c.x_H * L
        # LHS mass matrix of the coupled sway/yaw equations, inverted once.
        M = np.array([[self.m + self.m_y, self.x_G * self.m], [self.x_G * self.m, self.I_zz + self.J_z]])
        M_inv = np.linalg.inv(M)
        numbers = {
            **dataclasses.asdict(c),
            **{k: getattr(ship, k) for k in ("rho", "L", "d", "D_P", "A_R")},
            **{k: getattr(self, k) for k in ("m", "x_G", "m_x", "m_y", "eta", "x_R", "x_H")},
            **dict(zip(_MASS_MATRIX_INVERSE, M_inv.ravel())),
        }
        self.params = MMGParams(
            yasukawa_wake=c.wake_model == "yasukawa2015",
            **{k: float(numbers[k]) for k in MMGParams._fields if k != "yasukawa_wake"},
        )

    def hull(self, u, v, r):
        """Hull forces (X_H, Y_H, N_H) [N, N, N m]."""
        return hull_forces(self.params, u, v, r)

    def propeller(self, u, v, r, n):
        """(X_P [N], 1 - w_P, J_P, K_T) for propeller revolutions n [rps]."""
        return propeller_force(self.params, u, v, r, n)

    def rudder(self, u, v, r, delta, n):
        """Rudder forces (X_R, Y_R, N_R) for rudder angle delta [rad] and revolutions n [rps]."""
        return rudder_forces(self.params, u, v, r, delta, n)

    def accelerations(self, u, v, r, delta, n):
        """(du, dv, dr) from the MMG equations [m/s^2, m/s^2, rad/s^2]."""
        return accelerations(self.params, u, v, r, delta, n)

    def state_derivative(self, u, v, r, psi, delta, n):
        """Time derivative of [u, v, r, x, y, psi] (kinematics in the North-East frame)."""
        return state_derivative(self.params, u, v, r, psi, delta, n)

    def self_propulsion_rps(self, U: float | None = None) -> float:
        """Propeller revolutions [rps] at which du = 0 straight ahead at speed U (default the ship's U0)."""
        U = self.ship.U0 if U is None else U

        def surge(n):
            return float(self.accelerations(U, 0.0, 0.0, 0.0, n)[0])

        # bracket by advance ratio U / (n D_P) from 100 down to 0.05, so a 7 m model (~12 rps) and a 320 m
        # tanker (~1.75 rps) are both inside
        rate = U / float(self.ship.D_P)
        lo, hi = 0.01 * rate, 20.0 * rate
        if surge(lo) * surge(hi) > 0:
            raise ValueError(
                f"ship {self.ship.name!r}: no self-propulsion point in n = {lo:.3g}..{hi:.3g} rps at U = {U:.3f} m/s"
            )
        return float(brentq(surge, lo, hi, xtol=1e-12, rtol=1e-14))
