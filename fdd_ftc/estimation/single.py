"""A filterpy-style single-run view of the project's filters: EKF, A-EKF, AEKF, A-AEKF (issue 12).

``SingleRunFilter("a_aekf", Te=1e-3)`` wraps one run (batch 1) of :class:`~fdd_ftc.estimation.ekf.AdaptiveEKF`
behind the interface of ``filterpy.kalman.ExtendedKalmanFilter``::

    f = SingleRunFilter("a_ekf", Q0=1e-20, R0=1e-20)
    for u_prev, z in zip(inputs, measurements):
        f.predict(u_prev)          # x̂⁻ = f_d(x̂⁺, u), P⁻ = F P Fᵀ + Q̂ (Algorithm 1 step 3)
        f.update(z)                # z = None (or NaN): skip, the estimate stays the prediction
        f.x, f.P, f.K, f.y, f.S, f.nis, f.log_likelihood

Attributes as filterpy names and shapes them: ``x`` (n, 1), ``P`` (n, n), ``Q``, ``R`` (the current noise
estimates Q̂, R̂, adapted by the adaptive filters), ``F`` (the Jacobian of the last prediction), ``K`` (n, m),
``y`` (m, 1) the innovation ξ, ``S`` (m, m), ``SI`` = S⁻¹, ``z``, ``x_prior``, ``P_prior``, ``x_post``,
``P_post``, ``log_likelihood``, ``likelihood``, ``mahalanobis``; plus ``nis`` = ξᵀ S⁻¹ ξ, the guard flags
``guard_r``/``guard_q`` of the last update and ``diverged`` (the run was stopped, `fdd_ftc.estimation.ekf`).

It runs the numpy definition (:meth:`AdaptiveEKF.predict_reference` / :meth:`AdaptiveEKF.update_reference`),
the same arithmetic as the batched filter and ``run_filter`` (tested to round-off); for many runs or long
records the batched forms are much faster.

Decisions (SPEC silent): ``update(None)`` follows filterpy's EKF (``x_post``, ``P_post`` = the prior; ``K``,
``S``, ``y`` keep the last update's values) and is the batched filter's dropout (no noise adaptation,
``nis`` NaN). ``update`` needs a ``predict`` before it (the adaptive update uses the prediction's
``F P⁺ Fᵀ``); a second ``predict`` without an ``update`` in between first completes the pending one as a
dropout. Setting ``x`` or ``P`` after ``predict`` changes the prediction the next ``update`` uses, as in filterpy.
"""

from __future__ import annotations

import math
import sys

import numpy as np

from ..errors import ConfigError
from .ekf import AdaptiveEKF, Prediction, make_filter


