"""What the FTC blocks pass on (issue 17, survivors of `make mutants`): the shapes and dtype of ρ̃ (Fig. 1, D16),
the time and flags the wrappers hand to the block they wrap, and what `make_controller` builds from its arguments.

Blocks are duck-typed (`fdd_ftc.blocks`): a recording stand-in for the wrapped block shows exactly what the
wrapper calls it with.
"""

import numpy as np
import pytest

import arm_reference as ref_dyn
from fdd_ftc.arm import AnalyticArm
from fdd_ftc.blocks import ControlOutput
from fdd_ftc.control.ftc import CONTROLLER_NAMES, FaultTolerant, TrueFault, make_controller, reconfigure
from fdd_ftc.control.gains import NTSCGains, SMCGains
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.control.smc import SMC
from fdd_ftc.errors import ConfigError
from fdd_ftc.params import ArmParams

REF = (np.array([0.25, -0.5]), np.array([0.5, 0.25]), np.array([-0.75, 1.0]))


class Recorder:
    """A control block that records its calls and returns a fixed torque (B, 2) of ones."""

    name = "rec"

    def __init__(self):
        self.calls, self.resets = [], []

    def reset(self, batch):
        self.resets.append(batch)

    def __call__(self, t, x, ref, rho_hat=None, flags=None):
        self.calls.append((t, x, ref, rho_hat, flags))
        return ControlOutput(u=np.ones(x[..., :2].shape), extras={"mark": np.zeros(x[..., :2].shape)})


def test_rho_tilde_has_the_shape_asked_for_and_is_a_fresh_array():
    flags = np.array([True, False])
    used = reconfigure(np.array([0.5, 0.5]), flags, 0.95, (3, 2))  # one ρ̂ for a batch of 3
    np.testing.assert_array_equal(used, [[0.5, 0.0]] * 3)
    used[0, 0] = 9.0  # writable and not a view of another row
    assert used[1, 0] == 0.5
    assert reconfigure(np.full((3, 2), 0.5), np.ones((3, 2), bool), 0.95, (3, 2)).shape == (3, 2)
    # no ρ̂ (no estimator) or no flags: the nominal law, zeros of the shape asked for or of ρ̂
    assert reconfigure(None, None).shape == (2,) and not reconfigure(None, None).any()
    assert reconfigure(None, flags, shape=(4, 2)).shape == (4, 2)
    assert reconfigure(np.array([0.5, 0.5]), None, shape=(3, 2)).shape == (3, 2)
    z = reconfigure(np.full((4, 2), 0.5), None)
    assert z.shape == (4, 2) and not z.any()


def test_rho_tilde_is_float64_and_clips_to_exactly_rho_max_whatever_the_input_dtype():
    """ρ̂ from a float32 recording: clipped to the float64 ρ_max, not to float32(0.95)."""
    rho32 = np.array([[0.97, 0.25], [0.5, 0.999]], dtype=np.float32)
    used = reconfigure(rho32, np.ones((2, 2), bool), 0.95)
    assert used.dtype == np.float64
    np.testing.assert_array_equal(used, [[0.95, np.float64(np.float32(0.25))], [0.5, 0.95]])
    assert used[0, 0] == 0.95 and used[1, 1] == 0.95


def test_flags_given_as_zero_one_numbers_are_read_as_booleans():
    rho = np.array([[0.25, 0.5], [0.75, 0.125]])
    as_bool = reconfigure(rho, np.array([[True, False], [False, True]]))
    for flags in (np.array([[1.0, 0.0], [0.0, 1.0]]), np.array([[1, 0], [0, 1]], dtype=np.uint8)):
        np.testing.assert_array_equal(reconfigure(rho, flags), as_bool)


def test_fault_tolerant_passes_t_x_ref_to_the_nominal_law_and_reports_rho_used_per_run():
    base = Recorder()
    ftc = FaultTolerant(base, rho_max=0.5)
    x = np.zeros((3, 4))
    out = ftc(1.25, x, REF, np.array([0.25, 0.75]), np.array([True, True]))
    t, xx, ref, rho_hat, flags = base.calls[0]
    assert t == 1.25 and xx is x and ref is REF and rho_hat is None and flags is None  # the nominal law
    assert out.extras["rho_used"].shape == (3, 2)  # per run, as u
    np.testing.assert_array_equal(out.extras["rho_used"], [[0.25, 0.5]] * 3)
    np.testing.assert_array_equal(out.u, [[1 / 0.75, 2.0]] * 3)  # Eq. 29: u / (1 − ρ̃)
    assert "mark" in out.extras


