"""A ship as pure configuration: particulars, mass properties and the MMG coefficient set.

Everything is SI inside: lengths [m], mass [kg], inertia [kg m^2], speed [m/s], angles [rad].
Knots and degrees exist only in the config (``U0_kn``, ``rudder_rate_deg_s``).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import MISSING, dataclass, field, fields
from typing import Any

from pine.errors import UserError
from pine.schema import KNOT


class ShipConfigError(UserError):
    """A ship config is missing a value the stage needs, or has an impossible one."""


@dataclass
class MMGCoefficients:
    """Non-dimensional MMG coefficients (prime system of Yasukawa & Yoshimura 2015).

    Hull forces are made non-dimensional by 0.5 rho L d U^2 (X, Y) and 0.5 rho L^2 d U^2 (N),
    v' = v/U, r' = r L/U; added masses by 0.5 rho L^2 d and J'_z by 0.5 rho L^4 d.
    """

    R0: float
    X_vv: float
    X_vr: float
    X_rr: float
    X_vvvv: float
    Y_v: float
    Y_r: float
    Y_vvv: float
    Y_vvr: float
    Y_vrr: float
    Y_rrr: float
    N_v: float
    N_r: float
    N_vvv: float
    N_vvr: float
    N_vrr: float
    N_rrr: float
    m_x: float
    m_y: float
    J_z: float
    k0: float
    k1: float
    k2: float
    t_P: float
    w_P0: float
    x_P: float
    t_R: float
    a_H: float
    x_H: float
    x_R: float
    epsilon: float
    kappa: float
    l_R: float
    gamma_R_minus: float  # beta_R < 0
    gamma_R_plus: float  # beta_R > 0
    f_alpha: float
    # Wake model: "yasukawa2015" is 1 - w_P = (1 - w_P0)(1 + (1 - exp(-C1 |beta_P|))(C2 - 1));
    # "exp4" is w_P = w_P0 exp(-4 beta_P^2) (the form of several open MMG codes).
    wake_model: str = "yasukawa2015"
    C1: float = 2.0
    C2_plus: float = 1.6  # beta_P > 0
    C2_minus: float = 1.1  # beta_P < 0

    @classmethod
    def from_mapping(cls, values: Mapping[str, Any], source: str = "ship config") -> MMGCoefficients:
        names = {f.name for f in fields(cls)}
        unknown = set(values) - names
        if unknown:
            raise ShipConfigError(f"{source}: unknown MMG coefficient(s) {sorted(unknown)} under 'mmg'")
        missing = [f.name for f in fields(cls) if f.name not in values and f.default is MISSING]
        if missing:
            raise ShipConfigError(f"{source}: missing MMG coefficient(s) {missing} under 'mmg'")
        return cls(**{k: (str(v) if k == "wake_model" else float(v)) for k, v in values.items()})


@dataclass
class Ship:
    """Principal particulars and mass properties of one ship.

    ``m`` can be given, or derived as rho * displacement. The yaw inertia ``I_zz`` of eq. 1-3 is about
    the midship origin: give it directly, or give ``k_zz`` (radius of gyration about G, so
    I_zG = m k_zz^2) and then I_zz = I_zG + m x_G^2.
    """

    name: str
    L: float
    B: float | None = None
    d: float | None = None
    rho: float = 1025.0
    m: float | None = None
    displacement: float | None = None
    x_G: float = 0.0
    k_zz: float | None = None
    I_zz: float | None = None
    U0_kn: float | None = None
    rudder_rate_deg_s: float | None = None
    D_P: float | None = None
    H_R: float | None = None
    A_R: float | None = None
    label: str | None = None
    mmg: MMGCoefficients | None = None
    notes: dict = field(default_factory=dict)
    C_b: float | None = (
        None  # block coefficient: with B and d, estimates m (and I_zz) when they are not given
    )
    k_zz_over_L: float | None = None  # radius of gyration / L for the estimate (default 0.25)

    def __post_init__(self):
        src = f"ship config {self.name!r}"
        if self.L is None or not self.L > 0:
            raise ShipConfigError(f"{src}: 'L' must be a positive length in m, got {self.L!r}")
        if self.C_b is not None and (
            self.m is None and self.displacement is None or self.I_zz is None and self.k_zz is None
        ):
            # a ship known by its main dimensions only (e.g. AIS static data): estimate, and say so
            est = estimate_mass_properties(
                self.L, self.B, self.d, self.C_b, self.rho, self.k_zz_over_L or 0.25, self.x_G
            )
            if self.m is None and self.displacement is None:
                self.m = est["m"]
            if self.I_zz is None and self.k_zz is None:
                self.k_zz = (self.k_zz_over_L or 0.25) * self.L
            self.notes = {
                **dict(self.notes or {}),
                "mass_assumption": f"ESTIMATED from main dimensions: {est['assumption']}",
            }
            import logging

            logging.getLogger("pine.ship").warning(
                "%s: mass properties estimated from main dimensions: %s", src, est["assumption"]
            )
        if self.m is None:
            if self.displacement is None:
                raise ShipConfigError(f"{src}: give 'm' [kg] or 'displacement' [m^3] (the mass is required)")
            self.m = self.rho * self.displacement
        if not self.m > 0:
            raise ShipConfigError(f"{src}: 'm' must be positive, got {self.m!r}")
        if self.I_zz is None:
            if self.k_zz is None:
                raise ShipConfigError(
                    f"{src}: give 'I_zz' [kg m^2] or 'k_zz' [m] (the yaw inertia is required)"
                )
            self.I_zz = self.m * self.k_zz**2 + self.m * self.x_G**2  # about midship
        if not self.I_zz > 0:
            raise ShipConfigError(f"{src}: 'I_zz' must be positive, got {self.I_zz!r}")
        if self.m * self.I_zz - (self.m * self.x_G) ** 2 <= 0:
            raise ShipConfigError(
                f"{src}: I_zz={self.I_zz:g} is too small for x_G={self.x_G:g} (I_zz must exceed m x_G^2)"
            )
        if isinstance(self.mmg, Mapping):
            self.mmg = MMGCoefficients.from_mapping(self.mmg, src)

    @property
    def U0(self) -> float:
        """Design speed [m/s]."""
        if self.U0_kn is None:
            raise ShipConfigError(f"ship config {self.name!r}: 'U0_kn' is required here")
        return self.U0_kn * KNOT

    @property
    def rudder_rate(self) -> float:
        """Rudder rate [rad/s]."""
        if self.rudder_rate_deg_s is None:
            raise ShipConfigError(f"ship config {self.name!r}: 'rudder_rate_deg_s' is required here")
        return math.radians(self.rudder_rate_deg_s)

    def require_mmg(self) -> MMGCoefficients:
        if self.mmg is None:
            raise ShipConfigError(
                f"ship config {self.name!r} has no 'mmg' coefficients: the simulator needs them"
            )
        for key in ("B", "d", "D_P", "H_R", "A_R", "U0_kn", "rudder_rate_deg_s"):
            if getattr(self, key) is None:
                raise ShipConfigError(f"ship config {self.name!r}: '{key}' is required by the MMG simulator")
        return self.mmg

    def mass_properties(self) -> dict:
        """What eq. 1-3 need: m [kg], I_zz [kg m^2] about midship, x_G [m]."""
        return {"m": float(self.m), "I_zz": float(self.I_zz), "x_G": float(self.x_G)}

    def summary(self) -> dict:
        return {
            "name": self.name,
            "label": self.label or self.name,
            "L": self.L,
            "B": self.B,
            "d": self.d,
            "rho": self.rho,
            **self.mass_properties(),
        }


def estimate_mass_properties(
    L: float,
    B: float,
    d: float,
    C_b: float = 0.7,
    rho: float = 1025.0,
    k_zz_over_L: float = 0.25,
    x_G: float = 0.0,
) -> dict:
    """Mass properties of a ship known only by its main dimensions.

    m = rho C_b L B d (displacement from the block coefficient), I_zz = m (k_zz/L * L)^2 + m x_G^2 with the
    common k_zz = 0.25 L for merchant hulls. Returns {"m", "I_zz", "x_G", "assumption"}.
    """
    for key, val in (("L", L), ("B", B), ("d", d), ("C_b", C_b)):
        if val is None or not val > 0:
            raise ShipConfigError(f"estimate_mass_properties: '{key}' must be positive, got {val!r}")
    m = rho * C_b * L * B * d
    k_zz = k_zz_over_L * L
    I_zz = m * k_zz**2 + m * x_G**2
    assumption = (
        f"m = rho*C_b*L*B*d = {rho:g}*{C_b:g}*{L:g}*{B:g}*{d:g} = {m:.4g} kg; "
        f"I_zz = m*({k_zz_over_L:g} L)^2 + m x_G^2 = {I_zz:.4g} kg m^2; x_G = {x_G:g} m"
    )
    return {"m": m, "I_zz": I_zz, "x_G": x_G, "assumption": assumption}
