"""Boundaries of the closed loop's comparisons (issue 17): each test sits on the boundary and on both of its
floating-point neighbours, so it fails if a comparison is flipped or moved by one ulp.

- Fault schedules: ``step`` active for ``t >= start``; ``interval`` active on ``[start, end)`` (SPEC §6 D22:
  ``ρ2 = 0.4`` for ``4 <= t < 16 s``); ``ramp`` 0 at ``start``, ``magnitude`` from ``end`` on. The loop holds
  ``ρ(t_k)`` over ``[t_k, t_k+1)`` (D3), so a fault starting exactly at a sample acts from that sample on.
- Saturation (D5): ``|u_i| <= u_max``, a command exactly at ``±u_max`` is applied as it is. At the value itself
  ``>`` and ``>=`` give the same torque (either way it is ``u_max``); the neighbours decide the direction.
- Reconfiguration (Fig. 1, D16): ``ρ̃ = clip(ρ̂, 0, ρ_max)`` while the flag is up; ``ρ̂ = ρ_max`` is used as it is.
- Decision (Eq. 20): ``g = |r| > Th``, so a residual exactly at the threshold raises no flag.
"""

import numpy as np
import pytest

from fdd_ftc import ConfigError, simulate
from fdd_ftc.blocks import ControlOutput
from fdd_ftc.control import ComputedTorque
from fdd_ftc.control.ftc import FaultTolerant, TrueFault, make_controller, reconfigure
from fdd_ftc.control.gains import RHO_MAX_DEFAULT
from fdd_ftc.estimation.decision import PAPER_THRESHOLDS, ThresholdDecision, threshold_flags
from fdd_ftc.paper_scenarios import E3_FAULTS, constant_noise
from fdd_ftc.plant import Plant
from fdd_ftc.scenario import Fault, Scenario

below = lambda v: np.nextafter(v, -np.inf)
above = lambda v: np.nextafter(v, np.inf)


# -- fault schedules ------------------------------------------------------------------------------------------


def test_an_interval_fault_is_active_at_its_start_and_not_at_its_end():
    f = Fault(actuator=2, magnitude=0.4, start=4.0, end=16.0, kind="interval")
    t = [below(4.0), 4.0, above(4.0), below(16.0), 16.0, above(16.0)]
    np.testing.assert_array_equal(f.rho(t), [0.0, 0.4, 0.4, 0.4, 0.0, 0.0])


def test_a_step_fault_is_active_from_its_start_on():
    f = Fault(actuator=1, magnitude=0.7, start=10.0)
    np.testing.assert_array_equal(f.rho([below(10.0), 10.0, above(10.0), 1e9]), [0.0, 0.7, 0.7, 0.7])


def test_a_ramp_fault_starts_at_zero_and_reaches_its_magnitude_at_its_end():
    f = Fault(actuator=1, magnitude=0.5, start=1.0, end=3.0, kind="ramp")
    r = f.rho([below(1.0), 1.0, 2.0, below(3.0), 3.0, above(3.0)])
    np.testing.assert_array_equal(r[[0, 1, 2, 4, 5]], [0.0, 0.0, 0.25, 0.5, 0.5])
    assert 0.5 - 1e-12 < r[3] < 0.5  # still rising one ulp before the end


def test_the_e3_schedule_switches_on_the_exact_samples_of_its_boundaries():
    """At Te = 1 ms, t_k = k Te lands exactly on 4, 10 and 16 s, so each switch happens at k = 1000 t."""
    sc = Scenario(name="e3", faults=E3_FAULTS)
    t = sc.times()
    rho = sc.rho(t)
    for k in (4000, 10000, 16000):
        assert t[k] == k / 1000
    np.testing.assert_array_equal(rho[[3999, 4000, 15999, 16000], 1], [0.0, 0.4, 0.4, 0.0])
    np.testing.assert_array_equal(rho[[9999, 10000, 20000], 0], [0.0, 0.7, 0.7])


def _states(faults, horizon=0.2):
    sc = Scenario(name="b", horizon=horizon, faults=tuple(faults), noise=constant_noise(1e-6, 1e-6), seeds=(0,))
    return simulate(sc, ComputedTorque(sc.arm), outputs=("x",)).x[0]


