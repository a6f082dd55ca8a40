"""Empirical MMG coefficients from the main particulars only (``identify.prior=empirical``).

Every value here is a published regression on L, B, d, C_b, x_G, the propeller diameter D_P and the rudder's
area A_R and span H_R; none reads the ship config's ``mmg`` block, so the prior can never be the answer. The
sources (non-dimensional in the MMG prime system of Yasukawa & Yoshimura 2015, ``pine.ship.MMGCoefficients``):

- hull: Yoshimura & Masumoto (2012), "Hydrodynamic database and manoeuvring prediction method with medium
  high-speed merchant ships and fishing vessels", MARSIM 2012 (the cubic MMG form of the Kijima et al. 1990
  regressions, k = 2d/L); X_rr likewise;
- R0: ITTC-1957 friction line at the design speed, Watanabe's form factor, Denny-Mumford wetted surface;
- added masses: Zhou, Sheng & Wu (1983) regressions (m_x, m_y as fractions of m, J_z through the added radius
  of gyration);
- propeller: K_T(J) of the Wageningen B-series (Oosterveld & van Oossanen 1975) for an assumed B4-55, P/D 0.7,
  fitted by k0 + k1 J + k2 J^2 over J in [0, 0.8]; wake w_P0 = 0.5 C_b - 0.05 (Taylor) in the MMG standard's
  drift-angle form with C2 = 1 / (1 - w_P0) (the wake vanishes at large drift) and C1 = 2 (63 % of that
  recovery at beta_P = 0.5 rad, the scale of the w_P0 exp(-4 beta_P^2) form of several MMG codes); thrust
  deduction t_P = 0.6 w_P0 (t = k w, k 0.5-0.7 for single-screw ships); x_P = -0.5 (stern);
- rudder: lift gradient f_alpha = 6.13 L/(L + 2.25) with the aspect ratio L = H_R^2 / A_R (Fujii & Tuda 1961);
  epsilon, kappa, gamma_R and 1 - t_R = 0.28 C_b + 0.55 (Kijima et al. 1990); l_R = -0.9 (Yoshimura & Masumoto
  2012); a_H = 0.627 C_b - 0.153 (Quadvlieg 2013); x_H = -0.45 (Aoki et al. 2006); x_R = -0.5 (the rudder at
  the aft perpendicular, the MMG definition).
"""

from __future__ import annotations

import math

import numpy as np

from pine.ship import Ship, ShipConfigError

KINEMATIC_VISCOSITY = 1.19e-6  # [m^2/s] sea water, 15 deg C (ITTC)

# Wageningen B-series K_T polynomial (Oosterveld & van Oossanen 1975, Table 1; Re = 2e6):
# K_T = sum C J^s (P/D)^t (A_E/A_0)^u Z^v, rows (C, s, t, u, v)
_KT_TERMS = (
    (0.00880496, 0, 0, 0, 0), (-0.204554, 1, 0, 0, 0), (0.166351, 0, 1, 0, 0), (0.158114, 0, 2, 0, 0),
    (-0.147581, 2, 0, 1, 0), (-0.481497, 1, 1, 1, 0), (0.415437, 0, 2, 1, 0), (0.0144043, 0, 0, 0, 1),
    (-0.0530054, 2, 0, 0, 1), (0.0143481, 0, 1, 0, 1), (0.0606826, 1, 1, 0, 1), (-0.0125894, 0, 0, 1, 1),
    (0.0109689, 1, 0, 1, 1), (-0.133698, 0, 3, 0, 0), (0.00638407, 0, 6, 0, 0), (-0.00132718, 2, 6, 0, 0),
    (0.168496, 3, 0, 1, 0), (-0.0507214, 0, 0, 2, 0), (0.0854559, 2, 0, 2, 0), (-0.0504475, 3, 0, 2, 0),
    (0.010465, 1, 6, 2, 0), (-0.00648272, 2, 6, 2, 0), (-0.00841728, 0, 3, 0, 1), (0.0168424, 1, 3, 0, 1),
    (-0.00102296, 3, 3, 0, 1), (-0.0317791, 0, 3, 1, 1), (0.018604, 1, 0, 2, 1), (-0.00410798, 0, 2, 2, 1),
    (-0.000606848, 0, 0, 0, 2), (-0.0049819, 1, 0, 0, 2), (0.0025983, 2, 0, 0, 2), (-0.000560528, 3, 0, 0, 2),
    (-0.00163652, 1, 2, 0, 2), (-0.000328787, 1, 6, 0, 2), (0.000116502, 2, 6, 0, 2), (0.000690904, 0, 0, 1, 2),
    (0.00421749, 0, 3, 1, 2), (0.0000565229, 3, 6, 1, 2), (-0.00146564, 0, 3, 2, 2),
)  # fmt: skip


