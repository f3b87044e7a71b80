"""Compiled steps of the batched (A-)EKF on the arm model: EKF, A-EKF, AEKF, A-AEKF (SPEC §2).

The same arithmetic as `fdd_ftc.estimation.ekf.AdaptiveEKF.step_reference` and the Euler model
`fdd_ftc.estimation.models.ArmEulerModel.predict`, as loops that update the filter's arrays in place:
state ``x̂`` (B, n), covariance ``P`` (B, n, n), noise estimates ``Q̂`` (B, n, n) and ``R̂`` (B, 2, 2),
innovation (B, 2), NIS (B,), guard flags and counts, update counts and the divergence mark (B,).
:func:`ekf_steps` runs ``nsteps`` consecutive samples of every run (run by run, so one run's state stays in
cache); the closed-loop block calls it with one sample, ``run_filter`` with the whole record (through
:func:`run_ekf_steps`, which splits a large batch over threads, the serial kernel per slice: D42). Inside a run
every product is an explicit loop (no temporaries per run). Agrees with the numpy reference to round-off
(``tests/test_kernels_ekf.py``).

Any n-joint arm (issue 13): :func:`ekf_step_arm` is one sample of the same filter on m joints (2m or 3m
states, m encoders, R̂ m x m), given the arm's forward-dynamics derivatives computed in Python (pinocchio's
analytic ABA derivatives on a URDF arm; ``tests/test_arm_filter_kernel.py``). Both kernels assemble the Euler
map of their arm and call :func:`_sample`, the one compiled definition of the rest of a sample below (generic
in m; for m = 2 the arithmetic of the 2-DoF kernel before the generalisation, operation for operation). The
inverse of S is in closed form for m = 2, through its Cholesky factor otherwise.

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
from numba import njit, prange

from ..arm.analytic import acc_terms
from . import threads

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


@njit(cache=True, error_model="numpy", inline="always")
def _spd_inverse(S, Si, L):
    """``Si ← S⁻¹`` for a symmetric m x m ``S``: the closed form ``adj(S)/det(S)`` for m = 2 (the 2-DoF
    kernel's arithmetic), else through the Cholesky factor ``S = L Lᵀ`` (``Si = L⁻ᵀ L⁻¹``; a non-PD or NaN S
    gives NaN, left to the divergence test). L is m x m scratch."""
    m = S.shape[0]
    if m == 2:
        det = S[0, 0] * S[1, 1] - S[0, 1] * S[1, 0]
        Si[0, 0], Si[0, 1], Si[1, 0], Si[1, 1] = S[1, 1] / det, -S[0, 1] / det, -S[1, 0] / det, S[0, 0] / det
        return
    for j in range(m):
        s = S[j, j]
        for l in range(j):
            s -= L[j, l] * L[j, l]
        L[j, j] = np.sqrt(s)
        for i in range(j + 1, m):
            s = S[i, j]
            for l in range(j):
                s -= L[i, l] * L[j, l]
            L[i, j] = s / L[j, j]
    for c in range(m):  # column c of L⁻¹ into the upper triangle of Si (forward substitution), then Si = L⁻ᵀ L⁻¹
        for i in range(m):
            s = 1.0 if i == c else 0.0
            for l in range(c, i):
                s -= L[i, l] * Si[c, l]
            Si[c, i] = s / L[i, i] if i >= c else 0.0
    for r in range(m):  # Si[c, i] holds (L⁻¹)[i, c]; (L⁻ᵀ L⁻¹)[r, c] = Σ_i (L⁻¹)[i, r] (L⁻¹)[i, c], i >= max(r, c)
        for c in range(r, m):
            s = 0.0
            for i in range(c, m):
                s += Si[r, i] * Si[c, i]
            L[r, c] = s
    for r in range(m):
        for c in range(r, m):
            Si[r, c] = L[r, c]
            Si[c, r] = L[r, c]


@njit(cache=True, error_model="numpy")
def _scratch(n, m):
    """The per-sample work arrays of :func:`_sample` (n states, m measurements)."""
    return (np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((n, n)),
            np.empty((n, n)), np.empty((n, n)), np.empty((n, n)), np.empty((m, m)), np.empty((m, m)),
            np.empty((m, m)), np.empty((m, m)), np.empty((m, m)), np.empty((m, m)), np.empty((n, m)),
            np.empty((n, m)), np.empty(n), np.empty(m))


@njit(cache=True, error_model="numpy", inline="always")
def _sample(b, x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged, k,
            xp, Fm, yv, fcfg, icfg, gtab, fixed, work):
    """Sample ``k`` of run ``b`` after the time update of its state, in place (module docstring).

    ``xp`` (n,) is ``x̂⁻_k = f_d(x̂⁺_{k−1}, u_{k−1})``; F is the Euler map's Jacobian ``[[I, Te I, 0], Fm,
    [0, 0, I]]`` (D3; the ρ block only when augmented): ``Fm`` (m, n) holds its θ̇ rows, the rest is fixed
    and the products skip its exact zeros and ones (the same sums for finite P). ``yv`` (m,) the encoders,
    H = [I_m 0] (D4). One definition for the 2-DoF kernel and the n-joint one (:func:`ekf_step_arm`)."""
    n, m = x.shape[1], yv.shape[0]
    Te, tau, eig_r, eig_q = fcfg[F_TE], fcfg[F_TAU], fcfg[F_EIG_R], fcfg[F_EIG_Q]
    floor_r = fcfg[F_FLOOR_R:F_FLOOR_R + m]
    floor_q = fcfg[F_FLOOR_R + m:F_FLOOR_R + m + n]
    adaptive = icfg[I_ADAPTIVE] != 0
    adapt_r, adapt_q = adaptive and icfg[I_ADAPT_R] != 0, adaptive and icfg[I_ADAPT_Q] != 0
    guard, trigger, shaped = icfg[I_GUARD], icfg[I_TRIGGER], icfg[I_SHAPED] != 0
    Q0, M = fixed[0], fixed[1]
    FP, FPFt, Pp, AP, Pn, Qn, Uq, W, S, Si, Ls, Rn, Ur, HPH, K, KR, dx, xiv = work
    # F P Fᵀ symmetrised (D11), P⁻ = F P Fᵀ + Q̂: rows r < m are θ + Te θ̇, rows m..2m−1 are Fm, the rest ρ
    for c in range(n):
        for r in range(m):
            FP[r, c] = P[b, r, c] + Te * P[b, m + r, c]
            s = Fm[r, 0] * P[b, 0, c]
            for l in range(1, n):
                s += Fm[r, l] * P[b, l, c]
            FP[m + r, c] = s
        for r in range(2 * m, n):
            FP[r, c] = P[b, r, c]
    for r in range(n):
        for c in range(m):
            Pn[r, c] = FP[r, c] + Te * FP[r, m + c]
            s = FP[r, 0] * Fm[c, 0]
            for l in range(1, n):
                s += FP[r, l] * Fm[c, l]
            Pn[r, m + c] = s
        for c in range(2 * m, n):
            Pn[r, c] = FP[r, c]
    for r in range(n):
        for c in range(n):
            FPFt[r, c] = 0.5 * (Pn[r, c] + Pn[c, r])
            Pp[r, c] = FPFt[r, c] + Q[b, r, c]
    guard_r[b] = False
    guard_q[b] = False
    dropout = False
    for i in range(m):
        dropout = dropout or not (yv[i] == yv[i])
    if dropout:  # predict only (no update, no adaptation)
        for r in range(n):
            x[b, r] = xp[r]
            for c in range(n):
                P[b, r, c] = Pp[r, c]
        for i in range(m):
            xi[b, i] = np.nan
        nis[b] = np.nan
    else:
        # -- measurement update (step 4), H = [I_m 0]: H P⁻ Hᵀ = P⁻[:m, :m], P⁻ Hᵀ = P⁻[:, :m] --
        for r in range(m):
            for c in range(m):
                S[r, c] = Pp[r, c] + R[b, r, c]
        _spd_inverse(S, Si, Ls)
        for i in range(m):
            xiv[i] = yv[i] - xp[i]  # innovation ξ_k
        s = 0.0
        for r in range(m):  # NIS = ξᵀ S⁻¹ ξ
            t = Si[r, 0] * xiv[0]
            for c in range(1, m):
                t += Si[r, c] * xiv[c]
            s = xiv[r] * t if r == 0 else s + xiv[r] * t
        nis[b] = s
        for r in range(n):
            for c in range(m):
                s = Pp[r, 0] * Si[0, c]
                for l in range(1, m):
                    s += Pp[r, l] * Si[l, c]
                K[r, c] = s
            s = K[r, 0] * xiv[0]
            for l in range(1, m):
                s += K[r, l] * xiv[l]
            dx[r] = s  # K_k ξ_k
            for c in range(m):
                s = K[r, 0] * R[b, 0, c]
                for l in range(1, m):
                    s += K[r, l] * R[b, l, c]
                KR[r, c] = s
        # Joseph form (D9/D11) with A = I − K H: A P⁻ = P⁻ − K P⁻[:m, :], A P⁻ Aᵀ = A P⁻ − (A P⁻)[:, :m] Kᵀ
        for r in range(n):
            for c in range(n):
                s = K[r, 0] * Pp[0, c]
                for l in range(1, m):
                    s += K[r, l] * Pp[l, c]
                AP[r, c] = Pp[r, c] - s
        for r in range(n):
            for c in range(n):
                s = AP[r, 0] * K[c, 0]
                t = KR[r, 0] * K[c, 0]
                for l in range(1, m):
                    s += AP[r, l] * K[c, l]
                    t += KR[r, l] * K[c, l]
                Pn[r, c] = AP[r, c] - s + t
        for r in range(n):
            x[b, r] = xp[r] + dx[r]
            for c in range(n):
                P[b, r, c] = 0.5 * (Pn[r, c] + Pn[c, r])  # P⁺_k, symmetrised
        for i in range(m):
            xi[b, i] = xiv[i]
        updates[b] += 1
        # -- noise adaptation (Algorithm 2 step 6) with the Eq. 15 guard (D26) and the shape of Q̂ (D25) --
        if adapt_r or adapt_q:
            g = gtab[updates[b]]
            if adapt_r:
                for r in range(m):
                    for c in range(m):
                        Ur[r, c] = xiv[r] * xiv[c] - Pp[r, c]  # ξ ξᵀ − H P⁻ Hᵀ
                        HPH[r, c] = Pp[r, c]  # contiguous (a slice of Pp would compile _adapt for strided arrays)
                if _adapt(R[b], Ur, HPH, xiv, g, guard, trigger, floor_r, eig_r, Q0, M, False, Rn, S):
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
        for r in range(m):
            for c in range(m):
                ok = ok and math.isfinite(R[b, r, c])
    if ok:
        ok = _pd(P[b], W, tau * pmax)
    if not ok:
        diverged[b] = k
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
        for r in range(m):
            xi[b, r] = np.nan
            for c in range(m):
                R[b, r, c] = np.nan


@njit(cache=True, error_model="numpy", inline="always")
def _pack(out, b, row, x, P, Q, R, xi, nis, guard_r, guard_q, cols):
    """Run b's current output into ``out[b, row]`` (the packed layout, module docstring)."""
    n, m = x.shape[1], R.shape[1]
    c_x, c_q, c_r, c_p, c_xi = cols[C_X], cols[C_Q], cols[C_R], cols[C_P], cols[C_XI]
    for r in range(n):
        out[b, row, c_x + r] = x[b, r]
        out[b, row, c_q + r] = Q[b, r, r]
        out[b, row, c_p + r] = P[b, r, r]
    for r in range(m):
        out[b, row, c_r + r] = R[b, r, r]
        out[b, row, c_xi + r] = xi[b, r]
    out[b, row, cols[C_NIS]] = nis[b]
    out[b, row, cols[C_GR]] = 1.0 if guard_r[b] else 0.0
    out[b, row, cols[C_GQ]] = 1.0 if guard_q[b] else 0.0


