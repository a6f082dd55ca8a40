"""Fixed-lag Kalman smoothing: the best classical estimator of a given lag, the baseline of real-time PINE.

The fixed-lag estimate of sample j at lag l uses the measurements up to j + l: it is the extended RTS
smoother of the data 0..j+l evaluated at j. With the RTS gain C_j = P_j|j F_j+1^T P_j+1|j^-1 (which depends on
the filtered quantities only, not on how far the data reach), the update e_i = x_i|i - x_i|i-1 and the
covariance decrement E_i = P_i|i - P_i|i-1 of the forward pass, the RTS recursion unrolls to

    x_j|k = x_j|j + sum_{i=j+1..k} G_ji e_i,            G_ji = C_j C_j+1 ... C_i-1
    P_j|k = P_j|j + sum_{i=j+1..k} G_ji E_i G_ji^T

so one pass over i = j+1 .. j+L_max gives the estimate of sample j at every lag l <= L_max at once (the
partial sums at i = j + l), and only the rows of the states asked for are carried (rows x n products: a lag
of 300 samples over 12,000 steps takes about a second). At k = T - 1 the sums are the batch RTS smoother
(:func:`pine.ekf.kernel.rts_smoother`, tested to round-off). Samples closer than l to the end of a record get
the estimate of the data that exist (the batch smoother's there).

The kernel walks k forward and keeps C, E, e of the last L_max steps in ring buffers: memory O(L_max n^2), the
form an onboard smoother would run; the forward pass's stored P_k|k, F_k and x_k|k-1 (``store_full``) feed it.
"""

from __future__ import annotations

from collections.abc import Sequence

import numba
import numpy as np

from pine.ekf.filter import EKFDivergedError
from pine.ekf.kernel import STATUS_NOT_PD, STATUS_OK, FilterArrays, _predict_cov, _product_bt, _solve_spd
from pine.schema import FORCES, STD


@numba.njit(cache=True)
def _emit(xs, Pd, rows, j, lag_idx, acc_x, acc_P, out_x, out_var):
    for a in range(rows.shape[0]):
        out_x[lag_idx, j, a] = xs[j, rows[a]] + acc_x[a]
        out_var[lag_idx, j, a] = Pd[j, rows[a]] + acc_P[a]


@numba.njit(cache=True)
def _smooth_one(j, k_end, xs, Pd, rows, lags, ring_C, ring_E, ring_e, L, out_x, out_var):
    """All lags of sample j from the ring buffers (slots i mod L hold C_i-1, E_i, e_i for i <= k_end)."""
    n = xs.shape[1]
    nr = rows.shape[0]
    G = np.zeros((nr, n))
    Gn = np.empty((nr, n))
    GE = np.empty((nr, n))
    acc_x = np.zeros(nr)
    acc_P = np.zeros(nr)
    for a in range(nr):
        G[a, rows[a]] = 1.0
    li = 0
    while li < lags.shape[0] and lags[li] == 0:
        _emit(xs, Pd, rows, j, li, acc_x, acc_P, out_x, out_var)
        li += 1
    for i in range(j + 1, k_end + 1):
        s = i % L
        C = ring_C[s]
        E = ring_E[s]
        e = ring_e[s]
        for a in range(nr):  # G <- G C_i-1
            for c in range(n):
                acc = 0.0
                for b in range(n):
                    g = G[a, b]
                    if g != 0.0:
                        acc += g * C[b, c]
                Gn[a, c] = acc
        G[:, :] = Gn
        for a in range(nr):
            acc = 0.0
            for b in range(n):
                acc += G[a, b] * e[b]
            acc_x[a] += acc
            for c in range(n):
                acc = 0.0
                for b in range(n):
                    acc += G[a, b] * E[b, c]
                GE[a, c] = acc
            acc = 0.0
            for c in range(n):
                acc += GE[a, c] * G[a, c]
            acc_P[a] += acc
        while li < lags.shape[0] and lags[li] == i - j:
            _emit(xs, Pd, rows, j, li, acc_x, acc_P, out_x, out_var)
            li += 1
    while li < lags.shape[0]:  # the record ends before j + lag: the estimate of the data there are
        _emit(xs, Pd, rows, j, li, acc_x, acc_P, out_x, out_var)
        li += 1


