"""The sea current of a voyage and the water-relative velocities PINE sees (issue 23).

When the log has speed through water (``stw``: NMEA VHW, NMEA 2000 PGN 128259) and ``voyage.current`` allows it
(``auto``: when STW is present; ``on``: a log without STW is refused; ``off``), the current filter
(:func:`pine.ekf.current.run_current_filter`) runs over the whole voyage before the force EKF, on the states'
over-ground surge u and heading psi, and :func:`with_current` adds to the states ``c_north``, ``c_east`` [m/s,
grid frame], ``c_north_std``, ``c_east_std``, ``log_scale`` [-], ``log_scale_std``, ``log_offset``,
``log_offset_std`` [m/s] and the water-relative ``u_water``, ``v_water`` = u - c_u, v - c_v, the current turned
into body axes at psi.

What each part of the model needs:

* eq. 1-3 (the force EKF and its pseudo-labels) stay over ground: Newton's law holds in the earth frame, the
  EKF's kinematics dx/dt = u cos psi - v sin psi are over-ground, and the total force they give is the truth's
  (the synthetic truth is eq. 1-3 on the over-ground motion). For a constant current eq. 1-3 over ground and
  through water give the same force (the body-axis current turns with the ship, d c_u/dt = r c_v, and those
  terms cancel); for a changing one they differ by m dc/dt, the current's own acceleration, which is part of
  the total force (for a tide, 0.5 m/s over 6 h, m x 7e-5 m/s^2).
* The network's inputs are water-relative: the hull, propeller and rudder forces of a maneuvering model depend
  on the velocity through the water, not over ground. :func:`water_relative` replaces u, v (and u_raw, v_raw,
  u_rts, v_rts) of the EKF-labelled, smoothed pieces by the water-relative ones and keeps the over-ground ones
  as u_ground, v_ground. The L_p physics targets, computed from the same u, v, then use the water-relative motion: they miss
  m dc/dt of the *estimated* current, small after the filter has settled; the L_d labels keep it.
"""

from __future__ import annotations

import numpy as np
import pandas as pd
from scipy.ndimage import gaussian_filter1d

from pine.config.voyage import VoyageConfig
from pine.ekf.current import STATES, run_current_filter
from pine.errors import ConfigError, VoyageInputError
from pine.schema import GROUND as GROUND_SUFFIX
from pine.schema import KNOT, RAW, RTS, STD, STW, TRUE
from pine.voyage.frames import earth_to_body

MODES = ("auto", "on", "off")
CURRENT = STATES[:2]  # c_north, c_east
WATER = ("u_water", "v_water")
GROUND = ("u" + GROUND_SUFFIX, "v" + GROUND_SUFFIX)
FILTERED = (
    "_filtered"  # the forward filter's current (c_north_filtered, ...), when the estimate is RTS-smoothed
)
# the columns the current adds to a table (and water_relative's over-ground u, v)
COLUMNS = (
    *(n + sfx for n in STATES for sfx in ("", STD)),
    *(c + sfx for c in CURRENT for sfx in (FILTERED, TRUE)),
    *WATER,
    *GROUND,
)
FIRST_S = 600.0  # [s] the filter's settling stretch, scored apart


def current_wanted(states: pd.DataFrame, vcfg: VoyageConfig, source: str) -> bool:
    """Whether ``voyage.current`` asks for the current on these states: ``auto`` when they carry STW, ``on``
    (refused in one line naming the file without STW), ``off``."""
    mode = str(vcfg.current).lower()
    if mode not in MODES:
        raise ConfigError(f"voyage.current={vcfg.current!r}: choose one of {list(MODES)}")
    has_stw = STW in states and bool(np.isfinite(states[STW].to_numpy(float)).any())
    if mode == "on" and not has_stw:
        raise VoyageInputError(
            source,
            "voyage.current=on needs the speed through water (STW: NMEA VHW or NMEA 2000 PGN 128259), and the log "
            "has none; use voyage.current=auto or off",
        )
    return has_stw and mode != "off"


def with_current(
    states: pd.DataFrame, vcfg: VoyageConfig, source: str, metrics: dict, notes: list
) -> pd.DataFrame:
    """The states with the current estimate (module doc) when :func:`current_wanted`, else unchanged (a note
    says the forces are over ground). ``metrics`` gets ``current/*``; ``notes`` what the data could resolve."""
    if not current_wanted(states, vcfg, source):
        why = "no STW in the log" if STW not in states else "voyage.current=off"
        notes.append(f"forces from over-ground velocities ({why}): no current estimated")
        metrics["current/estimated"] = 0.0
        return states
    cfg = vcfg.current_filter
    res = run_current_filter(
        states["t"].to_numpy(float),
        states["u"].to_numpy(float),
        states["psi"].to_numpy(float),
        states[STW].to_numpy(float),
        cfg,
        use=~states["low_speed"].to_numpy(bool),
        v=states["v"].to_numpy(float),
        r=states["r"].to_numpy(float),
    )
    out = states.copy()
    for j, name in enumerate(STATES):
        out[name] = res.x[:, j]
        out[name + STD] = res.std[:, j]
    for j, name in enumerate(CURRENT):  # the forward filter's, scored beside the smoothed one
        out[name + FILTERED] = res.x_filtered[:, j]
    c_u, c_v = earth_to_body(res.x[:, 0], res.x[:, 1], out["psi"].to_numpy(float))
    out[WATER[0]] = out["u"].to_numpy(float) - c_u
    out[WATER[1]] = out["v"].to_numpy(float) - c_v
    out.attrs = dict(states.attrs)
    _report(out, res, cfg.sigma_kn * KNOT, metrics, notes)
    return out