@njit(cache=True, error_model="numpy")
def ekf_steps(x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
              u, y, iu0, iy0, nsteps, k0, fcfg, icfg, gtab, fixed, out, cols, io0):
    """``nsteps`` samples of every run of the paper's 2-DoF arm, in place (module docstring).

    Step j of run b predicts with ``u[b, iu0 + j]`` (2,), updates with ``y[b, iy0 + j]`` (2,) and is sample
    ``k0 + j``; ``fcfg`` = [arm constants (5), Te, τ, eig floor R̂, eig floor Q̂, floor R̂ (2), floor Q̂ (n)],
    ``icfg`` = [augmented, adaptive, adapt R̂, adapt Q̂, guard, trigger, shaped], ``gtab[i]`` = Γ_i,
    ``fixed`` = [Q̂0, mask] (2, n, n); ``out`` (B, ·, width) receives row ``io0 + j``, or has no rows.
    """
    B, n = x.shape[0], x.shape[1]
    consts = fcfg[0:5]
    Te = fcfg[F_TE]
    augmented = icfg[I_AUG] != 0
    work = _scratch(n, 2)
    Fm = np.zeros((2, n))  # the θ̇ rows of F (D3)
    xp = np.empty(n)
    yv = np.empty(2)
    pack = out.shape[0] == B
    for b in range(B):
        for j in range(nsteps):
            if diverged[b] < 0:
                u0, u1 = u[b, iu0 + j, 0], u[b, iu0 + j, 1]  # scalars, not views: no array made per sample
                yv[0], yv[1] = y[b, iy0 + j, 0], y[b, iy0 + j, 1]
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
                Fm[0, 0], Fm[0, 1], Fm[1, 0], Fm[1, 1] = Te * dq[0], Te * dq[1], Te * dq[2], Te * dq[3]
                Fm[0, 2], Fm[0, 3], Fm[1, 2], Fm[1, 3] = Te * dw[0] + 1.0, Te * dw[1], Te * dw[2], Te * dw[3] + 1.0
                if augmented:
                    Fm[0, 4], Fm[0, 5], Fm[1, 4], Fm[1, 5] = Te * dr[0], Te * dr[1], Te * dr[2], Te * dr[3]
                _sample(b, x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged, k0 + j,
                        xp, Fm, yv, fcfg, icfg, gtab, fixed, work)
            if pack:
                _pack(out, b, io0 + j, x, P, Q, R, xi, nis, guard_r, guard_q, cols)


