"""A compiled filter against its numpy definition, step by step from the same state (tests/test_kernels_ekf.py,
tests/test_arm_filter_kernel.py): before each step the reference takes the compiled filter's state, so round-off
differences cannot grow over the run (an unguarded filter diverges)."""

import numpy as np

STATE = ("x", "P", "Q", "R", "innovation", "nis", "guard_r", "guard_q", "guard_r_count", "guard_q_count", "updates",
         "diverged_k")
N_FLOAT = 6  # STATE[:N_FLOAT] are compared to round-off, the rest exactly


def compare_stepwise(fast, ref, u, y) -> int:
    """Run ``fast`` (compiled) and ``ref`` (``step_reference``) over ``u``, ``y`` (steps, batch, ·); assert they
    agree at every step, to 1e-12 relative to the largest entry of each array; return the guard uses seen."""
    fast.reset(u.shape[1])
    ref.reset(u.shape[1])
    guarded = 0
    for k in range(u.shape[0]):
        for attr in STATE:
            setattr(ref, attr, getattr(fast, attr).copy())
        ref.k = fast.k
        fast.step(u[k], y[k])
        ref.step_reference(u[k], y[k])
        for attr in STATE[:N_FLOAT]:
            a, b = getattr(fast, attr), getattr(ref, attr)
            finite = np.isfinite(b)
            assert np.array_equal(finite, np.isfinite(a)), f"{attr} at step {k}: non-finite entries differ"
            # Q̂, R̂ are formed from differences of O(P) terms (U_Q = K ξ ξᵀ Kᵀ + P⁺ − F P⁺ Fᵀ), so the
            # covariances share the scale of the largest of them
            group = ("P", "Q", "R") if attr in ("P", "Q", "R") else (attr,)
            scale = max(float(np.nanmax(np.abs(getattr(ref, g)), initial=0.0)) for g in group)
            np.testing.assert_allclose(a[finite], b[finite], rtol=0, atol=1e-12 * scale, err_msg=f"{attr} at step {k}")
        for attr in STATE[N_FLOAT:]:
            np.testing.assert_array_equal(getattr(fast, attr), getattr(ref, attr), err_msg=f"{attr} at step {k}")
        guarded += int(fast.guard_r.sum() + fast.guard_q.sum())
    return guarded