def wageningen_kt(J, pitch_ratio: float, area_ratio: float, blades: int):
    """Open-water thrust coefficient K_T of a Wageningen B-series propeller at advance ratio ``J`` (array)."""
    J = np.asarray(J, dtype=float)
    return sum(c * J**s * pitch_ratio**t * area_ratio**u * blades**v for c, s, t, u, v in _KT_TERMS)


def particulars(ship: Ship) -> dict[str, float]:
    """The main particulars the formulas use: L, B, d [m], C_b, k = 2d/L, m' = m / (0.5 rho L^2 d), x'_G."""
    missing = [k for k in ("B", "d", "D_P", "A_R", "H_R") if getattr(ship, k) is None]
    if missing:
        raise ShipConfigError(
            f"ship config {ship.name!r}: '{missing[0]}' is needed by the empirical MMG prior (identify.prior="
            "empirical uses L, B, d, m, x_G, D_P, A_R, H_R)"
        )
    L, B, d = float(ship.L), float(ship.B), float(ship.d)
    C_b = float(ship.m) / (ship.rho * L * B * d)
    return {
        "L": L,
        "B": B,
        "d": d,
        "C_b": C_b,
        "k": 2.0 * d / L,
        "CbBL": C_b * B / L,
        "m": float(ship.m) / (0.5 * ship.rho * L * L * d),
        "x_G": float(ship.x_G) / L,
    }


