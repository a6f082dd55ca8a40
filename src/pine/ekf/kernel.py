"""The ``fast`` engine: the whole EKF (and RTS smoother) in numba-compiled loops.

State layout (n = 6 + 3 * order), SI units::

    x = [u, v, r, x, y, psi,  X, Y, N,  X', Y', N',  X'', Y'', N'', ...]
         m/s m/s rad/s m m rad  N N Nm  N/s ...

force level j (0 = the force, j = its j-th time derivative) of component c (0 X, 1 Y, 2 N) sits at
index ``6 + 3 j + c``; the highest level is driven by white noise (eq. 7 for order 3).

The dynamics rows (du, dv, dr) come from :func:`pine.physics.motion_from_forces` (eq. 1-3, compiled
here with ``numba.njit``); their partial derivatives are taken by complex-step differentiation of that
same function, which is exact to round-off for this polynomial (no subtraction, step 1e-30), so eq. 1-3
exist only in ``pine.physics``.  The discrete transition is one classical RK4 step over dt; its
Jacobian F is propagated analytically through the four RK4 stages (chain rule), so F is the exact
derivative of the discrete map.  RK4 is exact for the nilpotent force chain up to order 4.

Errors are returned as status codes (numba cannot build messages); :mod:`pine.ekf.filter` raises.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numba
import numpy as np
from numba.extending import register_jitable

from pine.physics import forces_from_motion, motion_from_forces
from pine.schema import STATE_COLUMNS
from pine.simulator.mmg import MMGParams, accelerations

_mff = numba.njit(cache=True, inline="always")(motion_from_forces)
_ffm = numba.njit(cache=True, inline="always")(forces_from_motion)

CS_STEP = 1e-30  # complex-step size: the imaginary part carries the derivative, exact to round-off

STATUS_OK = 0
STATUS_NONFINITE_STATE = 1
STATUS_NOT_PD = 2
STATUS_S_NOT_PD = 3

NZ = len(STATE_COLUMNS)  # measurements z = [u, v, r, x, y, psi], H = [I_6 0]


class HullKernel(NamedTuple):
    """The ship's model as the kernel reads it: its MMG numbers and, per force (X, Y, N), 1.0 where the
    model's force enters (the force state is then its residual) or 0.0 where the force state is the force."""

    params: MMGParams
    weights: tuple[float, float, float]


# The filter without the ship's model: a placeholder for the (unused) MMG numbers and no controls.
NO_HULL = HullKernel(MMGParams(*([0.0] * (len(MMGParams._fields) - 1)), False), (0.0, 0.0, 0.0))
NO_CONTROLS = np.empty((0, 2))


class FilterArrays(NamedTuple):
    """What an engine fills over T steps of n states (SI units of the state layout above). Without
    ``store_full`` the smoother's inputs Ps, Fs, xps have length 1 (unused)."""

    xs: np.ndarray  # (T, n) filtered states x_k|k
    Pd: np.ndarray  # (T, n) diagonal of P_k|k
    Ps: np.ndarray  # (T, n, n) P_k|k (store_full)
    Fs: np.ndarray  # (T, n, n) transition Jacobians F_k, F_0 = I (store_full)
    xps: np.ndarray  # (T, n) predictions x_k|k-1 (store_full)
    innov: np.ndarray  # (T, 6) innovations y_k, NaN where the update was skipped
    nis: np.ndarray  # (T,) normalised innovation squared y^T S^-1 y, NaN where skipped
    nll: np.ndarray  # (T,) innovation negative log-likelihood, NaN where skipped
    updated: np.ndarray  # (T,) int64, 1 where the update ran


def filter_arrays(T: int, n: int, store_full: bool) -> FilterArrays:
    """Empty :class:`FilterArrays` for T steps and n states."""
    full = T if store_full else 1
    return FilterArrays(
        xs=np.empty((T, n)),
        Pd=np.empty((T, n)),
        Ps=np.empty((full, n, n)),
        Fs=np.empty((full, n, n)),
        xps=np.empty((full, n)),
        innov=np.empty((T, NZ)),
        nis=np.empty(T),
        nll=np.empty(T),
        updated=np.zeros(T, dtype=np.int64),
    )