@njit(cache=True, error_model="numpy", parallel=True)
def ekf_steps_split(parts, x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
                    u, y, iu0, iy0, nsteps, k0, fcfg, icfg, gtab, fixed, out, cols, io0):
    """:func:`ekf_steps` on ``parts`` contiguous slices of the runs, one thread each (D42): each run is the
    serial kernel's arithmetic, so the numbers are identical for any ``parts`` (`fdd_ftc.kernels.threads`)."""
    B = x.shape[0]
    for c in prange(parts):
        lo, hi = c * B // parts, (c + 1) * B // parts
        ekf_steps(x[lo:hi], P[lo:hi], Q[lo:hi], R[lo:hi], xi[lo:hi], nis[lo:hi], guard_r[lo:hi], guard_q[lo:hi],
                  count_r[lo:hi], count_q[lo:hi], updates[lo:hi], diverged[lo:hi], u[lo:hi], y[lo:hi], iu0, iy0,
                  nsteps, k0, fcfg, icfg, gtab, fixed, out[lo:hi], cols, io0)


def run_ekf_steps(x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
                  u, y, iu0, iy0, nsteps, k0, fcfg, icfg, gtab, fixed, out, cols, io0) -> None:
    """:func:`ekf_steps`, split over threads where that pays (`fdd_ftc.kernels.threads`)."""
    args = (x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
            u, y, iu0, iy0, nsteps, k0, fcfg, icfg, gtab, fixed, out, cols, io0)
    n = threads.parts(x.shape[0], nsteps)
    if n > 1:
        ekf_steps_split(n, *args)
    else:
        ekf_steps(*args)


