"""Compiled closed loop of `fdd_ftc.loop.simulate` for its common block set: the samples of a noise chunk in one
call, no Python work per sample.

It calls the same compiled kernels as the blocks do, in the loop's order (`fdd_ftc.loop` docstring), per
sample k for every run:

1. encoder sensor without events, spikes or dropouts: ``y_k = [θ1, θ2]_k + v_k`` (D4; ``v`` the sensor block's
   noise chunk, `fdd_ftc.sensor.EncoderSensor.plain_noise_chunk`)
2. A-(A)EKF (optional): :func:`fdd_ftc.kernels.ekf_step.ekf_steps`, one sample, x̂0 at k = 0 (the block's rule)
3. decision (optional): ``g = |ρ̂| > Th or ρ̂ not finite`` (Eq. 20, `fdd_ftc.estimation.decision`)
4. NTSC or SMC law (`fdd_ftc.control.ntsc._ntsc_batch`, `fdd_ftc.control.smc._smc_batch`) on the true state or
   on x̂, optionally reconfigured: ``ρ̃ = clip(ρ̂, 0, ρ_max)`` where the flag is up and ρ̂ finite, else 0,
   ``u = u_nom / (1 − ρ̃)`` (Fig. 1, D16, Eq. 29, `fdd_ftc.control.ftc.reconfigure`)
5. plant: :func:`fdd_ftc.kernels.plant_rk4.sample_step_batch` (D3-D5; ``w`` the process-noise chunk), at the
   last sample only ``sat(u)``

Every quantity is written straight into the (B, N+1, ·) result arrays at [b, k] (an array with no rows is
not stored), and the first sample at which a run's x_k, sat(u_k), x̂_k or ρ̂_k is not finite goes to ``stop``
(the loop's divergence convention). Steps 3 and 4 restate the numpy blocks' element formulas, with numpy's
``maximum``/``minimum`` rules (the second operand on ties, so ±0 come out as numpy gives them); the tests
compare this path with the block-by-block loop for equality, bit for bit. `simulate` calls it through
``run_closed_loop_chunk``, which splits a large batch over threads, the serial kernel per slice (D42).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from ..control.ntsc import _ntsc_batch
from ..control.smc import _smc_batch
from . import threads
from .ekf_step import ekf_steps
from .plant_rk4 import sample_step_batch

LAW_NTSC, LAW_SMC = 0, 1


@njit(cache=True, error_model="numpy", inline="always")
def _np_max(a, b):
    return a if (a > b or a != a) else b  # numpy.maximum: NaN propagates, b on ties (so ±0 as numpy gives)


@njit(cache=True, error_model="numpy", inline="always")
def _np_min(a, b):
    return a if (a < b or a != a) else b  # numpy.minimum: NaN propagates, b on ties


@njit(cache=True, error_model="numpy")
def closed_loop_chunk(k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd, v, w,
                      x, x_next, u_prev, y3, u3, fb,
                      est, has_est, est_feedback, augmented,
                      has_decision, thresholds, law, gains, law_consts, ftc, rho_max,
                      u_max, plant_consts, dm, Te,
                      o_x, o_y, o_u, o_ua, o_xh, o_rh, o_fl, o_surf, o_used, stop):
    """Samples ``k_first .. k_end − 1`` (rows ``j_first ..`` of the noise chunks ``v``, ``w`` (CHUNK, B, 2)).

    ``x`` (B, 4) holds x_k on entry and x_{k_end} on return (``x_next`` scratch), ``u_prev`` (B, 2) the applied
    torque of the previous sample; ``y3``, ``u3`` (B, 1, 2) and ``fb`` (B, 4) are scratch. ``est`` = the filter's
    state arrays and kernel settings (the arguments of ``ekf_steps``), ``gains`` the law's (G, B, 2) gains.
    """
    B = x.shape[0]
    (ex, eP, eQ, eR, exi, enis, egr, egq, ecr, ecq, eupd, ediv, fcfg, icfg, gtab, fixed, no_out, cols) = est
    rho_k = np.zeros((B, 2))
    flags = np.zeros((B, 2), dtype=np.bool_)
    used = np.zeros((B, 2))
    u = np.empty((B, 2))
    ua = np.empty((B, 2))
    for k in range(k_first, k_end):
        j = j_first + (k - k_first)
        vj = v[j]
        for b in range(B):  # 1. sensor (D4)
            y3[b, 0, 0] = x[b, 0] + vj[b, 0]
            y3[b, 0, 1] = x[b, 1] + vj[b, 1]
        if has_est and k > 0:  # 2. estimator: predict with sat(u_{k−1}), update with y_k
            for b in range(B):
                u3[b, 0, 0] = u_prev[b, 0]
                u3[b, 0, 1] = u_prev[b, 1]
            ekf_steps(ex, eP, eQ, eR, exi, enis, egr, egq, ecr, ecq, eupd, ediv, u3, y3, 0, 0, 1, k, fcfg, icfg,
                      gtab, fixed, no_out, cols, 0)
        for b in range(B):  # 3. decision (Eq. 20) on ρ̂_k (0 without a fault estimate); without it flags stay down
            for i in range(2):
                rho_k[b, i] = ex[b, 4 + i] if (has_est and augmented) else 0.0
                r = rho_k[b, i] - 0.0  # residual against the nominal ρ = 0
                flags[b, i] = has_decision and (abs(r) > thresholds[i] or not math.isfinite(r))
        xf = x
        if has_est and est_feedback:
            for b in range(B):
                for i in range(4):
                    fb[b, i] = ex[b, i]
            xf = fb
        if law == LAW_NTSC:  # 4. controller
            u_nom, surf = _ntsc_batch(xf, thd[k], dthd[k], ddthd[k], gains[0], gains[1], gains[2], gains[3], gains[4],
                                      gains[5], gains[6], gains[7], law_consts)
        else:
            u_nom, surf = _smc_batch(xf, thd[k], dthd[k], ddthd[k], gains[0], gains[1], law_consts)
        for b in range(B):
            for i in range(2):
                if ftc:  # Fig. 1, D16: ρ̃ = clip(ρ̂, 0, ρ_max) where flagged and finite; Eq. 29
                    r = rho_k[b, i]
                    used[b, i] = _np_min(_np_max(r, 0.0), rho_max) if (flags[b, i] and math.isfinite(r)) else 0.0
                    u[b, i] = u_nom[b, i] / (1.0 - used[b, i])
                else:
                    u[b, i] = u_nom[b, i]
        if k < N:  # 5. plant (D3-D5)
            sample_step_batch(x, u, u_max, rho[k], t[k], Te, plant_consts, dm, w[j], x_next, ua)
        else:
            for b in range(B):
                for i in range(2):
                    s = u[b, i]
                    if s > u_max:
                        s = u_max
                    elif s < -u_max:
                        s = -u_max
                    ua[b, i] = s
        for b in range(B):  # storage and the divergence test (COMMON convention)
            ok = True
            for i in range(4):
                ok = ok and math.isfinite(x[b, i])
                if o_x.shape[0]:
                    o_x[b, k, i] = x[b, i]
            for i in range(2):
                ok = ok and math.isfinite(ua[b, i])
                if o_y.shape[0]:
                    o_y[b, k, i] = y3[b, 0, i]
                if o_u.shape[0]:
                    o_u[b, k, i] = u[b, i]
                if o_ua.shape[0]:
                    o_ua[b, k, i] = ua[b, i]
                if o_fl.shape[0]:
                    o_fl[b, k, i] = flags[b, i]
                if o_surf.shape[0]:
                    o_surf[b, k, i] = surf[b, i]
                if o_used.shape[0]:
                    o_used[b, k, i] = used[b, i]
            if has_est:
                for i in range(4):
                    ok = ok and math.isfinite(ex[b, i])
                    if o_xh.shape[0]:
                        o_xh[b, k, i] = ex[b, i]
                if augmented:
                    for i in range(2):
                        ok = ok and math.isfinite(ex[b, 4 + i])
                        if o_rh.shape[0]:
                            o_rh[b, k, i] = ex[b, 4 + i]
            if not ok and stop[b] < 0:
                stop[b] = k
            u_prev[b, 0] = ua[b, 0]
            u_prev[b, 1] = ua[b, 1]
            if k < N:
                for i in range(4):
                    x[b, i] = x_next[b, i]


@njit(cache=True, error_model="numpy", parallel=True)
def closed_loop_split(parts, k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd, v, w,
                      x, x_next, u_prev, y3, u3, fb,
                      est, has_est, est_feedback, augmented,
                      has_decision, thresholds, law, gains, law_consts, ftc, rho_max,
                      u_max, plant_consts, dm, Te,
                      o_x, o_y, o_u, o_ua, o_xh, o_rh, o_fl, o_surf, o_used, stop):
    """:func:`closed_loop_chunk` on ``parts`` contiguous slices of the runs, one thread each (D42): each run is
    the serial kernel's arithmetic, so the numbers are identical for any ``parts`` (`fdd_ftc.kernels.threads`).
    The noise chunks and the gains, whose run axis is not the first, are copied per slice."""
    B = x.shape[0]
    (ex, eP, eQ, eR, exi, enis, egr, egq, ecr, ecq, eupd, ediv, fcfg, icfg, gtab, fixed, no_out, cols) = est
    for c in prange(parts):
        lo, hi = c * B // parts, (c + 1) * B // parts
        est_c = (ex[lo:hi], eP[lo:hi], eQ[lo:hi], eR[lo:hi], exi[lo:hi], enis[lo:hi], egr[lo:hi], egq[lo:hi],
                 ecr[lo:hi], ecq[lo:hi], eupd[lo:hi], ediv[lo:hi], fcfg, icfg, gtab, fixed, no_out, cols)
        closed_loop_chunk(k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd,
                          np.ascontiguousarray(v[:, lo:hi]), np.ascontiguousarray(w[:, lo:hi]),
                          x[lo:hi], x_next[lo:hi], u_prev[lo:hi], y3[lo:hi], u3[lo:hi], fb[lo:hi],
                          est_c, has_est, est_feedback, augmented,
                          has_decision, thresholds, law, np.ascontiguousarray(gains[:, lo:hi]), law_consts, ftc,
                          rho_max, u_max, plant_consts, dm, Te,
                          o_x[lo:hi], o_y[lo:hi], o_u[lo:hi], o_ua[lo:hi], o_xh[lo:hi], o_rh[lo:hi], o_fl[lo:hi],
                          o_surf[lo:hi], o_used[lo:hi], stop[lo:hi])


def run_closed_loop_chunk(k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd, v, w, x, *args) -> None:
    """:func:`closed_loop_chunk` with its arguments, split over threads where that pays
    (`fdd_ftc.kernels.threads`)."""
    n = threads.parts(x.shape[0], k_end - k_first)
    if n > 1:
        closed_loop_split(n, k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd, v, w, x, *args)
    else:
        closed_loop_chunk(k_first, k_end, j_first, N, t, rho, thd, dthd, ddthd, v, w, x, *args)