@numba.njit(cache=True)
def wrap_angle(a):
    """Angle wrapped to (-pi, pi]."""
    return a - 2.0 * math.pi * math.ceil((a - math.pi) / (2.0 * math.pi))


@numba.njit(cache=True, inline="always")
def hull_forces_at(hull, m, I_zz, x_G, u, v, r, delta, n):
    """The ship model's total hydrodynamic forces (X, Y, N) [N, N, N m] of eq. 1-3: the MMG accelerations of
    ``hull`` (:class:`pine.simulator.mmg.MMGParams`) at u, v, r with rudder delta [rad] and revolutions n
    [rps], through eq. 1-3 with the filter's mass properties."""
    du, dv, dr = accelerations(hull, u, v, r, delta, n)
    return _ffm(m, I_zz, x_G, u, v, r, du, dv, dr)


@numba.njit(cache=True, inline="always")
def _total_forces(x, m, I_zz, x_G, hull, c):
    """(X, Y, N) acting at state x: the force states, plus the ship model's forces (those ``hull.weights``
    selects) at the controls c = [delta, n] when c is given (those force states are then the model's residual)."""
    X, Y, N = x[6], x[7], x[8]
    if c.shape[0] > 0:
        Xm, Ym, Nm = hull_forces_at(hull.params, m, I_zz, x_G, x[0], x[1], x[2], c[0], c[1])
        w = hull.weights
        X, Y, N = X + w[0] * Xm, Y + w[1] * Ym, N + w[2] * Nm
    return X, Y, N


@numba.njit(cache=True)
def f_cont(x, m, I_zz, x_G, order, hull, c, out):
    """Continuous-time process model dx/dt (no noise) into ``out`` (n,); with the controls c = [delta, n]
    (2,) the forces are the ship model's (:class:`HullKernel`) plus the force states (:func:`_total_forces`),
    c of length 0: none."""
    X, Y, N = _total_forces(x, m, I_zz, x_G, hull, c)
    du, dv, dr = _mff(m, I_zz, x_G, x[0], x[1], x[2], X, Y, N)
    c = math.cos(x[5])
    s = math.sin(x[5])
    out[0] = du
    out[1] = dv
    out[2] = dr
    out[3] = x[0] * c - x[1] * s  # North
    out[4] = x[0] * s + x[1] * c  # East
    out[5] = x[2]
    for j in range(order - 1):
        for k in range(3):
            out[6 + 3 * j + k] = x[6 + 3 * (j + 1) + k]
    for k in range(3):
        out[6 + 3 * (order - 1) + k] = 0.0


@numba.njit(cache=True, inline="always")
def _cs_column(m, I_zz, x_G, u, v, r, X, Y, N, h, col, A):
    du, dv, dr = _mff(m, I_zz, x_G, u, v, r, X, Y, N)
    A[0, col] = du.imag / h
    A[1, col] = dv.imag / h
    A[2, col] = dr.imag / h


@register_jitable
def model_steps(u, L):
    """The central-difference steps (h_u, h_v, h_r) [m/s, m/s, rad/s] of the ship model's derivatives at surge
    u [m/s] for ship length L [m]: the filter's Jacobian and the std of its total forces (pine.ekf.hull) use
    the same. Floats here, numpy arrays from pine.ekf.hull."""
    h = 1e-6 * np.maximum(1.0, np.abs(u))
    return h, h, h / max(L, 1e-9)


