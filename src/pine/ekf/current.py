"""The sea current from the speed through water: a small EKF run before the force EKF (issue 23).

State (filterpy naming) x = [g c_N, g c_E, k, b] (4,): the uniform current c in the voyage's earth frame
(x North, y East of the projected grid, the frame of the states' ``x``, ``y``, ``psi``) [m/s] times the speed
log's gain g = 1 + k, the log's scale error k [-] and its offset b [m/s]. Known inputs: the over-ground surge
u [m/s] and the heading psi [rad] of the states. Measurement (scalar), a speed log that measures along the keel:

    z = STW = (1 + k) (u - c_u(psi)) + b = u + k u - (g c)_u + b,   c_u = c_N cos psi + c_E sin psi,
    H = [-cos psi, -sin psi, u, 1]   (1, 4),

linear in x: with g c as the state the filter is an exact Kalman filter (with c itself the measurement is
bilinear in k and c; that EKF, linearized on a straight leg where k, c_u and b are one number to the data,
drifted along that direction and was overconfident about it: k = -70 % after 24 h of the synthetic voyage).
Reported: c = (g c) / (1 + k), its std to first order in the covariance of (g c, k). Process: g c_N, g c_E
first-order Gauss-Markov (time constant tau, stationary std sigma), k and b slow random walks;
F = diag(a, a, 1, 1), a = exp(-dt / tau), Q = diag(sigma^2 (1 - a^2), sigma^2 (1 - a^2), q_k dt, q_b dt);
the update in Joseph form P = (I - K H) P (I - K H)^T + K R K^T, R = sigma_stw^2.

Readings are averaged over blocks of ``average_s`` seconds (u, STW, cos psi, sin psi; one update at the
block's last sample): u is a noisy regressor of k (0.026 m/s per 1 Hz sample on the synthetic log), and
on a steady leg its noise is most of its variation, which an update per sample reads as a log gain going to
zero (k -> -1: the errors-in-variables bias of a slope); the block mean has sqrt(n) less noise, and the
readings of one block are not counted as independent.

The drift reading (``drift_sigma_kn`` > 0, with the states' v and r): on a steady leg (every |r| of a block
below ``steady_rot_deg_min``) a ship without leeway does not move sideways through the water, so the block's
mean over-ground sway is the cross-heading current, z_v = c_v(psi) = (g c)_v / g, R = drift_sigma^2 (the
leeway it allows): an EKF step, linearized at x (g = 1 + k is within a few percent of 1). Wind makes leeway, and
that enters the cross-heading current: raise ``drift_sigma_kn`` for a windy log, or 0 to read STW alone.

Observability. One STW reading sees the current only along the heading. On a straight leg at one speed the
STW readings give c_u + b / (1 + k) - k u / (1 + k) as one number: without the drift reading the
cross-heading component has H = 0, so its variance stays at the Gauss-Markov prior sigma^2 (its std is
reported: ~sigma means "not seen"), and the along-heading current, k and b separate only through the prior. Heading changes (a turn, a zigzag, the legs of
a route) make both components observable, because the same earth-frame current projects differently on each
heading (the drift reading does for the cross component on every steady leg); speed changes separate the scale k (multiplies u) from the offset b and the current. Where the data
do not resolve a state its std stays near its prior: pine.voyage.prepare writes that into the voyage notes.

Offline (``smoother: rts``, the default) the forward pass is followed by a Rauch-Tung-Striebel smoother: the
forward estimate steps at each block's update, and PINE's water-relative u, v would carry those steps as
accelerations (on the 66 h synthetic voyage PINE's test X R^2 fell from 0.96 over ground to -2.5 with them);
the smoothed current is continuous and uses the later heading changes for the earlier stretch too.

The kernel is compiled (numba): 4 x 4 per step.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba
import numpy as np

from pine.config.voyage import CurrentFilter
from pine.errors import ConfigError
from pine.schema import KNOT

STATES = ("c_north", "c_east", "log_scale", "log_offset")  # the state names, as the states table's columns
GATE_SIGMA = 5.0  # an STW innovation beyond this many sigma of S is not used (counted)


@dataclass
class CurrentResult:
    """Output of :func:`run_current_filter` for T samples.

    ``x`` (T, 4): [c_N, c_E [m/s], k [-], b [m/s]], RTS-smoothed (``cfg.smoother=rts``, offline: each estimate
    uses the whole voyage) or the forward filter's after the sample's update (``none``); ``std`` (T, 4): their
    standard deviations, same units; ``x_filtered`` (T, 4): the forward filter's, always;
    ``P`` (4, 4): the last filtered covariance of the state [g c_N, g c_E, k, b]; ``updates``: samples whose
    STW updated the filter; ``rejected``: readings outside the innovation gate; ``nis``: mean normalized
    innovation squared of the updates (1 when the noise model fits)."""

    x: np.ndarray
    std: np.ndarray
    x_filtered: np.ndarray
    P: np.ndarray
    updates: int
    rejected: int
    nis: float


def initial(cfg: CurrentFilter) -> tuple[np.ndarray, np.ndarray]:
    """(x0 (4,), P0 (4, 4)): zero current, no log error, the priors of ``cfg`` (SI)."""
    sc = cfg.sigma_kn * KNOT
    P0 = np.diag([sc**2, sc**2, cfg.scale_sigma**2, (cfg.offset_sigma_kn * KNOT) ** 2])
    return np.zeros(4), P0


def run_current_filter(
    t: np.ndarray,
    u: np.ndarray,
    psi: np.ndarray,
    stw: np.ndarray,
    cfg: CurrentFilter,
    use: np.ndarray | None = None,
    v: np.ndarray | None = None,
    r: np.ndarray | None = None,
) -> CurrentResult:
    """Filter the current and the log error along one track.

    Args:
        t: sample times (T,) [s], increasing (gaps allowed: the current forgets towards its prior over them).
        u: over-ground surge (T,) [m/s] (states ``u``, eq. 4); psi: heading (T,) [rad, grid: the states' psi].
        stw: speed through water (T,) [m/s], NaN = no reading (prediction only).
        cfg: tau, sigmas and drifts (:class:`pine.config.voyage.CurrentFilter`, knots at the edge).
        use: (T,) bool, False where a reading is not to be used (e.g. low speed); None = every finite one.
        v, r: over-ground sway (T,) [m/s] and yaw rate (T,) [rad/s] for the drift reading
            (``cfg.drift_sigma_kn`` > 0, module doc); None: STW alone.

    Returns:
        :class:`CurrentResult`.
    """
    t, u, psi, z = (np.ascontiguousarray(a, dtype=float) for a in (t, u, psi, stw))
    ok = np.isfinite(z) & np.isfinite(u) & np.isfinite(psi)
    if use is not None:
        ok &= np.asarray(use, bool)
    zv, okv = _drift_readings(t, psi, v, r, ok, cfg)
    u, cpsi, spsi, z, ok = _block_means(t, u, psi, z, ok, cfg.average_s)
    x0, P0 = initial(cfg)
    sc = cfg.sigma_kn * KNOT
    q = np.array(
        [sc**2, (cfg.scale_drift**2) / 3600.0, (cfg.offset_drift_kn * KNOT) ** 2 / 3600.0, cfg.tau_s]
    )
    R = np.array([(cfg.stw_sigma_kn * KNOT) ** 2, (cfg.drift_sigma_kn * KNOT) ** 2])
    if cfg.smoother not in ("rts", "none"):
        raise ConfigError(f"voyage.current_filter.smoother={cfg.smoother!r}: choose rts or none")
    xf, Pf, xp, Pp, a, stats = _filter(t, u, cpsi, spsi, z, ok, zv, okv, x0, P0, q, R, GATE_SIGMA)
    Xf, Sf = _physical(xf, Pf)
    X, S = _physical(*_rts(xf, Pf, xp, Pp, a)) if cfg.smoother == "rts" else (Xf, Sf)
    n_up = int(stats[0])
    nis = float(stats[2] / n_up) if n_up else float("nan")
    return CurrentResult(X, S, Xf, Pf[-1].copy(), n_up, int(stats[1]), nis)


def _physical(x: np.ndarray, P: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """[g c_N, g c_E, k, b] (T, 4) with covariances (T, 4, 4) as [c_N, c_E, k, b] and their std (T, 4):
    c = (g c) / g, g = 1 + k, var(c_j) = (var(g c_j) - 2 c_j cov(g c_j, k) + c_j^2 var(k)) / g^2 (first order)."""
    g = 1.0 + x[:, 2]
    X = x.copy()
    S = np.sqrt(np.maximum(np.diagonal(P, axis1=1, axis2=2), 0.0))
    for j in range(2):
        c = x[:, j] / g
        X[:, j] = c
        var = P[:, j, j] - 2.0 * c * P[:, j, 2] + c * c * P[:, 2, 2]
        S[:, j] = np.sqrt(np.maximum(var, 0.0)) / np.abs(g)
    return X, S


@numba.njit(cache=True)
def _rts(xf, Pf, xp, Pp, a):
    """Rauch-Tung-Striebel backward pass: xs, Ps (T, 4), (T, 4, 4) from the filtered xf, Pf and the predicted
    xp, Pp (row i: predicted to sample i from i - 1), F_i = diag(a_i, a_i, 1, 1) from sample i - 1 to i."""
    T = xf.shape[0]
    xs = xf.copy()
    Ps = Pf.copy()
    F = np.eye(4)
    for i in range(T - 2, -1, -1):
        F[0, 0] = a[i + 1]
        F[1, 1] = a[i + 1]
        C = Pf[i] @ F.T @ np.linalg.inv(Pp[i + 1])
        xs[i] = xf[i] + C @ (xs[i + 1] - xp[i + 1])
        Ps[i] = Pf[i] + C @ (Ps[i + 1] - Pp[i + 1]) @ C.T
    return xs, Ps


def _drift_readings(t, psi, v, r, ok, cfg: CurrentFilter) -> tuple[np.ndarray, np.ndarray]:
    """(z_v (T,) [m/s], ok_v (T,) bool): the drift readings, the block means of the over-ground sway v over
    blocks of ``average_s`` whose every used sample has |r| below ``steady_rot_deg_min`` (a steady leg), at
    the block's last sample; none without v and r or with ``drift_sigma_kn`` = 0."""
    T = len(t)
    if v is None or r is None or not cfg.drift_sigma_kn > 0:
        return np.zeros(T), np.zeros(T, dtype=bool)
    v, r = np.asarray(v, dtype=float), np.asarray(r, dtype=float)
    steady = ok & np.isfinite(v) & np.isfinite(r)
    limit = cfg.steady_rot_deg_min * math.pi / 180.0 / 60.0
    if not cfg.average_s > 0:
        good = steady & (np.abs(r) < limit)
        return np.where(good, v, 0.0), good
    block = np.floor((t - t[0]) / cfg.average_s).astype(np.int64)
    idx = np.flatnonzero(steady)
    zv, okv = np.zeros(T), np.zeros(T, dtype=bool)
    if not len(idx):
        return zv, okv
    b = block[idx]
    n = np.bincount(b)
    turning = np.bincount(b, (np.abs(r[idx]) >= limit).astype(float), minlength=len(n))
    mean_v = np.bincount(b, v[idx], minlength=len(n)) / np.maximum(n, 1)
    last = np.r_[b[1:] != b[:-1], True]
    keep = idx[last]
    good = turning[b[last]] == 0
    zv[keep[good]] = mean_v[b[last]][good]
    okv[keep[good]] = True
    return zv, okv


def _block_means(t, u, psi, z, ok, average_s: float):
    """(u, cos psi, sin psi, z, ok), arrays (T,): the means of u, cos psi, sin psi and z over the ``ok``
    samples of each block of ``average_s`` seconds at the block's last ``ok`` sample, which alone stays ``ok``
    (the measurement is linear in them, so a block's mean reading is exact for a state constant over it)."""
    cpsi, spsi = np.cos(psi), np.sin(psi)
    if not average_s > 0:
        return u, cpsi, spsi, z, ok
    block = np.floor((t - t[0]) / average_s).astype(np.int64)
    idx = np.flatnonzero(ok)
    if not len(idx):
        return u, cpsi, spsi, z, ok
    b = block[idx]
    n = np.bincount(b)
    last = np.r_[b[1:] != b[:-1], True]  # the last ok sample of its block
    keep = idx[last]
    out = []
    for a in (u, cpsi, spsi, z):
        a2 = a.copy()
        a2[keep] = (np.bincount(b, a[idx]) / np.maximum(n, 1))[b[last]]
        out.append(a2)
    ok2 = np.zeros_like(ok)
    ok2[keep] = True
    return (*out, ok2)


@numba.njit(cache=True)
def _scalar_update(x, P, H, nu, R, gate, stats, PH, K, A, B):
    """One scalar measurement update of x (4,), P (4, 4) with row H (4,), innovation nu and variance R (Joseph
    form), unless nu^2 > gate^2 S (counted in stats[1]); stats = [updates, rejected, sum of NIS]."""
    s = R
    for j in range(4):
        acc = 0.0
        for m in range(4):
            acc += P[j, m] * H[m]
        PH[j] = acc
        s += H[j] * acc
    if nu * nu > gate * gate * s:
        stats[1] += 1.0
        return
    stats[0] += 1.0
    stats[2] += nu * nu / s
    for j in range(4):
        K[j] = PH[j] / s
        x[j] += K[j] * nu
    for j in range(4):  # A = I - K H
        for m in range(4):
            A[j, m] = (1.0 if j == m else 0.0) - K[j] * H[m]
    for j in range(4):  # B = A P
        for m in range(4):
            acc = 0.0
            for n in range(4):
                acc += A[j, n] * P[n, m]
            B[j, m] = acc
    for j in range(4):  # P = B A^T + K R K^T
        for m in range(4):
            acc = 0.0
            for n in range(4):
                acc += B[j, n] * A[m, n]
            P[j, m] = acc + K[j] * R * K[m]


@numba.njit(cache=True)
def _filter(t, u, cpsi, spsi, z, ok, zv, okv, x0, P0, q, R, gate):
    """The forward pass: x = [g c_N, g c_E, k, b], P predicted to each sample and updated by its STW and, on a
    steady leg, its drift reading (Joseph form); see the module doc. R = [STW variance, drift variance] [m^2/s^2];
    q = [sigma_c^2, q_k [1/s], q_b [m^2/s^3], tau [s]]. Returns the filtered xf (T, 4), Pf (T, 4, 4), the
    predicted xp, Pp (row 0: the prior), a (T,) the Gauss-Markov factor from the previous sample, [updates,
    rejected, sum of NIS] over both readings."""
    T = len(t)
    xf = np.empty((T, 4))
    Pf = np.empty((T, 4, 4))
    xp = np.empty((T, 4))
    Pp = np.empty((T, 4, 4))
    av = np.ones(T)
    x = x0.copy()
    P = P0.copy()
    stats = np.zeros(3)
    Hk = np.empty(4)
    PH = np.empty(4)
    K = np.empty(4)
    A = np.empty((4, 4))
    B = np.empty((4, 4))
    for i in range(T):
        if i > 0:
            dt = t[i] - t[i - 1]
            a = math.exp(-dt / q[3])
            x[0] *= a
            x[1] *= a
            for j in range(4):  # F P F^T with F = diag(a, a, 1, 1)
                fj = a if j < 2 else 1.0
                for m in range(4):
                    fm = a if m < 2 else 1.0
                    P[j, m] *= fj * fm
            P[0, 0] += q[0] * (1.0 - a * a)
            P[1, 1] += q[0] * (1.0 - a * a)
            P[2, 2] += q[1] * dt
            P[3, 3] += q[2] * dt
            av[i] = a
        xp[i] = x
        Pp[i] = P
        if ok[i]:
            Hk[0], Hk[1], Hk[2], Hk[3] = -cpsi[i], -spsi[i], u[i], 1.0
            nu = z[i] - u[i] - (Hk[0] * x[0] + Hk[1] * x[1] + Hk[2] * x[2] + x[3])
            _scalar_update(x, P, Hk, nu, R[0], gate, stats, PH, K, A, B)
        if okv[i]:
            # v_ground = v_water + c_v with v_water ~ 0 on a steady leg: z_v = (g c)_v / g, g = 1 + k,
            # linearized at x (an EKF step: k is a few percent, so the row is nearly the exact projection)
            g = 1.0 + x[2]
            cv = -spsi[i] * x[0] + cpsi[i] * x[1]
            Hk[0], Hk[1], Hk[2], Hk[3] = -spsi[i] / g, cpsi[i] / g, -cv / (g * g), 0.0
            _scalar_update(x, P, Hk, zv[i] - cv / g, R[1], gate, stats, PH, K, A, B)
        xf[i] = x
        Pf[i] = P
    return xf, Pf, xp, Pp, av, stats
