"""Compiled steps of the batched (A-)EKF on the arm model: EKF, A-EKF, AEKF, A-AEKF (SPEC §2).

The same arithmetic as `fdd_ftc.estimation.ekf.AdaptiveEKF.step_reference` and the Euler model
`fdd_ftc.estimation.models.ArmEulerModel.predict`, as loops that update the filter's arrays in place:
state ``x̂`` (B, n), covariance ``P`` (B, n, n), noise estimates ``Q̂`` (B, n, n) and ``R̂`` (B, 2, 2),
innovation (B, 2), NIS (B,), guard flags and counts, update counts and the divergence mark (B,).
:func:`ekf_steps` runs ``nsteps`` consecutive samples of every run (run by run, so one run's state stays in
cache); the closed-loop block calls it with one sample, ``run_filter`` with the whole record. Inside a run
every product is an explicit loop over n <= 6 (no temporaries per run). Agrees with the numpy reference to
round-off (``tests/test_kernels_ekf.py``).

Sample k >= 1 for one run, given ``u_{k−1}`` and ``y_k`` (Algorithm 1; Algorithm 2 when adaptive)::

    x̂⁻_k = f_d(x̂⁺_{k−1}, u_{k−1}),   F_{k−1} = ∂f_d/∂x |(x̂⁺_{k−1}, u_{k−1})      (D3; Eqs. 16-19 augmented)
    P⁻_k = F_{k−1} P⁺_{k−1} F_{k−1}ᵀ + Q̂_{k−1}                     (F P Fᵀ symmetrised, D11)
    S_k = H P⁻_k Hᵀ + R̂_{k−1},   K_k = P⁻_k Hᵀ S_k⁻¹        (H = [I2 0], D4; 2x2 inverse in closed form)
    ξ_k = y_k − H x̂⁻_k,   x̂⁺_k = x̂⁻_k + K_k ξ_k,   NIS_k = ξ_kᵀ S_k⁻¹ ξ_k
    P⁺_k = (I − K_k H) P⁻_k (I − K_k H)ᵀ + K_k R̂_{k−1} K_kᵀ   (Joseph form, symmetrised; D9/D11)

A measurement with a NaN entry is a dropout: ``x̂⁺_k = x̂⁻_k``, ``P⁺_k = P⁻_k``, no adaptation, ξ and NIS
NaN, and the run's update count (the k of Γ_k) does not advance (`fdd_ftc.estimation.ekf`, decisions).

Noise adaptation (Algorithm 2, Eqs. 10-14; D11 noise means q = r = 0), with ``Γ = gtab[updates]`` and
``updates`` the run's number of measurement updates so far (this one included)::

    Γ_k = (1 − b)/(1 − b^k),  0 < b < 1                     (D10: the paper's forgetting factor "ρ")
    R̂_k = (1 − Γ_k) R̂_{k−1} + Γ_k U_R,   U_R = ξ_k ξ_kᵀ − H P⁻_k Hᵀ                    (adapt "qr" or "r")
    Q̂_k = (1 − Γ_k) Q̂_{k−1} + Γ_k U_Q,   U_Q = K_k ξ_k ξ_kᵀ K_kᵀ + P⁺_k − F P⁺_{k−1} Fᵀ   (adapt "qr" or "q")

``q_shape`` (D25) keeps the entries of Q̂ outside a mask at their initial values: every candidate Q̂ below
(plain update and fallback) is shaped, ``Q̂ ← M ∘ Q̂ + (1 − M) ∘ Q̂0``. The Eq. 15 guard (D26), decided run
by run and separately for R̂ and Q̂, fires when the (shaped) update is not positive definite (``TRIGGER_NOT_PD``:
every pivot of the symmetric elimination > 0, `fdd_ftc.estimation.linalg.is_positive_definite`; ``a11 > 0 and
det > 0`` for 2x2) or has a negative diagonal entry (``TRIGGER_NEG_DIAG``); the update is then replaced by::

    GUARD_PRINTED         X̂_{k−1} + Γ_k T,  T = H P⁻ Hᵀ (R̂), F P⁺_{k−1} Fᵀ (Q̂)              (Eq. 15 as printed)
    GUARD_BIASED          (1 − Γ_k) X̂_{k−1} + Γ_k v vᵀ, v = ξ (R̂), K ξ (Q̂); X̂_{k−1} if that is not PD either
    GUARD_FORGETTING_ABS  (1 − Γ_k) X̂_{k−1} + Γ_k diag(|diag U|)
    GUARD_FORGETTING_MAX  (1 − Γ_k) X̂_{k−1} + Γ_k diag(max(diag U, floor))
    GUARD_EIG_CLIP        V max(Λ, f) Vᵀ, symmetrised, for the update's V Λ Vᵀ (nearest matrix ⪰ f I),
                          f = max(floor_eig, EIG_CLIP_REL · max Λ)

GUARD_OFF keeps the plain update. Every guarded update sets the run's flag and adds one to its count. A
fixed-noise filter (EKF, AEKF) clears the flags.

Divergence (COMMON convention): after each sample a run whose x̂, P (or, adaptive, Q̂, R̂) is not finite, or
whose P is not positive definite to working precision (``P + τ max_i |P_ii| I`` fails the pivot test,
τ = ``fcfg[6]``), is stopped: ``diverged[b]`` = that sample's index, its state becomes NaN and every output
from that sample on is NaN (guard flags False, counts frozen).

Model (D3, Eqs. 16-19): ``f_d(x, u) = x + Te [θ̇, θ̈(x, u; ρ)]`` with ρ = 0 for the plain model and the
random walk ``ρ_{k+1} = ρ_k`` (Eq. 17) for the augmented one; ``F = I + Te ∂ẋ/∂x``. The element formulas of
``θ̈`` and its derivatives are `fdd_ftc.arm.analytic.acc_terms`, one definition shared with the numpy model
(an edit there recompiles this kernel: `fdd_ftc.kernels.cache`).

Outputs: sample ``k0 + j`` of run b goes to ``out[b, io0 + j]`` in the packed layout of
`fdd_ftc.estimation.ekf.output_layout` (the one definition of where each quantity sits; ``cols`` holds the
start columns of the quantities in ``KERNEL_COLUMNS`` order; a vector quantity's entries are consecutive).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

from ..arm.analytic import acc_terms

GUARD_PRINTED, GUARD_BIASED, GUARD_OFF, GUARD_FORGETTING_ABS, GUARD_FORGETTING_MAX, GUARD_EIG_CLIP = range(6)
GUARD_CODES = {"printed": GUARD_PRINTED, "biased": GUARD_BIASED, "off": GUARD_OFF,
               "forgetting_abs": GUARD_FORGETTING_ABS, "forgetting_max": GUARD_FORGETTING_MAX, "eig_clip": GUARD_EIG_CLIP}
TRIGGER_NOT_PD, TRIGGER_NEG_DIAG = 0, 1
TRIGGER_CODES = {"not_pd": TRIGGER_NOT_PD, "neg_diag": TRIGGER_NEG_DIAG}
# GUARD_EIG_CLIP clips at max(floor_eig, EIG_CLIP_REL · λ_max) (decision: a floor far below round-off of the
# largest eigenvalue, as the paper's 1e-20 next to O(1) entries, gives a matrix PD in exact arithmetic only)
EIG_CLIP_REL = 1e-12

# The packed per-sample output: its layout (order and widths) is defined once, by
# `fdd_ftc.estimation.ekf.output_layout`; ekf_steps receives the start column of each quantity it writes in
# `cols`, in this order (the kernel's own argument convention, not a layout)
KERNEL_COLUMNS = ("x", "q_hat_diag", "r_hat_diag", "p_diag", "innovation", "nis", "guard_r", "guard_q")
C_X, C_Q, C_R, C_P, C_XI, C_NIS, C_GR, C_GQ = range(len(KERNEL_COLUMNS))
# icfg entries (int64) and fcfg entries (float64) of ekf_steps
I_AUG, I_ADAPTIVE, I_ADAPT_R, I_ADAPT_Q, I_GUARD, I_TRIGGER, I_SHAPED = range(7)
F_TE, F_TAU, F_EIG_R, F_EIG_Q, F_FLOOR_R = 5, 6, 7, 8, 9  # fcfg[0:5] are the arm constants (D2)


_acc_terms = njit(cache=True, error_model="numpy", inline="always")(acc_terms)


@njit(cache=True, error_model="numpy", inline="always")
def _pd(A, W, shift):
    """``A + shift I ≻ 0`` for a symmetric k x k ``A``: ``a11 > 0 and det > 0`` for k = 2 (shift 0), else
    every pivot of the symmetric elimination without pivoting > 0 (NaN fails), the arithmetic of
    `is_positive_definite`; W is k x k scratch."""
    k = A.shape[0]
    if k == 2 and shift == 0.0:
        return A[0, 0] > 0 and A[0, 0] * A[1, 1] - A[0, 1] * A[1, 0] > 0
    for i in range(k):
        for j in range(k):
            W[i, j] = A[i, j]
        W[i, i] += shift
    for j in range(k):
        d = W[j, j]
        if not d > 0:
            return False
        for r in range(j + 1, k):
            col = W[r, j] / d
            for c in range(j + 1, k):
                W[r, c] -= col * W[j, c]
    return True


@njit(cache=True, error_model="numpy", inline="always")
def _shape(X, X0, M):
    """``X ← M ∘ X + (1 − M) ∘ X0``: entries outside the mask keep their initial value (D25)."""
    k = X.shape[0]
    for r in range(k):
        for c in range(k):
            if M[r, c] == 0.0:
                X[r, c] = X0[r, c]


@njit(cache=True, error_model="numpy")
def _eig_clip(X, floor):
    """``X ← sym(V max(Λ, f) Vᵀ)`` for ``X = V Λ Vᵀ``, ``f = max(floor, EIG_CLIP_REL · max Λ)`` (finite X only;
    the caller checks)."""
    w, V = np.linalg.eigh(X)
    k = X.shape[0]
    floor = max(floor, EIG_CLIP_REL * w[k - 1])  # eigh: ascending eigenvalues
    for r in range(k):
        for c in range(k):
            s = 0.0
            for l in range(k):
                s += V[r, l] * max(w[l], floor) * V[c, l]
            X[r, c] = s
    for r in range(k):
        for c in range(r + 1, k):
            s = 0.5 * (X[r, c] + X[c, r])
            X[r, c] = s
            X[c, r] = s


@njit(cache=True, error_model="numpy", inline="always")
def _adapt(X, U, T, v, g, guard, trigger, floor, eig_floor, X0, M, shaped, Xn, W):
    """One Algorithm 2 update of the estimate ``X`` (k x k, in place) with the Eq. 15 guard (module
    docstring); ``U`` the bracketed term, ``T`` Eq. 15's term, ``v`` the biased estimate's vector, ``Xn``
    and ``W`` scratch. Returns True when the guard replaced the update."""
    k = X.shape[0]
    omg = 1.0 - g
    for r in range(k):
        for c in range(k):
            Xn[r, c] = omg * X[r, c] + g * U[r, c]
    if shaped:
        _shape(Xn, X0, M)
    fired = False
    if guard != GUARD_OFF:
        if trigger == TRIGGER_NOT_PD:
            fired = not _pd(Xn, W, 0.0)
        else:
            for i in range(k):
                if not Xn[i, i] >= 0:
                    fired = True
    if fired:
        if guard == GUARD_PRINTED:  # Eq. 15 as printed
            for r in range(k):
                for c in range(k):
                    Xn[r, c] = X[r, c] + g * T[r, c]
        elif guard == GUARD_BIASED:  # biased Sage-Husa, else keep X̂_{k−1}
            for r in range(k):
                for c in range(k):
                    Xn[r, c] = omg * X[r, c] + g * (v[r] * v[c])
            if shaped:
                _shape(Xn, X0, M)
            if not _pd(Xn, W, 0.0):
                for r in range(k):
                    for c in range(k):
                        Xn[r, c] = X[r, c]
        elif guard == GUARD_FORGETTING_ABS or guard == GUARD_FORGETTING_MAX:
            for r in range(k):
                for c in range(k):
                    d = 0.0
                    if r == c:
                        d = abs(U[r, r]) if guard == GUARD_FORGETTING_ABS else max(U[r, r], floor[r])
                    Xn[r, c] = omg * X[r, c] + g * d
        else:  # GUARD_EIG_CLIP: Xn holds the (shaped) update; a non-finite one is left to the divergence test
            finite = True
            for r in range(k):
                for c in range(k):
                    finite = finite and math.isfinite(Xn[r, c])
            if finite:
                _eig_clip(Xn, eig_floor)
        if shaped:
            _shape(Xn, X0, M)
    for r in range(k):
        for c in range(k):
            X[r, c] = Xn[r, c]
    return fired


@njit(cache=True, error_model="numpy")
def ekf_steps(x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
              u, y, iu0, iy0, nsteps, k0, fcfg, icfg, gtab, fixed, out, cols, io0):
    """``nsteps`` samples of every run, in place (module docstring).

    Step j of run b predicts with ``u[b, iu0 + j]`` (2,), updates with ``y[b, iy0 + j]`` (2,) and is sample
    ``k0 + j``; ``fcfg`` = [arm constants (5), Te, τ, eig floor R̂, eig floor Q̂, floor R̂ (2), floor Q̂ (n)],
    ``icfg`` = [augmented, adaptive, adapt R̂, adapt Q̂, guard, trigger, shaped], ``gtab[i]`` = Γ_i,
    ``fixed`` = [Q̂0, mask] (2, n, n); ``out`` (B, ·, width) receives row ``io0 + j``, or has no rows.
    """
    B, n = x.shape[0], x.shape[1]
    consts = fcfg[0:5]
    Te, tau, eig_r, eig_q = fcfg[F_TE], fcfg[F_TAU], fcfg[F_EIG_R], fcfg[F_EIG_Q]
    floor_r = fcfg[F_FLOOR_R:F_FLOOR_R + 2]
    floor_q = fcfg[F_FLOOR_R + 2:F_FLOOR_R + 2 + n]
    augmented, adaptive = icfg[I_AUG] != 0, icfg[I_ADAPTIVE] != 0
    adapt_r, adapt_q = adaptive and icfg[I_ADAPT_R] != 0, adaptive and icfg[I_ADAPT_Q] != 0
    guard, trigger, shaped = icfg[I_GUARD], icfg[I_TRIGGER], icfg[I_SHAPED] != 0
    Q0, M = fixed[0], fixed[1]
    F = np.zeros((n, n))
    FP = np.empty((n, n))
    FPFt = np.empty((n, n))
    Pp = np.empty((n, n))
    AP = np.empty((n, n))
    Pn = np.empty((n, n))
    Qn = np.empty((n, n))
    Uq = np.empty((n, n))
    W = np.empty((n, n))
    Rn = np.empty((2, 2))
    Ur = np.empty((2, 2))
    W2 = np.empty((2, 2))
    HPH = np.empty((2, 2))  # H P⁻ Hᵀ, contiguous (a slice of Pp would compile _adapt for strided arrays)
    K = np.empty((n, 2))
    KR = np.empty((n, 2))
    xp = np.empty(n)
    dx = np.empty(n)
    xiv = np.empty(2)
    pack = out.shape[0] == B
    c_x, c_q, c_r, c_p, c_xi = cols[C_X], cols[C_Q], cols[C_R], cols[C_P], cols[C_XI]
    c_nis, c_gr, c_gq = cols[C_NIS], cols[C_GR], cols[C_GQ]
    for i in range(n):
        F[i, i] = 1.0
    F[0, 2] = Te  # θ_{k+1} = θ_k + Te θ̇_k (D3)
    F[1, 3] = Te
    for b in range(B):
        for j in range(nsteps):
            if diverged[b] < 0:
                u0, u1 = u[b, iu0 + j, 0], u[b, iu0 + j, 1]  # scalars, not views: no array made per sample
                y0, y1 = y[b, iy0 + j, 0], y[b, iy0 + j, 1]
                # -- time update (Algorithm 1 step 3): Euler model and its Jacobian (D3, Eqs. 16-19) --
                q1, q2, w1, w2 = x[b, 0], x[b, 1], x[b, 2], x[b, 3]
                r1, r2 = (x[b, 4], x[b, 5]) if augmented else (0.0, 0.0)
                acc1, acc2, dq, dw, dr = _acc_terms(
                    w1, w2, u0, u1, r1, r2, math.sin(q1), math.cos(q1), math.sin(q2), math.cos(q2),
                    math.sin(q1 + q2), math.cos(q1 + q2), consts,
                )
                xp[0] = q1 + Te * w1
                xp[1] = q2 + Te * w2
                xp[2] = w1 + Te * acc1
                xp[3] = w2 + Te * acc2
                for i in range(4, n):
                    xp[i] = x[b, i]  # ρ_{k+1} = ρ_k (Eq. 17)
                F[2, 0], F[2, 1], F[3, 0], F[3, 1] = Te * dq[0], Te * dq[1], Te * dq[2], Te * dq[3]
                F[2, 2], F[2, 3], F[3, 2], F[3, 3] = Te * dw[0] + 1.0, Te * dw[1], Te * dw[2], Te * dw[3] + 1.0
                if augmented:
                    F[2, 4], F[2, 5], F[3, 4], F[3, 5] = Te * dr[0], Te * dr[1], Te * dr[2], Te * dr[3]
                # F P Fᵀ symmetrised (D11), P⁻ = F P Fᵀ + Q̂. F = I but for F[0, 2] = F[1, 3] = Te and the θ̇ rows
                # 2, 3: the products skip its exact zeros and ones (the same sums for finite P)
                for c in range(n):
                    FP[0, c] = P[b, 0, c] + Te * P[b, 2, c]
                    FP[1, c] = P[b, 1, c] + Te * P[b, 3, c]
                    s2 = 0.0
                    s3 = 0.0
                    for l in range(n):
                        s2 += F[2, l] * P[b, l, c]
                        s3 += F[3, l] * P[b, l, c]
                    FP[2, c] = s2
                    FP[3, c] = s3
                    for r in range(4, n):
                        FP[r, c] = P[b, r, c]
                for r in range(n):
                    Pn[r, 0] = FP[r, 0] + Te * FP[r, 2]
                    Pn[r, 1] = FP[r, 1] + Te * FP[r, 3]
                    s2 = 0.0
                    s3 = 0.0
                    for l in range(n):
                        s2 += FP[r, l] * F[2, l]
                        s3 += FP[r, l] * F[3, l]
                    Pn[r, 2] = s2
                    Pn[r, 3] = s3
                    for c in range(4, n):
                        Pn[r, c] = FP[r, c]
                for r in range(n):
                    for c in range(n):
                        FPFt[r, c] = 0.5 * (Pn[r, c] + Pn[c, r])
                        Pp[r, c] = FPFt[r, c] + Q[b, r, c]
                guard_r[b] = False
                guard_q[b] = False
                if not (y0 == y0 and y1 == y1):  # dropout: predict only (no update, no adaptation)
                    for r in range(n):
                        x[b, r] = xp[r]
                        for c in range(n):
                            P[b, r, c] = Pp[r, c]
                    xi[b, 0], xi[b, 1] = np.nan, np.nan
                    nis[b] = np.nan
                else:
                    # -- measurement update (step 4), H = [I2 0]: H P⁻ Hᵀ = P⁻[:2, :2], P⁻ Hᵀ = P⁻[:, :2] --
                    s00, s01 = Pp[0, 0] + R[b, 0, 0], Pp[0, 1] + R[b, 0, 1]
                    s10, s11 = Pp[1, 0] + R[b, 1, 0], Pp[1, 1] + R[b, 1, 1]
                    det = s00 * s11 - s01 * s10
                    i00, i01, i10, i11 = s11 / det, -s01 / det, -s10 / det, s00 / det  # adj(S)/det(S)
                    xi0 = y0 - xp[0]  # innovation ξ_k
                    xi1 = y1 - xp[1]
                    nis[b] = xi0 * (i00 * xi0 + i01 * xi1) + xi1 * (i10 * xi0 + i11 * xi1)  # ξᵀ S⁻¹ ξ
                    for r in range(n):
                        K[r, 0] = Pp[r, 0] * i00 + Pp[r, 1] * i10
                        K[r, 1] = Pp[r, 0] * i01 + Pp[r, 1] * i11
                        dx[r] = K[r, 0] * xi0 + K[r, 1] * xi1  # K_k ξ_k
                        KR[r, 0] = K[r, 0] * R[b, 0, 0] + K[r, 1] * R[b, 1, 0]
                        KR[r, 1] = K[r, 0] * R[b, 0, 1] + K[r, 1] * R[b, 1, 1]
                    # Joseph form (D9/D11) with A = I − K H: A P⁻ = P⁻ − K P⁻[:2, :], A P⁻ Aᵀ = A P⁻ − (A P⁻)[:, :2] Kᵀ
                    for r in range(n):
                        for c in range(n):
                            AP[r, c] = Pp[r, c] - (K[r, 0] * Pp[0, c] + K[r, 1] * Pp[1, c])
                    for r in range(n):
                        for c in range(n):
                            Pn[r, c] = AP[r, c] - (AP[r, 0] * K[c, 0] + AP[r, 1] * K[c, 1]) + (KR[r, 0] * K[c, 0] + KR[r, 1] * K[c, 1])
                    for r in range(n):
                        x[b, r] = xp[r] + dx[r]
                        for c in range(n):
                            P[b, r, c] = 0.5 * (Pn[r, c] + Pn[c, r])  # P⁺_k, symmetrised
                    xi[b, 0], xi[b, 1] = xi0, xi1
                    updates[b] += 1
                    # -- noise adaptation (Algorithm 2 step 6) with the Eq. 15 guard (D26) and the shape of Q̂ (D25) --
                    if adapt_r or adapt_q:
                        g = gtab[updates[b]]
                        if adapt_r:
                            xiv[0], xiv[1] = xi0, xi1
                            for r in range(2):
                                for c in range(2):
                                    Ur[r, c] = xiv[r] * xiv[c] - Pp[r, c]  # ξ ξᵀ − H P⁻ Hᵀ
                            HPH[0, 0], HPH[0, 1], HPH[1, 0], HPH[1, 1] = Pp[0, 0], Pp[0, 1], Pp[1, 0], Pp[1, 1]
                            if _adapt(R[b], Ur, HPH, xiv, g, guard, trigger, floor_r, eig_r, Q0, M, False, Rn, W2):
                                guard_r[b] = True
                                count_r[b] += 1
                        if adapt_q:
                            for r in range(n):
                                for c in range(n):
                                    Uq[r, c] = dx[r] * dx[c] + P[b, r, c] - FPFt[r, c]  # K ξ ξᵀ Kᵀ + P⁺ − F P⁺_{k−1} Fᵀ
                            if _adapt(Q[b], Uq, FPFt, dx, g, guard, trigger, floor_q, eig_q, Q0, M, shaped, Qn, W):
                                guard_q[b] = True
                                count_q[b] += 1
                # -- divergence (COMMON convention): non-finite state or covariance, or P not PD --
                ok = True
                pmax = 0.0
                for r in range(n):
                    ok = ok and math.isfinite(x[b, r])
                    for c in range(n):
                        ok = ok and math.isfinite(P[b, r, c])
                        if adaptive:
                            ok = ok and math.isfinite(Q[b, r, c])
                    pmax = max(pmax, abs(P[b, r, r]))
                if adaptive:
                    for r in range(2):
                        for c in range(2):
                            ok = ok and math.isfinite(R[b, r, c])
                if ok:
                    ok = _pd(P[b], W, tau * pmax)
                if not ok:
                    diverged[b] = k0 + j
                    count_r[b] -= 1 if guard_r[b] else 0
                    count_q[b] -= 1 if guard_q[b] else 0
                    guard_r[b] = False
                    guard_q[b] = False
                    nis[b] = np.nan
                    for r in range(n):
                        x[b, r] = np.nan
                        for c in range(n):
                            P[b, r, c] = np.nan
                            Q[b, r, c] = np.nan
                    for r in range(2):
                        xi[b, r] = np.nan
                        for c in range(2):
                            R[b, r, c] = np.nan
            if pack:
                row = io0 + j
                for r in range(n):
                    out[b, row, c_x + r] = x[b, r]
                    out[b, row, c_q + r] = Q[b, r, r]
                    out[b, row, c_p + r] = P[b, r, r]
                out[b, row, c_r] = R[b, 0, 0]
                out[b, row, c_r + 1] = R[b, 1, 1]
                out[b, row, c_xi] = xi[b, 0]
                out[b, row, c_xi + 1] = xi[b, 1]
                out[b, row, c_nis] = nis[b]
                out[b, row, c_gr] = 1.0 if guard_r[b] else 0.0
                out[b, row, c_gq] = 1.0 if guard_q[b] else 0.0
