"""Which path a control law takes and what each path commands (issue 17, survivors of `make mutants`).

The NTSC and SMC laws have three paths: the compiled kernel for a (B, 4) batch of the analytic arm, the numpy
definition for anything else (a single state, ``FDD_FTC_NO_NUMBA=1``), and the numpy definition over a given
``ArmModel``. Each is checked here against the law written out by hand (SPEC §3, Eqs. 21-25, D13-D15, D23) and
the inverse dynamics of `tests/arm_reference.py` (matrix forms from D2, not the package's formulas):

- a law over an arm commands *that* arm's inverse dynamics, batched or not;
- a single state (4,) runs the numpy law and gives the batch's row;
- the compiled kernel runs for a (B, 4) batch only, gets float64 contiguous arrays, and agrees with the numpy
  law at the switching points (s = 0 exactly, ė = 0 exactly, dm = 1 exactly) and off the saturated tanh;
- a foreign ``arm`` or a gain <= 0 is a ConfigError with the exact one-line message.
"""

import numpy as np
import pytest

import arm_reference as ref_dyn
from fdd_ftc import kernels
from fdd_ftc.arm import AnalyticArm
from fdd_ftc.control.computed_torque import ComputedTorque
from fdd_ftc.control.gains import NTSCGains, SMCGains
from fdd_ftc.control.ntsc import NTSC, compiled_law
from fdd_ftc.control.smc import SMC
from fdd_ftc.errors import ConfigError
from fdd_ftc.params import ArmParams

P = ArmParams()  # the law's params: the arm it would use without `arm`
P2 = ArmParams(m1=1.3, m2=0.7, l1=1.1, l2=0.9, lc1=0.5, lc2=0.4, I1=0.1, I2=0.05)  # the arm given
REF = (np.array([0.2, -0.4]), np.array([0.5, 0.3]), np.array([-0.7, 1.1]))
NTSC_G = NTSCGains(beta=4.0, p=7, q=5, mu=0.2, eps=1e-3, dm=0.6, phi=3.0)  # φ large: tanh(ψ/φ) is not ±1
SMC_G = SMCGains(lam=3.0, k=2.5)


def _states(n=5, seed=4):
    return np.random.default_rng(seed).uniform(-1.5, 1.5, (n, 4))


def _ntsc_acc(x, g=NTSC_G, ref=REF):
    """θ̈d + ë* − dm tanh(ψ/φ), written out: ψ = e + sgn(ė)|ė|^{p/q}/β, ë* = −(qβ/p)(|ė|+ε)^{1−p/q}(ė + ψ/μ)."""
    e, de = x[..., :2] - ref[0], x[..., 2:] - ref[1]
    p, q, beta, mu, eps = 7.0, 5.0, 4.0, 0.2, 1e-3
    psi = e + np.sign(de) * np.abs(de) ** (p / q) / beta
    edd = -(q * beta / p) * (np.abs(de) + eps) ** (1 - p / q) * (de + psi / mu)
    return ref[2] + edd - 0.6 * np.tanh(psi / 3.0), psi


def _smc_acc(x, ref=REF):
    e, de = x[..., :2] - ref[0], x[..., 2:] - ref[1]
    s = de + 3.0 * e
    return ref[2] - 3.0 * de - 2.5 * np.sign(s), s


def _ct_acc(x, ref=REF, kp=7.0, kd=3.0):
    e, de = x[..., :2] - ref[0], x[..., 2:] - ref[1]
    return ref[2] - kp * e - kd * de, e


LAWS = {
    "ntsc": (lambda **kw: NTSC(P, NTSC_G, **kw), _ntsc_acc, "psi"),
    "smc": (lambda **kw: SMC(P, SMC_G, **kw), _smc_acc, "s"),
    "computed_torque": (lambda **kw: ComputedTorque(P, kp=7.0, kd=3.0, **kw), _ct_acc, "e"),
}