@njit(cache=True, error_model="numpy")
def ekf_step_arm(x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged,
                 u, y, ddq, d_q, d_dq, minv, k, fcfg, icfg, gtab, fixed, out, cols, io):
    """Sample ``k`` of every run of the filter on an n-joint `fdd_ftc.arm.ArmModel` (m joints, 2m or 3m
    states), in place, given the arm's forward dynamics and its derivatives at ``(θ̂, θ̂̇, (1 − ρ̂) u)``
    (``forward_dynamics_derivatives``: ``ddq`` (B, m), ``d_q``, ``d_dq``, ``minv`` (B, m, m); pinocchio's
    analytic ABA derivatives on a URDF arm). ``u``, ``y`` (B, m); ``fcfg`` as :func:`ekf_steps` with the
    arm constants unused; ``out`` (B, ·, width) receives row ``io``, or has no rows.

    The Euler map and its Jacobian assembled from them (D3, Eqs. 17-19; `fdd_ftc.arm.model.euler_map` is
    the numpy definition, `fdd_ftc.arm.euler_model.EulerModel` the filters' model)::

        x̂⁻ = [θ + Te θ̇, θ̇ + Te θ̈, ρ],   θ̇ rows of F: [Te ∂θ̈/∂θ, I + Te ∂θ̈/∂θ̇, −Te D⁻¹ diag(u)]
    """
    B, n, m = x.shape[0], x.shape[1], y.shape[1]
    Te = fcfg[F_TE]
    augmented = icfg[I_AUG] != 0
    work = _scratch(n, m)
    Fm = np.empty((m, n))
    xp = np.empty(n)
    pack = out.shape[0] == B
    for b in range(B):
        if diverged[b] < 0:
            for i in range(m):
                xp[i] = x[b, i] + Te * x[b, m + i]
                xp[m + i] = x[b, m + i] + Te * ddq[b, i]
                for j in range(m):
                    Fm[i, j] = Te * d_q[b, i, j]
                    Fm[i, m + j] = Te * d_dq[b, i, j] + (1.0 if i == j else 0.0)
                    if augmented:
                        Fm[i, 2 * m + j] = Te * -(minv[b, i, j] * u[b, j])  # ∂τ/∂ρ_j = −u_j e_j
            for i in range(2 * m, n):
                xp[i] = x[b, i]  # ρ_{k+1} = ρ_k (Eq. 17)
            _sample(b, x, P, Q, R, xi, nis, guard_r, guard_q, count_r, count_q, updates, diverged, k,
                    xp, Fm, y[b], fcfg, icfg, gtab, fixed, work)
        if pack:
            _pack(out, b, io, x, P, Q, R, xi, nis, guard_r, guard_q, cols)