def test_the_loop_applies_a_fault_from_the_sample_at_its_start_and_releases_it_at_the_sample_at_its_end():
    """ρ(t_k) is held over [t_k, t_k+1): a fault starting at t_100 = 0.1 s first changes x_101, and an interval
    ending at t_100 stops acting from x_101 on (compared with the same fault left on)."""
    start = Fault(actuator=1, magnitude=0.5, start=0.1)
    none, on = _states([]), _states([start])
    np.testing.assert_array_equal(on[:101], none[:101])
    assert np.all(on[101, 2] != none[101, 2])  # the velocity of joint 1 feels the lost torque at once

    early = Fault(actuator=1, magnitude=0.5, start=0.05)
    ended = Fault(actuator=1, magnitude=0.5, start=0.05, end=0.1, kind="interval")
    kept, off = _states([early]), _states([ended])
    assert np.any(kept[52] != none[52])  # the fault acted from 0.05 s
    np.testing.assert_array_equal(off[:101], kept[:101])
    assert off[101, 2] != kept[101, 2]


# -- saturation at u_max (D5) ---------------------------------------------------------------------------------

U_MAX = 200.0
COMMANDS = np.array([[U_MAX, -U_MAX], [above(U_MAX), below(-U_MAX)], [below(U_MAX), above(-U_MAX)], [1e300, -1e300]])
APPLIED = np.array([[U_MAX, -U_MAX], [U_MAX, -U_MAX], [below(U_MAX), above(-U_MAX)], [U_MAX, -U_MAX]])


def test_saturation_passes_a_command_exactly_at_u_max_and_clips_one_ulp_beyond():
    np.testing.assert_array_equal(Plant(u_max=U_MAX).saturate(COMMANDS), APPLIED)


@pytest.mark.parametrize("compiled", [True, False])
def test_the_fused_plant_step_saturates_like_saturate_at_u_max(monkeypatch, compiled):
    from fdd_ftc import kernels

    monkeypatch.setattr(kernels, "ENABLED", compiled)
    plant = Plant(u_max=U_MAX)
    x = np.tile([0.5, 0.5, 1.0, -1.0], (len(COMMANDS), 1))
    x_out, ua = np.empty_like(x), np.empty((len(COMMANDS), 2))
    plant.sample_step(x, COMMANDS, 0.0, 1e-3, np.zeros(2), np.zeros((len(COMMANDS), 2)), x_out, ua)
    np.testing.assert_array_equal(ua, APPLIED)
    np.testing.assert_array_equal(x_out, Plant(u_max=None).advance(x, APPLIED, 0.0, 1e-3, np.zeros(2)))


class _Constant:
    """A controller block commanding the same torque rows (one per run) at every sample."""

    def __init__(self, u):
        self.u = np.asarray(u, dtype=float)

    def reset(self, batch):
        pass

    def __call__(self, t, x, ref, rho_hat=None, flags=None):
        return ControlOutput(u=self.u.copy())


def test_simulate_applies_and_stores_the_saturated_torque_at_the_boundary():
    sc = Scenario(name="sat", horizon=0.01, u_max=U_MAX, seeds=(0, 1, 2, 3), noise=constant_noise(0.0, 0.0))
    r = simulate(sc, _Constant(COMMANDS), outputs=("x", "u", "u_applied"))
    np.testing.assert_array_equal(r.u, np.broadcast_to(COMMANDS[:, None], r.u.shape))
    np.testing.assert_array_equal(r.u_applied, np.broadcast_to(APPLIED[:, None], r.u_applied.shape))
    assert r.x[0, -1, 2] == r.x[1, -1, 2] == r.x[3, -1, 2] != r.x[2, -1, 2]  # the arms at u_max move alike


def test_u_max_must_be_positive_and_any_positive_value_is_accepted():
    Plant(u_max=np.nextafter(0.0, 1.0))
    Scenario(u_max=np.nextafter(0.0, 1.0))
    for bad in (0.0, -0.0, below(0.0)):
        with pytest.raises(ConfigError, match="u_max"):
            Scenario(u_max=bad)