@numba.njit(cache=True)
def _add_hull_columns(x, m, I_zz, x_G, hull, c, A):
    """A[:3, :3] += d(du, dv, dr)/d(X, Y, N) d(X_m, Y_m, N_m)/d(u, v, r): the ship model's forces through
    eq. 1-3, by central differences (the MMG has branches and arctan2, which complex steps do not pass)."""
    p, w = hull.params, hull.weights
    steps = model_steps(x[0], p.L)
    xp = x.copy()
    xm = x.copy()
    for j in range(3):
        xp[j] = x[j] + steps[j]
        xm[j] = x[j] - steps[j]
        Fp = hull_forces_at(p, m, I_zz, x_G, xp[0], xp[1], xp[2], c[0], c[1])
        Fm = hull_forces_at(p, m, I_zz, x_G, xm[0], xm[1], xm[2], c[0], c[1])
        for i in range(3):
            acc = 0.0
            for k in range(3):
                acc += A[i, 6 + k] * w[k] * (Fp[k] - Fm[k]) / (2.0 * steps[j])
            A[i, j] += acc
        xp[j] = x[j]
        xm[j] = x[j]


@numba.njit(cache=True)
def jac_cont(x, m, I_zz, x_G, order, hull, c, A):
    """Continuous-time Jacobian A = df/dx (n, n) into ``A`` (zeroed here); ``hull``, ``c`` as :func:`f_cont`."""
    A[:, :] = 0.0
    h = CS_STEP
    # complex-step columns of eq. 1-3 w.r.t. (u, v, r, X, Y, N) at the total forces: columns 0, 1, 2, 6, 7, 8
    Xt, Yt, Nt = _total_forces(x, m, I_zz, x_G, hull, c)
    u, v, r, X, Y, N = x[0] + 0j, x[1] + 0j, x[2] + 0j, Xt + 0j, Yt + 0j, Nt + 0j
    e = 1j * h
    _cs_column(m, I_zz, x_G, u + e, v, r, X, Y, N, h, 0, A)
    _cs_column(m, I_zz, x_G, u, v + e, r, X, Y, N, h, 1, A)
    _cs_column(m, I_zz, x_G, u, v, r + e, X, Y, N, h, 2, A)
    _cs_column(m, I_zz, x_G, u, v, r, X + e, Y, N, h, 6, A)
    _cs_column(m, I_zz, x_G, u, v, r, X, Y + e, N, h, 7, A)
    _cs_column(m, I_zz, x_G, u, v, r, X, Y, N + e, h, 8, A)
    if c.shape[0] > 0:
        _add_hull_columns(x, m, I_zz, x_G, hull, c, A)
    c = math.cos(x[5])
    s = math.sin(x[5])
    A[3, 0] = c
    A[3, 1] = -s
    A[3, 5] = -x[0] * s - x[1] * c
    A[4, 0] = s
    A[4, 1] = c
    A[4, 5] = x[0] * c - x[1] * s
    A[5, 2] = 1.0
    for j in range(order - 1):
        for k in range(3):
            A[6 + 3 * j + k, 6 + 3 * (j + 1) + k] = 1.0


@numba.njit(cache=True)
def _sparse_left(A, B, out):
    """out = A @ B for a sparse A (most entries exactly zero)."""
    n = A.shape[0]
    out[:, :] = 0.0
    for i in range(n):
        for k in range(n):
            a = A[i, k]
            if a != 0.0:
                for j in range(n):
                    out[i, j] += a * B[k, j]


@numba.njit(cache=True, inline="always")
def _rk4_stage(x, k_prev, J_prev, h, m, I_zz, x_G, order, hull, c, xs, k, A, M, J):
    """One RK4 stage at x_s = x + h k_prev: its slope k = f(x_s) and Jacobian J = A(x_s) (I + h J_prev).

    ``xs`` (n,), ``A``, ``M`` (n, n) are scratch."""
    n = x.shape[0]
    for i in range(n):
        xs[i] = x[i] + h * k_prev[i]
    f_cont(xs, m, I_zz, x_G, order, hull, c, k)
    jac_cont(xs, m, I_zz, x_G, order, hull, c, A)
    for i in range(n):
        for j in range(n):
            M[i, j] = h * J_prev[i, j]
        M[i, i] += 1.0
    _sparse_left(A, M, J)