class SingleRunFilter:
    """One run of a project filter with filterpy's ``predict(u)`` / ``update(z)`` interface (module docstring).

    ``filt``: a SPEC §6 name (``"ekf"``, ``"a_ekf"``, ``"aekf"``, ``"a_aekf"``) with ``settings`` for
    :func:`~fdd_ftc.estimation.ekf.make_filter`, or a ready :class:`AdaptiveEKF` (it is reset to one run).
    """

    def __init__(self, filt="a_ekf", **settings):
        if isinstance(filt, AdaptiveEKF):
            if settings:
                raise ConfigError("settings", sorted(settings), "cannot be combined with a ready filter block")
            self.block = filt
        elif isinstance(filt, str):
            self.block = make_filter(filt, **settings)
        else:
            raise ConfigError("filter", repr(filt), "must be a filter name or an AdaptiveEKF")
        self.block.reset(1)
        self.dim_x, self.dim_z = self.block.n, self.block.m
        self._pred: Prediction | None = None
        m = self.dim_z
        self.K = np.zeros((self.dim_x, m))
        self.y = np.zeros((m, 1))
        self.S = np.zeros((m, m))
        self.SI = np.zeros((m, m))
        self.F = np.eye(self.dim_x)
        self.z = np.array([[None] * m]).T
        self.nis = math.nan
        self.x_prior, self.P_prior = self.x.copy(), self.P.copy()
        self.x_post, self.P_post = self.x.copy(), self.P.copy()

    # -- state, as filterpy shapes it ---------------------------------------------------------------
    @property
    def x(self) -> np.ndarray:
        """The current estimate (n, 1): the prediction after ``predict``, the posterior after ``update``."""
        return (self._pred.x_prior if self._pred is not None else self.block.x)[0].reshape(-1, 1).copy()

    @x.setter
    def x(self, value) -> None:
        v = self._vector(value, "x")
        if self._pred is not None:
            self._pred = self._pred._replace(x_prior=v[None])
        else:
            self.block.x = v[None].copy()

    @property
    def P(self) -> np.ndarray:
        return (self._pred.P_prior if self._pred is not None else self.block.P)[0].copy()

    @P.setter
    def P(self, value) -> None:
        P = self._matrix(value, self.dim_x, "P")
        if self._pred is not None:
            self._pred = self._pred._replace(P_prior=P[None])
        else:
            self.block.P = P[None].copy()

    @property
    def Q(self) -> np.ndarray:
        """Q̂ (n, n): fixed for the EKF/AEKF, adapted by the A-EKF/A-AEKF (Algorithm 2)."""
        return self.block.Q[0].copy()

    @Q.setter
    def Q(self, value) -> None:
        self.block.Q = self._matrix(value, self.dim_x, "Q")[None].copy()

    @property
    def R(self) -> np.ndarray:
        return self.block.R[0].copy()

    @R.setter
    def R(self, value) -> None:
        self.block.R = self._matrix(value, self.dim_z, "R")[None].copy()

    @property
    def guard_r(self) -> bool:
        return bool(self.block.guard_r[0])

    @property
    def guard_q(self) -> bool:
        return bool(self.block.guard_q[0])

    @property
    def diverged(self) -> bool:
        return bool(self.block.diverged_k[0] >= 0)

    # -- filterpy's interface -----------------------------------------------------------------------
    def predict(self, u=None) -> None:
        """Time update with the input ``u`` applied since the last sample (p,) (zeros if None)."""
        if self._pred is not None:  # predict twice: the pending prediction becomes a dropout
            self.block.update_reference(self._pred, np.full((1, self.dim_z), np.nan))
        p = getattr(self.block.model, "n_input", None) or 1
        u = np.zeros(p) if u is None else np.asarray(u, dtype=float).reshape(-1)
        if not np.all(np.isfinite(u)):
            raise ConfigError("u", u, "inputs must be finite")
        self._pred = self.block.predict_reference(u[None])
        self.F = self._pred.F[0].copy()
        self.x_prior, self.P_prior = self.x, self.P

    def update(self, z=None) -> None:
        """Measurement update with ``z`` (m,) or (m, 1), then the noise adaptation of an adaptive filter;
        ``None`` or a NaN entry skips it (module docstring)."""
        if self._pred is None:
            raise ConfigError("update", "no prediction", "call predict(u) before update(z)")
        if z is None:
            zz = np.full(self.dim_z, np.nan)
        else:
            zz = np.asarray(z, dtype=float).reshape(-1)
            if zz.shape != (self.dim_z,) or np.isinf(zz).any():
                raise ConfigError("z", z, f"must be {self.dim_z} finite numbers, NaN (a dropout) or None")
        pred, self._pred = self._pred, None
        res = self.block.update_reference(pred, zz[None])
        self.nis = float(self.block.nis[0])
        if np.isnan(zz).any() or self.diverged:
            self.z = np.array([[None] * self.dim_z]).T
        else:
            self.z = zz.reshape(-1, 1)
            self.K, self.S = res.K[0].copy(), res.S[0].copy()
            self.SI = np.linalg.inv(self.S)
            self.y = res.innovation[0].reshape(-1, 1).copy()
        self.x_post, self.P_post = self.x, self.P

    def predict_update(self, z, u=None) -> None:
        """``predict(u)`` then ``update(z)``."""
        self.predict(u)
        self.update(z)

    @property
    def log_likelihood(self) -> float:
        """``log N(y; 0, S)`` of the last update's innovation (filterpy's ``logpdf(x=y, cov=S)``)."""
        sign, logdet = np.linalg.slogdet(self.S)
        if sign <= 0:
            return -math.inf
        quad = float(self.y[:, 0] @ self.SI @ self.y[:, 0])
        return -0.5 * (quad + logdet + self.dim_z * math.log(2.0 * math.pi))

    @property
    def likelihood(self) -> float:
        """``exp(log_likelihood)``, at least ``sys.float_info.min`` (filterpy's convention)."""
        return max(math.exp(self.log_likelihood), sys.float_info.min)

    @property
    def mahalanobis(self) -> float:
        """``sqrt(yᵀ S⁻¹ y)`` of the last update."""
        return math.sqrt(max(float(self.y[:, 0] @ self.SI @ self.y[:, 0]), 0.0))

    # -- helpers --------------------------------------------------------------------------------------
    def _vector(self, value, name: str) -> np.ndarray:
        try:
            v = np.asarray(value, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise ConfigError(name, value, f"must be {self.dim_x} finite numbers") from None
        if v.shape != (self.dim_x,) or not np.all(np.isfinite(v)):
            raise ConfigError(name, value, f"must be {self.dim_x} finite numbers")
        return v

    @staticmethod
    def _matrix(value, k: int, name: str) -> np.ndarray:
        try:
            M = np.asarray(value, dtype=float)
        except (TypeError, ValueError):
            raise ConfigError(name, value, f"must be a {k}x{k} matrix of finite numbers") from None
        if M.shape != (k, k) or not np.all(np.isfinite(M)):
            raise ConfigError(name, value, f"must be a {k}x{k} matrix of finite numbers")
        return M