# -- reconfiguration at ρ_max (Fig. 1, D16) ---------------------------------------------------------------------


def test_reconfiguration_uses_rho_hat_exactly_at_rho_max_and_clips_beyond_it():
    rm = RHO_MAX_DEFAULT
    rho_hat = np.array([[rm, above(rm)], [below(rm), 0.0], [below(0.0), 1.5]])
    up = np.ones_like(rho_hat, dtype=bool)
    np.testing.assert_array_equal(reconfigure(rho_hat, up, rm), [[rm, rm], [below(rm), 0.0], [0.0, rm]])
    np.testing.assert_array_equal(reconfigure(rho_hat, ~up, rm), np.zeros_like(rho_hat))  # flags down: nominal


@pytest.mark.parametrize("rho_max", [RHO_MAX_DEFAULT, 0.5])
def test_the_ftc_law_divides_by_one_minus_rho_max_at_the_boundary(rho_max):
    """Eq. 29: u_i = u_nom,i / (1 − ρ̃_i); at ρ̂ = ρ_max and one ulp above it, ρ̃ = ρ_max."""
    ftc = make_controller("ntsc_ftc", rho_max=rho_max)
    nominal = make_controller("ntsc")
    x = np.array([[0.4, 0.6, 1.0, 2.0], [0.3, 0.8, -1.0, 0.5]])
    ref = (np.array([0.0, 1.0]), np.array([1.0, 0.0]), np.array([0.0, -1.0]))
    rho_hat = np.array([[rho_max, above(rho_max)], [below(rho_max), 0.0]])
    for c in (ftc, nominal):
        c.reset(2)
    out = ftc(0.0, x, ref, rho_hat, np.ones((2, 2), dtype=bool))
    u_nom = nominal(0.0, x, ref).u
    used = np.array([[rho_max, rho_max], [below(rho_max), 0.0]])
    np.testing.assert_array_equal(out.extras["rho_used"], used)
    np.testing.assert_array_equal(out.u, u_nom / (1.0 - used))


def test_rho_max_and_fault_magnitudes_are_half_open_intervals_below_one():
    FaultTolerant(make_controller("ntsc"), rho_max=below(1.0))
    FaultTolerant(make_controller("ntsc"), rho_max=0.0)
    for bad in (1.0, above(1.0), below(0.0)):
        with pytest.raises(ConfigError, match="rho_max"):
            FaultTolerant(make_controller("ntsc"), rho_max=bad)
    Fault(actuator=1, magnitude=below(1.0))
    Fault(actuator=1, magnitude=0.0)
    for bad in (1.0, below(0.0)):
        with pytest.raises(ConfigError, match="magnitude"):
            Fault(actuator=1, magnitude=bad)


def test_ideal_fdd_uses_the_true_rho_from_the_start_of_an_interval_to_its_end():
    sc = Scenario(name="ideal", faults=(Fault(actuator=2, magnitude=0.4, start=0.5, end=1.0, kind="interval"),))
    ftc = TrueFault(make_controller("ntsc_ftc"), sc.rho)
    ftc.reset(1)
    x = np.array([[0.4, 0.6, 1.0, 2.0]])
    ref = (np.zeros(2), np.zeros(2), np.zeros(2))
    used = [ftc(t, x, ref).extras["rho_used"][0, 1] for t in (below(0.5), 0.5, below(1.0), 1.0)]
    assert used == [0.0, 0.4, 0.4, 0.0]


# -- decision at the threshold (Eq. 20) -------------------------------------------------------------------------


def test_a_residual_exactly_at_the_threshold_raises_no_flag():
    th1, th2 = PAPER_THRESHOLDS
    r = np.array([[th1, -th2], [above(th1), below(-th2)], [below(th1), above(-th2)]])
    expected = [[False, False], [True, True], [False, False]]
    np.testing.assert_array_equal(threshold_flags(r, PAPER_THRESHOLDS), expected)
    np.testing.assert_array_equal(ThresholdDecision()(r), expected)