@numba.njit(cache=True)
def rk4_step(x, dt, m, I_zz, x_G, order, hull, c, x_new, F, work, vwork):
    """One RK4 step x_new = phi(x, dt) and its exact Jacobian F = d phi / d x (n, n), the controls c = [delta,
    n] (2,) held over the step (length 0: no ship model; ``hull`` then unused, :data:`NO_HULL`).

    ``work`` (8, n, n) and ``vwork`` (5, n) are scratch. Stage Jacobians: J_i = A(x_i) (I + c_i dt J_{i-1}).
    """
    n = x.shape[0]
    k1, k2, k3, k4, xs = vwork[0], vwork[1], vwork[2], vwork[3], vwork[4]
    A, J1, J2, J3, J4, M = work[0], work[1], work[2], work[3], work[4], work[5]
    f_cont(x, m, I_zz, x_G, order, hull, c, k1)
    jac_cont(x, m, I_zz, x_G, order, hull, c, J1)
    _rk4_stage(x, k1, J1, 0.5 * dt, m, I_zz, x_G, order, hull, c, xs, k2, A, M, J2)
    _rk4_stage(x, k2, J2, 0.5 * dt, m, I_zz, x_G, order, hull, c, xs, k3, A, M, J3)
    _rk4_stage(x, k3, J3, dt, m, I_zz, x_G, order, hull, c, xs, k4, A, M, J4)
    for i in range(n):
        x_new[i] = x[i] + dt / 6.0 * (k1[i] + 2.0 * k2[i] + 2.0 * k3[i] + k4[i])
        for j in range(n):
            F[i, j] = dt / 6.0 * (J1[i, j] + 2.0 * J2[i, j] + 2.0 * J3[i, j] + J4[i, j])
        F[i, i] += 1.0


@numba.njit(cache=True, inline="always")
def _add_product(A, b, x):
    """x += A b for A (n, m), b (m,), x (n,)."""
    for i in range(A.shape[0]):
        acc = 0.0
        for j in range(A.shape[1]):
            acc += A[i, j] * b[j]
        x[i] += acc


@numba.njit(cache=True, inline="always")
def _product_bt(A, B, out):
    """out = A B^T for A (n, m), B (k, m)."""
    for i in range(A.shape[0]):
        for j in range(B.shape[0]):
            acc = 0.0
            for l in range(A.shape[1]):
                acc += A[i, l] * B[j, l]
            out[i, j] = acc


@numba.njit(cache=True)
def _predict_cov(F, P, q_density, dt, FP, out):
    """out = F P F^T + diag(q^2) dt, symmetric by construction (upper triangle mirrored)."""
    n = P.shape[0]
    _sparse_left(F, P, FP)
    for i in range(n):
        for j in range(i, n):
            acc = 0.0
            for k in range(n):
                f = F[j, k]
                if f != 0.0:
                    acc += FP[i, k] * f
            out[i, j] = acc
            out[j, i] = acc
        out[i, i] += q_density[i] * q_density[i] * dt


@numba.njit(cache=True)
def _cholesky(S, Lc):
    """Lower Cholesky factor of S into Lc; False when S is not positive definite."""
    n = S.shape[0]
    Lc[:, :] = 0.0
    for j in range(n):
        d = S[j, j]
        for k in range(j):
            d -= Lc[j, k] * Lc[j, k]
        if not d > 0.0:
            return False
        Lc[j, j] = math.sqrt(d)
        for i in range(j + 1, n):
            acc = S[i, j]
            for k in range(j):
                acc -= Lc[i, k] * Lc[j, k]
            Lc[i, j] = acc / Lc[j, j]
    return True


@numba.njit(cache=True, inline="always")
def _forward_sub(Lc, B, row, w):
    """w = Lc^-1 B[row, :m] for a lower-triangular Lc (m, m) (a row index, not a row view: no refcounting)."""
    for i in range(Lc.shape[0]):
        acc = B[row, i]
        for k in range(i):
            acc -= Lc[i, k] * w[k]
        w[i] = acc / Lc[i, i]


