"""The E8 figure (`fdd_ftc.figures.arm_fdd_ftc`): its lines are the data it is given, a ρ̂ panel per faulted
actuator only, deterministic bytes, bad inputs named."""

from types import SimpleNamespace

import numpy as np
import pytest

from fdd_ftc.errors import ConfigError
from fdd_ftc.figures import WIDTH_PX, arm_fdd_ftc, png_bytes
from fdd_ftc.scenario import Fault

N, T = 6, 400


def _inputs():
    t = np.arange(T) * 0.005
    faults = (Fault(2, 0.7, 1.0, n_actuators=N), Fault(3, 0.4, 0.6, 1.6, kind="interval", n_actuators=N))
    rho = np.zeros((T, N))
    rho[t >= 1.0, 1] = 0.7
    rho[(t >= 0.6) & (t < 1.6), 2] = 0.4
    rng = np.random.default_rng(0)
    rho_hat = {"aekf": rho[None] + 0.2 * rng.standard_normal((2, T, N)), "a_aekf": rho[None] + 0.01 * rng.standard_normal((2, T, N))}
    th = {"aekf": np.full(N, 0.3), "a_aekf": np.linspace(0.05, 0.1, N)}
    err = lambda scale: scale * (1.0 + rng.random((2, T, N)))
    loop = {"ntsc": SimpleNamespace(t=t, error=err(1.0)), "ntsc_ftc": SimpleNamespace(t=t, error=err(0.1)),
            "ntsc_ftc_ideal": SimpleNamespace(t=t, error=err(1e-5))}
    return t, rho, rho_hat, th, loop, faults


def _line(ax, label):
    for ln in ax.get_lines():
        if ln.get_label() == label:
            return ln.get_xdata(), ln.get_ydata()
    raise AssertionError(f"no line {label!r}: {[ln.get_label() for ln in ax.get_lines()]}")


def test_panels_lines_and_thresholds_are_the_data():
    t, rho, rho_hat, th, loop, faults = _inputs()
    fig = arm_fdd_ftc(t, rho, rho_hat, th, loop, faults, seed=7)
    assert fig.get_figwidth() * fig.dpi == WIDTH_PX and "seed 7" in fig.get_label()
    top2, top3, bottom = fig.axes  # the faulted actuators 2 and 3, then the error norm
    assert top2.get_title() == "actuator 2" and top3.get_title() == "actuator 3"
    np.testing.assert_array_equal(_line(top3, "A-AEKF ρ̂")[1], rho_hat["a_aekf"][0, :, 2])
    np.testing.assert_array_equal(_line(top2, "true ρ")[1], rho[:, 1])
    levels = sorted({round(float(ln.get_ydata()[0]), 12) for ln in top3.get_lines() if ln.get_linestyle() == "--"})
    assert levels == sorted({-0.3, 0.3, -th["a_aekf"][2], th["a_aekf"][2]})
    _, e = _line(bottom, "NTSC-FTC, ideal FDD and state")
    np.testing.assert_allclose(e, np.linalg.norm(loop["ntsc_ftc_ideal"].error[0], axis=-1))
    assert bottom.get_yscale() == "log"
    assert png_bytes(fig) == png_bytes(arm_fdd_ftc(t, rho, rho_hat, th, loop, faults, seed=7))


def test_bad_inputs_are_named():
    t, rho, rho_hat, th, loop, faults = _inputs()
    cases = {
        "rho_true": lambda: arm_fdd_ftc(t, rho[:, :, None], rho_hat, th, loop, faults),
        "rho_hat['aekf']": lambda: arm_fdd_ftc(t, rho, {**rho_hat, "aekf": rho_hat["aekf"][:, :, :2]}, th, loop, faults),
        "thresholds['a_aekf']": lambda: arm_fdd_ftc(t, rho, rho_hat, {**th, "a_aekf": (0.1, 0.1)}, loop, faults),
        "faults": lambda: arm_fdd_ftc(t, rho, rho_hat, th, loop, ()),
        "loop": lambda: arm_fdd_ftc(t, rho, rho_hat, th, {}, faults),
    }
    for field, call in cases.items():
        with pytest.raises(ConfigError) as err:
            call()
        assert err.value.field == field