def test_true_fault_feeds_the_true_rho_and_flags_exactly_while_rho_is_positive():
    base = Recorder()
    rho_at = {0.5: np.array([0.0, 0.25]), 1.0: np.array([0.5, -0.0])}
    ideal = TrueFault(base, lambda t: rho_at[t])
    x = np.zeros((3, 4))
    for t in (0.5, 1.0):
        ideal(t, x, REF, np.full((3, 2), 0.9), np.ones((3, 2), bool))  # the loop's ρ̂, flags: ignored
    (t0, _, _, rho0, flags0), (t1, _, _, rho1, flags1) = base.calls
    assert (t0, t1) == (0.5, 1.0)
    assert rho0.dtype == np.float64 and rho0.shape == (3, 2)
    np.testing.assert_array_equal(rho0, [[0.0, 0.25]] * 3)
    np.testing.assert_array_equal(flags0, [[False, True]] * 3)  # ρ = 0: no flag
    np.testing.assert_array_equal(flags1, [[True, False]] * 3)
    # a single state (4,): ρ and flags of one run
    ideal(0.5, np.zeros(4), REF)
    assert base.calls[-1][3].shape == (2,) and base.calls[-1][4].tolist() == [False, True]
    # integer ρ (0/1 from a table) is passed on as float64
    TrueFault(base, lambda t: np.array([0, 1]))(0.0, x, REF)
    assert base.calls[-1][3].dtype == np.float64


def test_resetting_the_wrappers_resets_the_wrapped_law_with_the_batch_size():
    base = Recorder()
    TrueFault(FaultTolerant(base), lambda t: np.zeros(2)).reset(7)
    assert base.resets == [7]
    per_run = NTSC(gains=NTSCGains(mu=np.full((3, 2), 0.05)))
    TrueFault(FaultTolerant(per_run), lambda t: np.zeros(2)).reset(3)  # per-run gains of 3 runs: fine
    with pytest.raises(ConfigError, match="per-run gains must have one row per run"):
        TrueFault(FaultTolerant(per_run), lambda t: np.zeros(2)).reset(4)


@pytest.mark.parametrize("name", CONTROLLER_NAMES)
def test_make_controller_builds_the_law_with_the_given_gains_and_arm(name):
    p2 = ArmParams(m1=1.3, m2=0.7, l1=1.1, l2=0.9, lc1=0.5, lc2=0.4, I1=0.1, I2=0.05)
    arm = AnalyticArm(p2)
    ntsc, smc = NTSCGains(beta=3.0, mu=0.2), SMCGains(lam=2.0, k=1.5)
    built = make_controller(name, ntsc=ntsc, smc=smc, rho_max=0.5, arm=arm)
    base = built.base if name.endswith("_ftc") else built
    assert isinstance(base, NTSC if name.startswith("ntsc") else SMC)
    assert base.gains is (ntsc if name.startswith("ntsc") else smc) and base.arm is arm
    if name.endswith("_ftc"):
        assert built.rho_max == 0.5
    # and it commands the given arm's torque for the given gains
    x = np.array([0.75, -0.25, 0.5, 1.0])
    e, de = x[:2] - REF[0], x[2:] - REF[1]
    if name.startswith("smc"):
        acc = REF[2] - 2.0 * de - 1.5 * np.sign(de + 2.0 * e)
    else:
        psi = e + np.sign(de) * np.abs(de) ** (5 / 3) / 3.0
        acc = REF[2] - (3 * 3.0 / 5) * (np.abs(de) + 1e-3) ** (1 - 5 / 3) * (de + psi / 0.2)
    np.testing.assert_allclose(built(0.0, x, REF).u, ref_dyn.inverse_dynamics(x, acc, p2), rtol=1e-12, atol=1e-12)
    # defaults: the paper's arm of params, default gains
    default = make_controller(name)
    base = default.base if name.endswith("_ftc") else default
    assert base.arm is None and base.params == ArmParams()


def test_unknown_names_and_rho_max_out_of_range_are_refused_with_the_rule():
    with pytest.raises(ConfigError) as exc:
        make_controller("pid")
    assert str(exc.value) == "controller = 'pid': must be one of ('smc', 'ntsc', 'smc_ftc', 'ntsc_ftc')"
    with pytest.raises(ConfigError) as exc:
        FaultTolerant(NTSC(), rho_max=1.0)
    assert str(exc.value) == "ftc.rho_max = 1.0: must be in [0, 1) (D16 default 0.95)"