@numba.njit(cache=True, inline="always")
def _solve_rows(Lc, B, out, w):
    """out = B[:, :m] S^-1 for S = Lc Lc^T (m, m) and B (rows, >= m), one row at a time; ``w`` (m,) scratch."""
    nz = Lc.shape[0]
    for r in range(B.shape[0]):
        _forward_sub(Lc, B, r, w)
        for i in range(nz - 1, -1, -1):  # back substitution Lc^T out[r] = w
            acc = w[i]
            for k in range(i + 1, nz):
                acc -= Lc[k, i] * out[r, k]
            out[r, i] = acc / Lc[i, i]


@numba.njit(cache=True)
def _is_pd(P, Lc):
    """Positive definiteness of P by Cholesky. Cholesky is invariant to diagonal scaling (also in
    rounding), so the states' scales (1e-2 rad/s next to 1e7 N m) do not matter."""
    for i in range(P.shape[0]):
        if not math.isfinite(P[i, i]):
            return False
    return _cholesky(P, Lc)


def ekf_filter(z, dts, x0, P0, q_density, r_sigma, mass, order, hull, controls, check_pd, store_full, out):
    """Run the EKF over all steps in one kernel call: :func:`ekf_chunked` with one chunk of all T steps.

    Args:
        z: measurements (T, 6) [u, v, r, x, y, psi]; a row with any NaN skips the update.
        dts: (T,) step lengths, dts[k] = t_k - t_{k-1} (dts[0] unused).
        x0, P0: prior at step 0 (n,), (n, n). q_density: (n,) Q = diag(q^2) dt. r_sigma: (6,) R = diag(sigma^2).
        mass: (m [kg], I_zz [kg m^2], x_G [m]).
        hull, controls: the ship's model in the filter (:class:`HullKernel`) and the
            controls (T, 2) [delta [rad], n [rps]] of each step, the step k-1 -> k holding those of k-1: the
            force states are then the residual of the model's forces; controls of shape (0, 2)
            (:data:`NO_CONTROLS`, ``hull`` = :data:`NO_HULL`): the model-free filter of the paper.
        store_full: keep P_k|k, F_k and x_k|k-1 for the smoother.
        out: :class:`FilterArrays` (filled).
    Returns:
        (status, step): status 0 ok, 1 non-finite state, 2 P not positive definite, 3 S not positive definite.
    """
    model = (q_density, r_sigma, mass, order, hull, controls, check_pd, store_full)
    return ekf_chunked(z, dts, x0, P0, model, out, max(z.shape[0], 1))


def ekf_chunked(z, dts, x0, P0, model, out, chunk, report=None):
    """:func:`ekf_filter` as :func:`ekf_steps` calls of ``chunk`` steps each, x and P carried from call to call
    (bit-identical to one call: the same arithmetic in the same order). ``model``: the arguments of
    :func:`ekf_filter` between P0 and out, (q_density, r_sigma, mass, order, hull, controls, check_pd,
    store_full), as a tuple. ``report(done)`` after each call."""
    x, P = x0.copy(), P0.copy()
    T = z.shape[0]
    for start in range(0, T, chunk):
        stop = min(start + chunk, T)
        status, step = ekf_steps(z, dts, x, P, *model, out, start, stop)
        if status != STATUS_OK:
            return status, step
        if report is not None:
            report(stop)
    return STATUS_OK, T


