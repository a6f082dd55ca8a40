"""The forward EKF one sample at a time, for a stream: the same numbers as :func:`pine.ekf.run_ekf` over the record.

``OnlineEKF.push_flagged(t, z)`` returns the filtered states of the samples the push completes. The initial state of
``run_ekf`` comes from its first samples (``ekf.init``: the first ``fit_s`` seconds, or ``samples`` + 1;
:func:`pine.ekf.model.start_samples`), so the stream buffers those and then filters them at once: the first push after the buffer returns all of them,
every later push exactly one. Each step calls the batch kernel (:func:`pine.ekf.kernel.ekf_filter`) on two rows,
a skipped update carrying the previous x_k-1|k-1, P_k-1|k-1 and the new measurement: the same arithmetic as the
batch loop, so a stream and a batch run agree to the bit (tested).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np

from pine.ekf import model
from pine.ekf.filter import _raise_on
from pine.ekf.kernel import NO_CONTROLS, ekf_filter, filter_arrays
from pine.ekf.warmup import WarmUp


class OnlineEKF:
    """``settings``: resolved :class:`pine.ekf.model.EKFSettings` whose R needs no data (``R.source=config``,
    or sensors for every channel); or an ``ekf`` config with ``mass``: m [kg], I_zz [kg m^2], x_G [m] (and L,
    d, rho, U0 [m/s] for ``ekf.units=prime``), resolved here once."""

    def __init__(self, settings: model.EKFSettings | Mapping, mass: Mapping | None = None):
        s = settings if isinstance(settings, model.EKFSettings) else model.resolve(settings, mass)
        self.settings = s
        self.mass, self.scale, self.order, self.n, self.q = s.mass, s.scale, s.order, s.n, s.q
        self.rs, _ = s.r_for(None)
        self.warmup = WarmUp(s["warmup"])
        self.reset()

    def reset(self) -> None:
        """Forget everything (a gap in the stream: the filter starts again from the next samples)."""
        self._t: list[float] = []
        self._z: list[np.ndarray] = []
        self._c: list[np.ndarray] = []
        self.c_last: np.ndarray | None = None
        self.x: np.ndarray | None = None
        self.P: np.ndarray | None = None
        self.t_last: float | None = None
        self.warmup.reset()

    def _run(
        self, t: np.ndarray, z: np.ndarray, x0: np.ndarray, P0: np.ndarray, c: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """(the kernel's states (m, n), their P diagonals (m, n)) of the m rows of ``z`` at ``t`` with the
        controls ``c`` (m, 2) (the model-based filter; else (0, 2)); with the ship's model the force columns
        hold its residual (:meth:`_with_totals`)."""
        dts = np.concatenate([[0.0], np.diff(t)])
        out = filter_arrays(len(t), self.n, store_full=True)
        status, step = ekf_filter(
            z,
            dts,
            x0,
            P0,
            self.q,
            self.rs,
            self.mass,
            self.order,
            self.settings.hull_kernel,
            c,
            bool(self.settings["check_pd"]),
            True,
            out,
        )
        _raise_on(status, step, t, "EKF (stream)")
        self.x, self.P = out.xs[-1].copy(), out.Ps[-1].copy()
        return out.xs, out.Pd

    def _with_totals(self, xs: np.ndarray, c: np.ndarray) -> np.ndarray:
        """The states ``xs`` (m, n) as :func:`pine.ekf.run_ekf` gives them: with the ship's model, the total
        forces in the force columns (the model's at the controls ``c`` (m, 2) plus the residual,
        :meth:`pine.ekf.hull.HullModel.total`); the stream returns no covariance, so none is computed."""
        hull = self.settings.hull
        if hull is None:
            return xs
        xs = xs.copy()
        xs[:, 6:9] = hull.forces(self.mass, xs[:, :3], c) + xs[:, 6:9]
        return xs

    def push_flagged(self, t: float, z, controls=None) -> tuple[np.ndarray, np.ndarray]:
        """(states (m, n), valid (m,) bool) of the samples completed by the measurement ``z`` = [u, v, r, x, y,
        psi] [SI] at ``t`` [s] ((0, n) while the initial samples are buffered); ``valid`` false while the filter
        warms up (:mod:`pine.ekf.warmup`: the flags of ``run_ekf``). ``controls`` = [delta [rad], n [rps]] of
        the sample: needed by the model-based filter (``ekf.ship_model``), ignored without it."""
        z = np.asarray(z, dtype=float)
        if self.settings.hull is not None:
            if controls is None:
                raise ValueError(
                    "the model-based filter (ekf.ship_model) needs each sample's rudder and revolutions"
                )
            c = np.asarray(controls, dtype=float).reshape(2)
        if self.x is None:
            self._t.append(float(t))
            self._z.append(z)
            if self.settings.hull is not None:
                self._c.append(c)
            if model.start_samples(self._t, self.settings["init"]) is None:
                return np.empty((0, self.n)), np.empty(0, bool)
            tt, zz = np.asarray(self._t), np.vstack(self._z)
            cc = NO_CONTROLS if self.settings.hull is None else np.vstack(self._c)
            x0, p0 = self.settings.start(zz, tt, self.rs, cc)
            self.t_last = float(tt[-1])
            xs, Pe = self._run(tt, zz, x0, np.diag(p0**2), cc)
        else:
            tt = np.array([self.t_last, float(t)])
            zz = np.vstack([np.full(len(z), np.nan), z])  # row 0: no update, it only carries x, P
            cc = NO_CONTROLS if self.settings.hull is None else np.vstack([self.c_last, c])
            self.t_last = float(t)
            xs, Pe = (a[1:] for a in self._run(tt, zz, self.x, self.P, cc))
            tt, cc = tt[1:], cc[1:]
        if self.settings.hull is not None:
            self.c_last = c
        return self._with_totals(xs, cc), self.warmup.update(tt, Pe[:, 6:9])
