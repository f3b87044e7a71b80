"""Gain validation at its edges (issue 17, survivors of `make mutants`): the exact one-line message for each rule
(field with the run/joint index, the offending value, the rule), the p/q check on per-joint and per-run tables,
the boundary values each rule admits, and `replace` validating again."""

import numpy as np
import pytest

from fdd_ftc.control.gains import NTSCGains, SMCGains
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.control.smc import SMC
from fdd_ftc.errors import ConfigError

NAN = float("nan")


@pytest.mark.parametrize(
    "build, kwargs, message",
    [
        # shapes: the value as given, the shape refused
        (NTSCGains, {"beta": [1.0, 2.0, 3.0]},
         "ntsc.beta = [1.0, 2.0, 3.0]: shape (3,) not allowed: use a scalar, (2,) per joint or (B, 2) per run"),
        (NTSCGains, {"mu": np.zeros((0, 2))},
         "ntsc.mu = array([], shape=(0, 2), dtype=float64): shape (0, 2) not allowed: use a scalar, (2,) per joint or (B, 2) per run"),
        (SMCGains, {"k": [1.0, 2.0, 3.0]},
         "smc.k = [1.0, 2.0, 3.0]: shape (3,) not allowed: use a scalar, (2,) per joint or (B, 2) per run"),
        # not a number: the field named
        (NTSCGains, {"beta": "5"}, "ntsc.beta = '5': must be a number or an array of numbers"),
        (SMCGains, {"lam": "5"}, "smc.lam = '5': must be a number or an array of numbers"),
        # non-finite: the first non-finite element's value
        (NTSCGains, {"beta": [5.0, np.inf]}, "ntsc.beta = inf: must be finite"),
        (NTSCGains, {"mu": [[0.1, 0.2], [NAN, 0.3]]}, "ntsc.mu = nan: must be finite"),
        # an array's bad element: its index and its value as given (not truncated to an int)
        (NTSCGains, {"beta": [5.0, -0.5]}, "ntsc.beta[1] = -0.5: β must be > 0"),
        (SMCGains, {"k": [[1.0, 2.0], [0.25, -1.5]]}, "smc.k[1, 1] = -1.5: k must be > 0"),
        (SMCGains, {"lam": [2.0, 0.0]}, "smc.lam[1] = 0: λ must be > 0"),
        # p/q: p = q = 1 is odd and positive, it is the ratio that fails
        (NTSCGains, {"p": 1, "q": 1}, "ntsc.p/q = '1/1': must satisfy 1 < p/q < 2 (Eq. 21)"),
        (NTSCGains, {"p": [5, 3], "q": [3, 3]}, "ntsc.p/q[1] = '3/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
        (NTSCGains, {"p": [5, 7], "q": [3, 3]}, "ntsc.p/q[1] = '7/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
        (NTSCGains, {"p": [[5, 5], [5, 7]], "q": 3}, "ntsc.p/q[1, 1] = '7/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
        (NTSCGains, {"p": [[5, 5], [5, 5]], "q": [[3, 3], [5, 3]]},
         "ntsc.p/q[1, 0] = '5/5': must satisfy 1 < p/q < 2 (Eq. 21)"),
        # per-run tables of different run counts
        (NTSCGains, {"beta": np.ones((3, 2)), "mu": np.full((4, 2), 0.1)},
         "ntsc.mu = 'shape (4, 2)': per-run gains must share one run count B = 3"),
        (SMCGains, {"lam": np.ones((3, 2)), "k": np.ones((4, 2))},
         "smc.k = 'shape (4, 2)': per-run gains must share one run count B = 3"),
    ],
)
def test_bad_gains_give_the_exact_message(build, kwargs, message):
    with pytest.raises(ConfigError) as exc:
        build(**kwargs)
    assert str(exc.value) == message


@pytest.mark.parametrize("law, gains, prefix", [(NTSC, NTSCGains(mu=np.full((3, 2), 0.1)), "ntsc"),
                                                (SMC, SMCGains(k=np.ones((3, 2))), "smc")])
def test_per_run_gains_of_another_batch_size_are_refused_at_reset(law, gains, prefix):
    law(gains=gains).reset(3)
    with pytest.raises(ConfigError) as exc:
        law(gains=gains).reset(4)
    assert str(exc.value) == f"{prefix} = 'B = 3': per-run gains must have one row per run (batch 4)"


def test_the_edges_each_rule_admits():
    """Any positive β, μ, ε, φ, λ, k; dm = 0; odd p, q with 1 < p/q < 2; a per-run table of one run."""
    g = NTSCGains(p=[5, 7], q=[3, 5], beta=1e-12, mu=1e-12, eps=1e-300, phi=1e-12, dm=0.0)
    np.testing.assert_array_equal(g.ratio, [5 / 3, 7 / 5])
    assert NTSCGains(p=np.full((1, 2), 9), q=np.full((1, 2), 5)).batch == 1
    assert SMCGains(lam=1e-12, k=np.full((1, 2), 1e-12)).batch == 1


def test_smc_replace_changes_one_gain_and_validates_again():
    g = SMCGains(lam=[2.0, 3.0], k=4.0)
    h = g.replace(k=[1.5, 2.5])
    np.testing.assert_array_equal(h.lam, [2.0, 3.0])
    np.testing.assert_array_equal(h.k, [1.5, 2.5])
    np.testing.assert_array_equal(g.k, 4.0)  # the original is unchanged
    assert isinstance(h, SMCGains) and not h.k.flags.writeable
    np.testing.assert_array_equal(g.replace().lam, g.lam)
    with pytest.raises(ConfigError, match=r"smc.k = 0: k must be > 0"):
        g.replace(k=0.0)
    with pytest.raises(ConfigError, match="per-run gains must share one run count"):
        SMCGains(lam=np.ones((2, 2))).replace(k=np.ones((3, 2)))