@numba.njit(cache=True)
def ekf_steps(
    z, dts, x, P, q_density, r_sigma, mass, order, hull, controls, check_pd, store_full, out, start, stop
):
    """Steps ``start`` to ``stop`` - 1 of the EKF (arguments as :func:`ekf_filter`).

    ``x`` (n,), ``P`` (n, n): on entry the prior at step 0 (start = 0) or x_k|k, P_k|k of step start - 1; on
    return those of step stop - 1 (updated in place, the carry to the next call). ``out`` holds all T steps.
    """
    m, I_zz, x_G = mass
    xs, Pd, Ps, Fs, xps, innov, nis, nll, updated = out
    n = x.shape[0]
    nz = NZ
    x_pred = np.empty(n)
    F = np.eye(n)
    work = np.empty((8, n, n))
    vwork = np.empty((5, n))
    Pp = np.empty((n, n))
    S = np.empty((nz, nz))
    Lc = np.empty((nz, nz))
    K = np.empty((n, nz))
    Y = np.empty((1, nz))  # the innovation, as a row for _forward_sub
    y = Y[0]
    w = np.empty(nz)
    LP = np.empty((n, n))
    LcP = np.empty((n, n))
    log2pi = math.log(2.0 * math.pi)
    no_c = np.empty(0)
    for step in range(start, stop):
        if step > 0:
            c = controls[step - 1] if controls.shape[0] > 0 else no_c
            rk4_step(x, dts[step], m, I_zz, x_G, order, hull, c, x_pred, F, work, vwork)
            x[:] = x_pred
            _predict_cov(F, P, q_density, dts[step], work[6], Pp)
            P[:, :] = Pp
        if store_full:
            Fs[step] = F
            xps[step] = x
        missing = False
        for i in range(nz):
            if not math.isfinite(z[step, i]):
                missing = True
        if missing:
            updated[step] = 0
            nis[step] = np.nan
            nll[step] = np.nan
            for i in range(nz):
                innov[step, i] = np.nan
        else:
            updated[step] = 1
            for i in range(nz):
                y[i] = z[step, i] - x[i]
            y[5] = wrap_angle(y[5])
            for i in range(nz):
                innov[step, i] = y[i]
                for j in range(nz):
                    S[i, j] = P[i, j]
                S[i, i] += r_sigma[i] * r_sigma[i]
            if not _cholesky(S, Lc):
                return STATUS_S_NOT_PD, step
            # K = P H^T S^-1 with H = [I_6 0]: the rows of P[:, :6] solved against the Cholesky factor
            _solve_rows(Lc, P, K, w)
            # innovation likelihood: y^T S^-1 y = |Lc^-1 y|^2, log det S = 2 sum log diag(Lc)
            _forward_sub(Lc, Y, 0, w)
            maha = 0.0
            logdet = 0.0
            for i in range(nz):
                maha += w[i] * w[i]
                logdet += 2.0 * math.log(Lc[i, i])
            nis[step] = maha
            nll[step] = 0.5 * (maha + logdet + nz * log2pi)
            _add_product(K, y, x)
            # Joseph form: P = (I - K H) P (I - K H)^T + K R K^T
            for r in range(n):
                for c in range(n):
                    acc = P[r, c]
                    for i in range(nz):
                        acc -= K[r, i] * P[i, c]
                    LP[r, c] = acc
            for r in range(n):
                for c in range(r, n):
                    acc = LP[r, c]
                    for i in range(nz):
                        acc -= LP[r, i] * K[c, i]
                    for i in range(nz):
                        acc += K[r, i] * r_sigma[i] * r_sigma[i] * K[c, i]
                    P[r, c] = acc
                    P[c, r] = acc
        for i in range(n):
            if not math.isfinite(x[i]):
                return STATUS_NONFINITE_STATE, step
        if check_pd and not _is_pd(P, LcP):
            return STATUS_NOT_PD, step
        xs[step] = x
        for i in range(n):
            Pd[step, i] = P[i, i]
        if store_full:
            Ps[step] = P
    return STATUS_OK, stop


@numba.njit(cache=True)
def _solve_spd(A, B, out):
    """out = B A^-1 for symmetric positive definite A (n, n) and B (n, n); False if A is not PD."""
    n = A.shape[0]
    Lc = np.empty((n, n))
    if not _cholesky(A, Lc):
        return False
    _solve_rows(Lc, B, out, np.empty(n))
    return True


NO_EM = np.empty(0)  # the em argument of rts_steps without the EM statistics