@numba.njit(cache=True)
def fixed_lag_kernel(xs, Pd, Ps, Fs, xps, dts, q_density, lags, rows, out_x, out_var):
    """Fixed-lag estimates of ``rows`` of the state at every lag in ``lags`` (ascending samples).

    Args:
        xs, Pd, Ps, Fs, xps: the forward pass (:class:`pine.ekf.kernel.FilterArrays`, ``store_full``):
            (T, n) x_k|k, (T, n) diag P_k|k, (T, n, n) P_k|k, (T, n, n) F_k, (T, n) x_k|k-1.
        dts: (T,) step lengths [s]; q_density: (n,) Q_k = diag(q^2) dt_k.
        lags: (n_lags,) int64 ascending lags [samples]; rows: (n_rows,) int64 state indices.
        out_x, out_var: (n_lags, T, n_rows) filled with x_j|j+l and the diagonal of P_j|j+l.
    Returns:
        (status, step): 0 ok, or STATUS_NOT_PD with the step whose predicted covariance is not positive definite.
    """
    T, n = xs.shape
    Lmax = lags[lags.shape[0] - 1]
    L = max(Lmax, 1)
    ring_C = np.zeros((L, n, n))
    ring_E = np.zeros((L, n, n))
    ring_e = np.zeros((L, n))
    work = np.empty((n, n))
    Pp = np.empty((n, n))
    PFt = np.empty((n, n))
    for k in range(T):
        if k > 0:  # C_k-1, E_k, e_k into slot k mod L
            s = k % L
            F = Fs[k]
            _predict_cov(F, Ps[k - 1], q_density, dts[k], work, Pp)
            _product_bt(Ps[k - 1], F, PFt)
            if not _solve_spd(Pp, PFt, ring_C[s]):
                return STATUS_NOT_PD, k
            for a in range(n):
                ring_e[s, a] = xs[k, a] - xps[k, a]
                for b in range(n):
                    ring_E[s, a, b] = Ps[k, a, b] - Pp[a, b]
        j = k - Lmax
        if j >= 0:
            _smooth_one(j, k, xs, Pd, rows, lags, ring_C, ring_E, ring_e, L, out_x, out_var)
    for j in range(max(T - Lmax, 0), T):
        _smooth_one(j, T - 1, xs, Pd, rows, lags, ring_C, ring_E, ring_e, L, out_x, out_var)
    return STATUS_OK, T


def fixed_lag_arrays(
    filtered: FilterArrays,
    dts: np.ndarray,
    q_density: np.ndarray,
    lags: Sequence[int],
    rows: Sequence[int],
) -> tuple[np.ndarray, np.ndarray, int, int]:
    """(x, var, status, step): fixed-lag estimates (n_lags, T, n_rows) of the state ``rows`` at ``lags``
    [samples, any order; returned in that order] from a forward pass run with ``store_full``."""
    lag_arr = np.asarray(lags, dtype=np.int64)
    if lag_arr.ndim != 1 or len(lag_arr) == 0 or (lag_arr < 0).any():
        raise ValueError(f"lags must be a non-empty list of sample counts >= 0, got {list(lags)}")
    T = filtered.xs.shape[0]
    lag_arr = np.minimum(lag_arr, max(T - 1, 0))  # a lag past the record is the batch smoother
    order = np.argsort(lag_arr, kind="stable")
    sorted_lags = lag_arr[order]
    rows_arr = np.asarray(rows, dtype=np.int64)
    if filtered.Ps.shape[0] != T:
        raise ValueError("the forward pass must keep P, F and the predictions (store_full=True)")
    out_x = np.empty((len(lag_arr), T, len(rows_arr)))
    out_var = np.empty_like(out_x)
    status, step = fixed_lag_kernel(
        filtered.xs,
        filtered.Pd,
        filtered.Ps,
        filtered.Fs,
        filtered.xps,
        np.asarray(dts, dtype=float),
        np.asarray(q_density, dtype=float),
        sorted_lags,
        rows_arr,
        out_x,
        out_var,
    )
    back = np.empty_like(order)
    back[order] = np.arange(len(order))
    return out_x[back], out_var[back], int(status), int(step)


def fixed_lag_smooth(
    res, lags: Sequence[int], states: Sequence[str] = FORCES
) -> dict[int, dict[str, np.ndarray]]:
    """Fixed-lag estimates of an EKF run: {lag [samples]: {name: (T,) estimate, name + "_std": (T,) std}}.

    ``res``: an :class:`pine.ekf.EKFResult` of ``run_ekf(..., keep_filtered=True)``; ``states``: names of
    ``res.state_names`` (default the forces X, Y, N [N, N, N m]). Lag 0 is the forward filter, a lag at least
    the record's length the batch RTS smoother."""
    if res.filtered is None:
        raise ValueError("fixed-lag smoothing needs the forward pass: run_ekf(..., keep_filtered=True)")
    if res.hull is not None and tuple(states) != FORCES:
        raise ValueError("the model-based filter's fixed-lag smoother gives the forces X, Y, N only")
    # the model-based filter keeps the model's residual: u, v, r and it at each lag give the total forces
    names = list(states) if res.hull is None else [*res.state_names[:9]]
    rows = [res.state_names.index(s) for s in names]
    x, var, status, step = fixed_lag_arrays(res.filtered, res.dts, res.q_density, lags, rows)
    if status != STATUS_OK:
        raise EKFDivergedError(
            f"fixed-lag smoother: the predicted covariance at step {step} is not positive definite; check ekf.Q"
        )
    out: dict[int, dict[str, np.ndarray]] = {}
    for li, lag in enumerate(lags):
        xl, sd = x[li], np.sqrt(np.maximum(var[li], 0.0))
        if res.hull is not None:
            forces, std = res.hull.total(res.mass, xl, var[li], res.controls)
            xl, sd = np.concatenate([xl[:, :6], forces], axis=1), np.concatenate([sd[:, :6], std], axis=1)
        col = {s: names.index(s) for s in states}
        est = {}
        for s in states:
            est[s] = xl[:, col[s]].copy()
            est[s + STD] = sd[:, col[s]].copy()
        out[int(lag)] = est
    return out
