"""Shipped estimator contender: filterpy's ``UnscentedKalmanFilter`` on the EKF's model and assumptions (issue 16).

Same process model as the paper's filters (the Euler-discretised arm, D3; augmented with the random-walk ρ
of Eqs. 16-19 when the experiment diagnoses faults, E3), the same measurement ``y = [θ1, θ2]`` (``H = [I 0]``,
D4), the same start ``x̂0 = 0, P0`` and the same assumed ``Q̂0``, ``R̂0``, kept fixed as the EKF (Algorithm 1)
and the AEKF keep them: the UKF is the unscented counterpart of the EKF/AEKF, not of the adaptive filters.

D31: sigma points ``MerweScaledSigmaPoints(n, alpha=1, beta=2, kappa=0)`` (every weight >= 0, so the
predicted covariance stays a positive sum); the square root of ``(n + λ) P`` is the symmetric eigen-root with
round-off negative eigenvalues clipped to 0 (:func:`psd_sqrt`) instead of filterpy's Cholesky factor, which
fails at the second sample under the paper's ``Q̂ = R̂ = 1e-20`` (P's eigenvalues span 1e-20 .. 1, beyond double
precision); P is symmetrised after each step. A run whose estimate becomes non-finite is diverged from that
sample on (NaN), not an error of the contender. Nothing here is 2-DoF-specific: on an n-joint arm (E8)
``problem.model`` is that arm's Euler map and the filter has 2n (3n with ρ) states and n encoders (D37). filterpy evaluates ``fx`` once per sigma point; :class:`BatchedUKF` evaluates all 2n + 1 in one
call of the model's batched ``predict`` (the same arithmetic, one numpy call instead of 2n + 1).
"""

from __future__ import annotations

from functools import partial

import numpy as np
from filterpy.kalman import MerweScaledSigmaPoints, UnscentedKalmanFilter

from ..estimation.linalg import as_covariance

ALPHA, BETA, KAPPA = 1.0, 2.0, 0.0  # D31


def psd_sqrt(A: np.ndarray) -> np.ndarray:
    """``U`` with ``Uᵀ U = A`` for a symmetric positive semi-definite ``A`` (rows are the sigma offsets, as
    filterpy's upper Cholesky factor): ``U = sqrt(max(Λ, 0)) Vᵀ`` from ``A = V Λ Vᵀ`` (D31)."""
    lam, V = np.linalg.eigh(0.5 * (A + A.T))
    return np.sqrt(np.maximum(lam, 0.0))[:, None] * V.T


class BatchedUKF(UnscentedKalmanFilter):
    """filterpy's UKF whose process sigma points go through ``fx_batch(sigmas (2n+1, n), u) -> (2n+1, n)``."""

    def __init__(self, *, fx_batch, **kwargs):
        super().__init__(fx=lambda x, dt, **kw: fx_batch(x[None], **kw)[0], **kwargs)
        self._fx_batch = fx_batch

    def compute_process_sigmas(self, dt, fx=None, **fx_args):  # filterpy hook: one batched call
        sigmas = self.points_fn.sigma_points(self.x, self.P)
        self.sigmas_f[:] = self._fx_batch(sigmas, **fx_args)


def state_map(model):
    """``f(X (k, n), U (k, p)) -> X_next (k, n)``: the model's one-step map without its Jacobian (the UKF needs
    none). On an n-joint `EulerModel` it is ``x + Te [θ̇, θ̈(x, u; ρ)]`` (D3, Eqs. 17-19, the map of
    `fdd_ftc.arm.model.euler_map`) from the arm's forward dynamics alone, since the derivatives euler_map also
    computes are most of a predict's cost on the UR5 (D37); on any other model its ``predict``."""
    from ..arm.euler_model import EulerModel
    from ..arm.model import state_derivative

    if not isinstance(model, EulerModel):
        return lambda X, U: model.predict(X, U)[0]
    arm, Te, m2 = model.arm, model.Te, 2 * model.arm.n

    def f(X, U):
        x = X[:, :m2]
        if not model.augmented:
            return x + Te * state_derivative(arm, x, U)
        rho = X[:, m2:]
        return np.concatenate([x + Te * state_derivative(arm, x, U, rho), rho], axis=-1)  # ρ_{k+1} = ρ_k (Eq. 17)

    return f


def run_ukf(model, u: np.ndarray, y: np.ndarray, *, Q, R, P0=1.0, x0=None, t=None) -> np.ndarray:
    """filterpy's UKF over recorded ``u`` (B, N, p), ``y`` (B, N, m), run by run; returns x̂ (B, N, n).

    Timing of `fdd_ftc.estimation.run.run_filter`: x̂ at k = 0 is x̂0, at k >= 1 the posterior after predicting
    with ``u[:, k−1]`` and updating with ``y[:, k]`` (a NaN measurement: predict only). A run whose covariance
    loses positive definiteness is NaN from that sample on.
    """
    n, m = model.n, model.n_meas
    Qm, Rm = as_covariance(Q, n, "ukf.Q0"), as_covariance(R, m, "ukf.R0")
    P0m = as_covariance(P0, n, "ukf.P0")
    x0 = np.zeros(n) if x0 is None else np.asarray(x0, dtype=float)
    B, N = y.shape[:2]
    out = np.full((B, N, n), np.nan)

    step = state_map(model)

    def fx_batch(sigmas, u):
        return step(sigmas, np.broadcast_to(u, (sigmas.shape[0], u.size)))

    for b in range(B):
        f = BatchedUKF(fx_batch=fx_batch, dim_x=n, dim_z=m, dt=getattr(model, "Te", 1.0), hx=lambda x: x[:m],
                       points=MerweScaledSigmaPoints(n, alpha=ALPHA, beta=BETA, kappa=KAPPA, sqrt_method=psd_sqrt))
        f.x, f.P, f.Q, f.R = x0.copy(), P0m.copy(), Qm, Rm
        out[b, 0] = f.x
        for k in range(1, N):
            try:
                f.predict(u=u[b, k - 1])
                yk = y[b, k]
                if np.all(np.isfinite(yk)):
                    f.update(yk)
                f.P = 0.5 * (f.P + f.P.T)  # D31
            except np.linalg.LinAlgError:  # eigh or the innovation's inverse failed: the run diverged here
                break
            if not np.all(np.isfinite(f.x)):
                break
            out[b, k] = f.x
    return out


def _chunk(runs, *, model, u, y, settings) -> np.ndarray:
    return run_ukf(model, u[runs], y[runs], **settings)


class UKFContender:
    """``--contender ukf``: filterpy's UKF with the EKF's model, start and fixed assumed noise (module docstring).

    The runs are independent: they are split over ``problem.jobs`` processes (the same numbers for any split)."""

    name = "ukf"
    kind = "estimator"

    def estimate(self, problem) -> np.ndarray:
        from ..parallel import map_chunks

        settings = dict(Q=problem.Q0, R=problem.R0, P0=problem.P0, x0=problem.x0)
        fn = partial(_chunk, model=problem.model, u=np.asarray(problem.u), y=np.asarray(problem.y), settings=settings)
        return np.concatenate(map_chunks(fn, list(range(problem.y.shape[0])), problem.jobs), axis=0)