@numba.njit(cache=True)
def rts_smoother(filtered, dts, q_density, xsm, Pdsm, em):
    """Extended Rauch-Tung-Striebel smoother over a run filtered with ``store_full`` (:class:`FilterArrays`),
    in one call (:func:`rts_steps` from step T - 2 down to 0).

    The predictions x_{k+1|k} (``xps``) are the forward pass's nonlinear RK4 steps of x_{k|k};
    P_{k+1|k} = F P F^T + Q is rebuilt from the stored Jacobians F (memory: two (T, n, n) arrays). Outputs xsm
    (T, n), Pdsm (T, n), and with ``em`` (n,) the E-step sums of EM for Q (:func:`rts_steps`; ``NO_EM``
    without them). Returns (status, step).
    """
    T = filtered.xs.shape[0]
    x_s, P_s = rts_start(filtered, xsm, Pdsm)
    status, step = rts_steps(filtered, dts, q_density, x_s, P_s, xsm, Pdsm, T - 1, 0, em)
    return status, T if status == STATUS_OK else step


def rts_chunked(filtered, dts, q_density, xsm, Pdsm, chunk, report=None):
    """:func:`rts_smoother` as :func:`rts_steps` calls of ``chunk`` steps each, backwards, the smoothed x and P
    carried from call to call (bit-identical to one call). ``report(done)`` after each call, done = T - start."""
    T = filtered.xs.shape[0]
    x_s, P_s = rts_start(filtered, xsm, Pdsm)
    for stop in range(T - 1, 0, -chunk):
        start = max(stop - chunk, 0)
        status, step = rts_steps(filtered, dts, q_density, x_s, P_s, xsm, Pdsm, stop, start, NO_EM)
        if status != STATUS_OK:
            return status, step
        if report is not None:
            report(T - start)
    return STATUS_OK, T


@numba.njit(cache=True)
def rts_start(filtered, xsm, Pdsm):
    """The smoother's start at the last step: x_s, P_s = x_T-1|T-1, P_T-1|T-1 (copies), written to xsm, Pdsm."""
    T, n = filtered.xs.shape
    x_s = filtered.xs[T - 1].copy()
    P_s = filtered.Ps[T - 1].copy()
    xsm[T - 1] = x_s
    for i in range(n):
        Pdsm[T - 1, i] = P_s[i, i]
    return x_s, P_s


@numba.njit(cache=True)
def rts_steps(filtered, dts, q_density, x_s, P_s, xsm, Pdsm, stop, start, em):
    """Smoother steps k = ``stop`` - 1 down to ``start`` (arguments as :func:`rts_smoother`).

    ``x_s`` (n,), ``P_s`` (n, n): on entry the smoothed x, P of step ``stop``; on return those of step
    ``start`` (updated in place, the carry to the next call). Returns (status, step).

    ``em`` (n,) or (0,): when given, it gains per step the E-step of EM for a diagonal Q (Shumway & Stoffer
    1982, the transition linearized at x_k|k as the filter does): E[w_i^2 | all data] of the process noise
    w = x_{k+1} - x_{k+1|k} - F (x_k - x_k|k), i.e. e_i^2 + (P_s,k+1 - L F^T - F L^T + F P_s,k F^T)_ii with the
    smoothed means' residual e and the lag-one smoothed covariance L = Cov(x_{k+1}, x_k) = P_s,k+1 C^T.
    Divided by the summed dt it is the M-step's q_i^2 (Q_k = diag(q^2) dt_k).
    """
    xs, Ps, Fs, xps = filtered.xs, filtered.Ps, filtered.Fs, filtered.xps
    n = xs.shape[1]
    work = np.empty((n, n))
    Pp = np.empty((n, n))
    PFt = np.empty((n, n))
    Cg = np.empty((n, n))
    D = np.empty((n, n))
    dx = np.empty(n)
    for k in range(stop - 1, start - 1, -1):
        F = Fs[k + 1]
        P = Ps[k]
        x_pred = xps[k + 1]
        _predict_cov(F, P, q_density, dts[k + 1], work, Pp)
        # gain C = P F^T Pp^-1 (Pp symmetric): C = (P F^T) Pp^-1
        _product_bt(P, F, PFt)
        if not _solve_spd(Pp, PFt, Cg):
            return STATUS_NOT_PD, k + 1
        for i in range(n):
            dx[i] = x_s[i] - x_pred[i]
        x_new = xs[k].copy()
        _add_product(Cg, dx, x_new)
        # P_s,k = P + C (P_s,k+1 - Pp) C^T
        for i in range(n):
            for j in range(n):
                D[i, j] = P_s[i, j] - Pp[i, j]
        Pn = P.copy()
        _product_bt(Cg, D, PFt)  # C D = C D^T: D is symmetric to the bit (both terms are mirrored)
        for i in range(n):
            for j in range(i, n):
                acc = 0.0
                for l in range(n):
                    acc += PFt[i, l] * Cg[j, l]
                Pn[i, j] = P[i, j] + acc
                Pn[j, i] = Pn[i, j]
        for i in range(n):
            if not math.isfinite(x_new[i]):
                return STATUS_NONFINITE_STATE, k
        if em.shape[0] > 0:  # x_s, P_s still hold step k + 1
            _add_em_step(F, Cg, x_s, x_pred, x_new, xs[k], P_s, Pn, em)
        x_s[:] = x_new
        P_s[:, :] = Pn
        xsm[k] = x_s
        for i in range(n):
            Pdsm[k, i] = P_s[i, i]
    return STATUS_OK, start