def _report(states: pd.DataFrame, res, prior: float, metrics: dict, notes: list) -> None:
    """The current's metrics and notes: the mean estimate, its std at the end, the share of the voyage where a
    component's std stayed near its prior (> 0.8 prior: the data did not resolve it), the log error."""
    c = res.x[:, :2]
    std = res.std[:, :2]
    unresolved = (std > 0.8 * prior).any(axis=1).mean()
    speed = np.hypot(c[:, 0], c[:, 1])
    metrics.update(
        {
            "current/estimated": 1.0,
            "current/speed_mean_ms": float(np.mean(speed)),
            "current/speed_max_ms": float(np.max(speed)),
            "current/c_north_std_final_ms": float(std[-1, 0]),
            "current/c_east_std_final_ms": float(std[-1, 1]),
            "current/unresolved_fraction": float(unresolved),
            "current/log_scale": float(res.x[-1, 2]),
            "current/log_scale_std": float(res.std[-1, 2]),
            "current/log_offset_kn": float(res.x[-1, 3] / KNOT),
            "current/updates": float(res.updates),
            "current/rejected": float(res.rejected),
            "current/nis": res.nis,
        }
    )
    notes.append(
        f"forces from water-relative velocities, current estimated from STW ({res.updates} readings, "
        f"{res.rejected} outside the gate, NIS {res.nis:.2f}): mean {np.mean(speed):.2f} m/s, max "
        f"{np.max(speed):.2f} m/s; at the end c_N {c[-1, 0]:+.2f} +- {std[-1, 0]:.2f}, c_E {c[-1, 1]:+.2f} +- "
        f"{std[-1, 1]:.2f} m/s; log scale error {res.x[-1, 2]:+.2%} +- {res.std[-1, 2]:.2%}, offset "
        f"{res.x[-1, 3] / KNOT:+.2f} kn; the EKF labels stay over ground (eq. 1-3), PINE sees u, v through the water"
    )
    if unresolved > 0.05:
        notes.append(
            f"current: for {unresolved:.0%} of the voyage a component's std stayed near its prior "
            f"({prior:.2f} m/s): STW sees the current along the heading only, so without heading changes the "
            "cross-heading component is not resolved (its estimate stays near zero there)"
        )


def score_current(states: pd.DataFrame, metrics: dict) -> None:
    """With the truth's current at the state times (``c_north_true``, ``c_east_true``): the RMSE of the vector
    [m/s] in the first :data:`FIRST_S` seconds of each segment and after them, and after them along the heading
    (what STW sees) and across it (seen only through heading changes); of the estimate used and of the
    forward filter's (``current/filtered_*``)."""
    need = [*CURRENT, *(c + TRUE for c in CURRENT)]
    if not all(c in states for c in need):
        return
    _score(states, "", metrics)
    _score(states, FILTERED, metrics)


def _score(states: pd.DataFrame, suffix: str, metrics: dict) -> None:
    """:func:`score_current` of the estimate ``c_north<suffix>``, ``c_east<suffix>`` as ``current/<what>``
    (``current/filtered_<what>`` for the forward filter's)."""
    pre = "current/" + ("filtered_" if suffix else "")
    dN, dE = (states[c + suffix].to_numpy(float) - states[c + TRUE].to_numpy(float) for c in CURRENT)
    along, across = earth_to_body(dN, dE, states["psi"].to_numpy(float))
    err = np.hypot(dN, dE)  # vector error [m/s]
    t0 = states.groupby("segment")["t"].transform("min").to_numpy(float)
    first = states["t"].to_numpy(float) - t0 < FIRST_S
    ok = np.isfinite(err)
    rms = lambda a, sel: float(np.sqrt(np.mean(a[sel & ok] ** 2)))  # noqa: E731
    for name, sel in (("first_10min", first), ("after_10min", ~first)):
        if (sel & ok).any():
            metrics[f"{pre}rmse_{name}_ms"] = rms(err, sel)
    if (~first & ok).any():
        metrics[f"{pre}rmse_along_heading_after_10min_ms"] = rms(along, ~first)
        metrics[f"{pre}rmse_across_heading_after_10min_ms"] = rms(across, ~first)


def water_relative(piece: pd.DataFrame, psi_sigma: float = 0.0) -> pd.DataFrame:
    """A piece as PINE sees it with the current: u, v (and u_raw, v_raw, u_rts, v_rts when present) through the
    water, the over-ground u, v kept as u_ground, v_ground (module doc). A piece without the current is returned
    as it is.

    Applied after ``voyage.smooth``, with the current turned into body axes at the heading smoothed like r
    (``psi_sigma`` [samples], the Gaussian sigma of r; 0: psi as it is): PINE's body-frame accelerations
    du - v r, dv + u r then equal the over-ground ones less the current's own acceleration, because the body-axis
    current turns at the rate r the features use (d c_u/dt = r c_v). Removing the current before the smoothing
    instead smooths u, v, r at different widths and leaves r c_v at every turn as a spurious surge acceleration
    (66 h synthetic voyage: PINE test X R^2 0.42, Y 0.980 against 0.94, 0.986 without any current)."""
    if WATER[0] not in piece:
        return piece
    out = piece.copy()
    psi = out["psi"].to_numpy(float)
    if psi_sigma > 0:
        psi = gaussian_filter1d(psi, psi_sigma, mode="nearest")
    c_u, c_v = earth_to_body(out[CURRENT[0]].to_numpy(float), out[CURRENT[1]].to_numpy(float), psi)
    for vel, ground, cb in zip(("u", "v"), GROUND, (c_u, c_v)):
        out[ground] = out[vel]
        for col in (vel, vel + RAW, vel + RTS):
            if col in out:
                out[col] = out[col].to_numpy(float) - cb
    out[WATER[0]], out[WATER[1]] = out["u"], out["v"]
    return out