@pytest.mark.parametrize("name", sorted(LAWS))
@pytest.mark.parametrize("batched", [True, False], ids=["batch", "single"])
def test_a_law_over_an_arm_commands_that_arms_inverse_dynamics(name, batched):
    build, acc_of, extra = LAWS[name]
    x = _states() if batched else _states()[2]
    law = build(arm=AnalyticArm(P2))
    law.reset(5)
    out = law(0.3, x, REF)
    acc, var = acc_of(x)
    np.testing.assert_allclose(out.u, ref_dyn.inverse_dynamics(x, acc, P2), rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(out.extras[extra], var, rtol=1e-12, atol=1e-15)
    assert out.u.shape == x[..., :2].shape
    # the arm is the one that counts: the law's params give another torque
    assert np.abs(out.u - ref_dyn.inverse_dynamics(x, acc, P)).max() > 0.1


@pytest.mark.parametrize("name", sorted(LAWS))
def test_a_single_state_runs_the_law_and_gives_the_batch_row(name):
    build, acc_of, extra = LAWS[name]
    x = _states()
    law = build()
    law.reset(5)
    batch = law(0.3, x, REF)
    for i in range(len(x)):
        one = law(0.3, x[i], REF)
        acc, var = acc_of(x[i])
        assert one.u.shape == (2,) and one.extras[extra].shape == (2,)
        np.testing.assert_allclose(one.u, ref_dyn.inverse_dynamics(x[i], acc, P), rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(one.extras[extra], var, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(batch.u[i], one.u, rtol=1e-12, atol=1e-12)
        np.testing.assert_allclose(batch.extras[extra][i], one.extras[extra], rtol=1e-12, atol=1e-15)


@pytest.mark.parametrize("name", ["ntsc", "smc"])
def test_on_the_reference_the_laws_command_the_feedforward_torque(name):
    """e = ė = 0 exactly: ψ = s = 0, sgn(0) = 0 and tanh(0) = 0, so u = D θ̈d + C θ̇d + g(θd), on every path."""
    x = np.concatenate([REF[0], REF[1]])
    feedforward = ref_dyn.inverse_dynamics(x, REF[2], P)
    build = LAWS[name][0]
    law = build()
    law.reset(3)
    for out in (law(0.0, np.tile(x, (3, 1)), REF), law(0.0, x, REF), build(arm=AnalyticArm(P))(0.0, x, REF)):
        np.testing.assert_allclose(out.u, np.broadcast_to(feedforward, out.u.shape), rtol=1e-12, atol=1e-12)
        assert not np.any(out.extras[LAWS[name][2]])


def test_the_compiled_kernel_runs_for_a_batch_only(monkeypatch):
    """The fast path (`fdd_ftc.kernels`) is taken for a (B, 4) batch of the analytic arm, and only there."""
    calls = []
    for cls in (NTSC, SMC):
        kernel = cls._KERNEL

        def spy(*args, _kernel=kernel, _cls=cls):
            calls.append(_cls.__name__)
            return _kernel(*args)

        monkeypatch.setattr(cls, "_KERNEL", staticmethod(spy))
    x = _states()
    for cls, g in ((NTSC, NTSC_G), (SMC, SMC_G)):
        law = cls(P, g)
        law.reset(5)
        fast = law(0.0, x, REF)
        np.testing.assert_allclose(fast.u, law._numpy(0.0, x, REF).u, rtol=1e-12, atol=1e-9)
        assert calls == [cls.__name__]
        law(0.0, x[0], REF)  # a single state
        cls(P, g, arm=AnalyticArm(P))(0.0, x, REF)  # a law over an arm
        assert calls == [cls.__name__]
        calls.clear()
    if kernels.ENABLED:
        monkeypatch.setattr(kernels, "ENABLED", False)  # FDD_FTC_NO_NUMBA=1: the numpy law everywhere
        NTSC(P, NTSC_G)(0.0, x, REF)
        assert calls == []


def test_compiled_law_hands_float64_contiguous_arrays_to_the_kernel_or_declines():
    seen = []

    def kernel(*args):
        seen.append(args)
        return "u", "extra"

    names = ("lam", "k")
    x = np.arange(16).reshape(2, 8)[:, ::2]  # int, not contiguous
    ref = (np.array([1, 2]), np.array([0, 1]), np.array([3, 4]))  # int
    out = compiled_law(kernel, {}, SMC_G, names, x, ref, "consts")
    assert out == ("u", "extra") and len(seen) == 1
    args = seen[0]
    for a in args[:4]:
        assert a.dtype == np.float64 and a.flags.c_contiguous
    np.testing.assert_array_equal(args[0], x)
    for a, r in zip(args[1:4], ref):
        np.testing.assert_array_equal(a, r)
    np.testing.assert_array_equal(args[4], np.full((2, 2), 3.0))
    np.testing.assert_array_equal(args[5], np.full((2, 2), 2.5))
    assert args[6] == "consts"
    # declined (None): a single state, a batch of batches, a reference of another joint count
    assert compiled_law(kernel, {}, SMC_G, names, x[0], ref, "c") is None
    assert compiled_law(kernel, {}, SMC_G, names, x[None], ref, "c") is None
    ref3 = tuple(np.zeros(3) for _ in range(3))
    assert compiled_law(kernel, {}, SMC_G, names, np.zeros((2, 6)), ref3, "c") is None
    assert len(seen) == 1


def test_the_kernels_agree_with_the_numpy_law_at_the_switching_points():
    """s = 0 exactly (SMC's sgn), ė = 0 exactly (NTSC's sgn and ε), dm = 1 exactly (the D15 term)."""
    ref = (np.array([0.25, -0.5]), np.array([0.5, 0.25]), np.array([-0.75, 1.0]))  # dyadic: e, ė exact
    rng = np.random.default_rng(9)
    x = rng.uniform(-1, 1, (6, 4))
    x[0] = np.concatenate([ref[0], ref[1]])  # e = ė = 0: s = ψ = 0
    x[1, 2:] = ref[1]  # ė = 0, e ≠ 0
    x[2, 0], x[2, 2] = 0.75, -0.5  # e1 = 0.5, ė1 = −1: s1 = ė1 + 2 e1 = 0 exactly
    for law in (SMC(P, SMCGains(lam=2.0, k=4.0)), NTSC(P, NTSCGains(dm=1.0, phi=2.0)),
                NTSC(P, NTSCGains(dm=[1.0, 0.0], phi=0.5, variant="printed"))):
        law.reset(6)
        fast, slow = law(0.0, x, ref), law._numpy(0.0, x, ref)
        np.testing.assert_allclose(fast.u, slow.u, rtol=1e-12, atol=1e-9)
        for k in slow.extras:
            np.testing.assert_allclose(fast.extras[k], slow.extras[k], rtol=1e-12, atol=1e-15)
    s = SMC(P, SMCGains(lam=2.0, k=4.0))(0.0, x, ref).extras["s"]
    assert s[2, 0] == 0.0 and s[0].tolist() == [0.0, 0.0]


@pytest.mark.parametrize("build, field", [(NTSC, "ntsc.arm"), (SMC, "smc.arm"), (ComputedTorque, "computed_torque.arm")])
def test_a_foreign_arm_is_refused_with_the_rule(build, field):
    with pytest.raises(ConfigError) as exc:
        build(arm="ur5")
    assert str(exc.value) == f"{field} = 'ur5': must be None (the paper's arm of params) or an ArmModel"
    build(arm=AnalyticArm(P2))  # an ArmModel is accepted


def test_computed_torque_gains_are_any_positive_number():
    x, (acc, _) = _states(), _ct_acc(_states(), kp=0.5, kd=0.25)
    out = ComputedTorque(P, kp=0.5, kd=0.25)(0.0, x, REF)  # gains in (0, 1) are valid
    np.testing.assert_allclose(out.u, ref_dyn.inverse_dynamics(x, acc, P), rtol=1e-12, atol=1e-12)
    for kwargs, message in (({"kp": 0.0}, "computed_torque.kp = 0.0: must be > 0"),
                            ({"kp": -2.0}, "computed_torque.kp = -2.0: must be > 0"),
                            ({"kd": 0.0}, "computed_torque.kd = 0.0: must be > 0"),
                            ({"kd": -0.5}, "computed_torque.kd = -0.5: must be > 0")):
        with pytest.raises(ConfigError) as exc:
            ComputedTorque(P, **kwargs)
        assert str(exc.value) == message