def empirical_coefficients(ship: Ship, blades: int = 4, area_ratio: float = 0.55, pitch_ratio: float = 0.7):
    """Every MMGCoefficients value of ``ship`` from its main particulars: {name: (value, source)}."""
    p = particulars(ship)
    L, B, d, C_b, k, CbBL, m, x_G = (p[n] for n in ("L", "B", "d", "C_b", "k", "CbBL", "m", "x_G"))
    LB, dB = L / B, d / B
    YM, KIJ = "Yoshimura & Masumoto 2012", "Kijima et al. 1990"
    m_x = (
        m
        * 0.01
        * (
            0.398
            + 11.97 * C_b * (1 + 3.73 * dB)
            - 2.89 * C_b * LB * (1 + 1.13 * dB)
            + 0.175 * C_b * LB**2 * (1 + 0.541 * dB)
            - 1.107 * LB * dB
        )
    )
    m_y = m * (
        0.882
        - 0.54 * C_b * (1 - 1.6 * dB)
        - 0.156 * (1 - 0.673 * C_b) * LB
        + 0.826 * dB * LB * (1 - 0.678 * dB)
        - 0.638 * C_b * dB * LB * (1 - 0.669 * dB)
    )
    J_z = m * (0.01 * (33 - 76.85 * C_b * (1 - 0.784 * C_b) + 3.43 * LB * (1 - 0.63 * C_b))) ** 2
    out = {
        "m_x": (m_x, "Zhou et al. 1983"),
        "m_y": (m_y, "Zhou et al. 1983"),
        "J_z": (J_z, "Zhou et al. 1983 (added radius of gyration)"),
        "R0": (
            _resistance(ship, p),
            "ITTC-1957 friction, Watanabe form factor, Denny-Mumford wetted surface",
        ),
        "X_vv": (1.15 * CbBL - 0.18, YM),
        "X_vr": (m_y - 1.91 * CbBL + 0.08, YM),
        "X_rr": (-0.085 * CbBL + 0.008 - x_G * m_y, YM),
        "X_vvvv": (-6.68 * CbBL + 1.1, YM),
        "Y_v": (-(0.5 * math.pi * k + 1.4 * CbBL), YM),
        "Y_r": (m_x + 0.5 * CbBL, YM),
        "Y_vvv": (-0.185 * LB + 0.48, YM),
        "Y_vvr": (-0.75, YM),
        "Y_vrr": (-(0.26 * (1 - C_b) * LB + 0.11), YM),
        "Y_rrr": (-0.051, YM),
        "N_v": (-k, YM),
        "N_r": (-0.54 * k + k * k, YM),
        "N_vvv": (-(-0.69 * C_b + 0.66), YM),
        "N_vvr": (1.55 * CbBL - 0.76, YM),
        "N_vrr": (-0.075 * (1 - C_b) * LB - 0.098, YM),
        "N_rrr": (0.25 * CbBL - 0.056, YM),
    }
    k0, k1, k2 = _kt_quadratic(blades, area_ratio, pitch_ratio)
    bseries = (
        f"Wageningen B{blades}-{round(100 * area_ratio)} P/D {pitch_ratio:g} (Oosterveld & van Oossanen 1975)"
    )
    w_P0 = 0.5 * C_b - 0.05
    aspect = ship.H_R**2 / ship.A_R
    out.update(
        {
            "k0": (k0, bseries),
            "k1": (k1, bseries),
            "k2": (k2, bseries),
            "w_P0": (w_P0, "Taylor: 0.5 C_b - 0.05"),
            "t_P": (0.6 * w_P0, "t = 0.6 w (single screw)"),
            "x_P": (-0.5, "propeller at the stern"),
            "wake_model": ("yasukawa2015", "MMG standard drift-angle form"),
            "C1": (2.0, "recovery scale of the exp(-4 beta_P^2) form"),
            "C2_plus": (1.0 / (1.0 - w_P0), "wake vanishes at large drift"),
            "C2_minus": (1.0 / (1.0 - w_P0), "wake vanishes at large drift"),
            "f_alpha": (6.13 * aspect / (aspect + 2.25), "Fujii & Tuda 1961"),
            "epsilon": (-156.2 * CbBL**2 + 41.6 * CbBL - 1.76, KIJ),
            "kappa": (0.55 - 0.8 * CbBL, KIJ),
            "gamma_R_minus": (2.06 * CbBL + 0.14, KIJ),
            "gamma_R_plus": (2.06 * CbBL + 0.14, KIJ),
            "l_R": (-0.9, YM),
            "t_R": (1.0 - (0.28 * C_b + 0.55), KIJ),
            "a_H": (0.627 * C_b - 0.153, "Quadvlieg 2013"),
            "x_H": (-0.45, "Aoki et al. 2006"),
            "x_R": (-0.5, "rudder at the aft perpendicular"),
        }
    )
    return out


def _resistance(ship: Ship, p: dict) -> float:
    """R0' = (1 + k) C_F S / (L d) at the design speed (the MMG straight-ahead resistance, prime system)."""
    L, B, d, C_b = p["L"], p["B"], p["d"], p["C_b"]
    U = ship.U0 if ship.U0_kn is not None else 7.0  # a merchant-ship speed when none is given
    C_F = 0.075 / (math.log10(U * L / KINEMATIC_VISCOSITY) - 2.0) ** 2
    form = -0.095 + 25.6 * C_b / ((L / B) ** 2 * math.sqrt(B / d))
    S = 1.7 * L * d + float(ship.m) / ship.rho / d
    return (1.0 + form) * C_F * S / (L * d)


def _kt_quadratic(blades: int, area_ratio: float, pitch_ratio: float) -> tuple[float, float, float]:
    """k0, k1, k2 of the least-squares quadratic through the B-series K_T over J in [0, 0.8]."""
    J = np.linspace(0.0, 0.8, 81)
    k2, k1, k0 = np.polyfit(J, wageningen_kt(J, pitch_ratio, area_ratio, blades), 2)
    return float(k0), float(k1), float(k2)
