"""`Plant.sample_step`, the loop's fused plant sample: saturation (D5), RK4 (D3), process noise (D4)."""

import numpy as np
import pytest

from fdd_ftc import kernels
from fdd_ftc.plant import Plant


def _inputs(B=7, seed=0):
    rng = np.random.default_rng(seed)
    x = rng.normal(size=(B, 4))
    u = rng.normal(size=(B, 2)) * 300  # some beyond u_max = 200
    u[0] = [np.nan, np.inf]
    u[1] = [-np.inf, -0.0]
    return x, u, np.array([0.7, 0.4]), rng.normal(size=(B, 2)) * 1e-3


@pytest.mark.parametrize("u_max, dm", [(200.0, 0.0), (None, 0.1), (50.0, 0.3)])
def test_compiled_sample_step_is_saturate_advance_and_add(u_max, dm):
    plant = Plant(u_max=u_max, disturbance_amplitude=dm)
    x, u, rho, w = _inputs()
    x_out, ua_out = np.empty_like(x), np.empty((len(x), 2))
    plant.sample_step(x, u, 0.25, 1e-3, rho, w, x_out, ua_out)
    ua = plant.saturate(u)
    want = plant.advance(x, ua, 0.25, 1e-3, np.broadcast_to(rho, (len(x), 2)))
    want[:, 2:] += w
    np.testing.assert_array_equal(ua_out, ua)  # NaN stays NaN, ±inf saturate, -0.0 kept
    np.testing.assert_array_equal(x_out, want)


def test_reference_path_agrees_with_the_compiled_one(monkeypatch):
    plant = Plant(disturbance_amplitude=0.1)
    x, u, rho, w = _inputs(seed=1)
    u = np.nan_to_num(u, posinf=1e3, neginf=-1e3, nan=0.0)
    fast = np.empty_like(x), np.empty((len(x), 2))
    plant.sample_step(x, u, 1.5, 1e-3, rho, w, *fast)
    monkeypatch.setattr(kernels, "ENABLED", False)
    ref = np.empty_like(x), np.empty((len(x), 2))
    plant.sample_step(x, u, 1.5, 1e-3, rho, w, *ref)
    np.testing.assert_array_equal(fast[1], ref[1])
    np.testing.assert_allclose(fast[0], ref[0], rtol=1e-13, atol=1e-15)
    euler = Plant(integrator="euler")
    out = np.empty_like(x), np.empty((len(x), 2))
    euler.sample_step(x, u, 1.5, 1e-3, rho, w, *out)
    want = euler.advance(x, euler.saturate(u), 1.5, 1e-3, rho)
    want[:, 2:] += w
    np.testing.assert_array_equal(out[0], want)