@numba.njit(cache=True)
def _add_em_step(F, C, x_next, x_pred, x_k, x_filt, P_next, P_k, em):
    """em_i += E[w_i^2 | all data] for one step (:func:`rts_steps`): F (n, n) the transition Jacobian, C the
    smoother gain of step k, x_next/P_next and x_k/P_k the smoothed moments of steps k + 1 and k, x_pred the
    prediction x_{k+1|k} and x_filt x_k|k."""
    n = x_k.shape[0]
    for i in range(n):
        e = x_next[i] - x_pred[i]
        for j in range(n):
            e -= F[i, j] * (x_k[j] - x_filt[j])
        if i == 5:
            e = wrap_angle(e)
        cross = 0.0  # (F L^T)_ii = sum_j F_ij L_ij, L_ij = sum_l P_next_il C_jl
        quad = 0.0  # (F P_k F^T)_ii
        for j in range(n):
            f = F[i, j]
            if f != 0.0:
                lij = 0.0
                for l in range(n):
                    lij += P_next[i, l] * C[j, l]
                    g = F[i, l]
                    if g != 0.0:
                        quad += f * P_k[j, l] * g
                cross += f * lij
        em[i] += e * e + P_next[i, i] - 2.0 * cross + quad


@numba.njit(cache=True)
def prediction_error(xs, z, dts, r_sigma, mass, order, hull, controls, start, horizon, every):
    """The k-step-ahead prediction error of a filtered run: from x_k|k (``xs`` (T, n)) of every ``every``-th
    step k >= ``start``, the noise-free RK4 prediction ``horizon`` steps ahead (the controls held per step, as
    the filter does) against the measured u, v, r there (``z`` (T, 6)), in units of their R sigma: the mean of
    the squared normalized errors (1 would be measurement noise alone). What the forces of x_k|k are worth:
    a velocity error after h steps is their integrated error, where the one-step innovation is mostly noise.
    Rows of z with NaN are skipped. Returns (mean, count)."""
    m, I_zz, x_G = mass
    T, n = xs.shape
    x = np.empty(n)
    x_new = np.empty(n)
    F = np.empty((n, n))
    work = np.empty((8, n, n))
    vwork = np.empty((5, n))
    no_c = np.empty(0)
    acc = 0.0
    count = 0
    for k in range(start, T - horizon, every):
        x[:] = xs[k]
        for j in range(k + 1, k + horizon + 1):
            c = controls[j - 1] if controls.shape[0] > 0 else no_c
            rk4_step(x, dts[j], m, I_zz, x_G, order, hull, c, x_new, F, work, vwork)
            x[:] = x_new
        ok = True
        for i in range(3):
            if not math.isfinite(z[k + horizon, i]):
                ok = False
        if ok:
            for i in range(3):
                e = (z[k + horizon, i] - x[i]) / r_sigma[i]
                acc += e * e
            count += 3
    return (acc / count if count else math.inf), count
