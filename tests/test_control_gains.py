"""Gain validation: invalid gains are rejected with a message naming the gain, the value and the rule."""

import numpy as np
import pytest

from fdd_ftc.control.ftc import FaultTolerant, make_controller
from fdd_ftc.control.gains import NTSCGains, SMCGains
from fdd_ftc.control.ntsc import NTSC
from fdd_ftc.errors import ConfigError


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"p": 4}, "ntsc.p = 4: p and q must be odd positive integers"),
        ({"q": 2, "p": 3}, "ntsc.q = 2: p and q must be odd positive integers"),
        ({"p": -5}, "ntsc.p = -5: p and q must be odd positive integers"),
        ({"p": 5.5}, "ntsc.p = 5.5: p and q must be odd positive integers"),
        ({"p": 3, "q": 3}, "ntsc.p/q = '3/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
        ({"p": 7, "q": 3}, "ntsc.p/q = '7/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
        ({"beta": 0.0}, "ntsc.beta = 0: β must be > 0"),
        ({"mu": -0.1}, "ntsc.mu = -0.1: μ must be > 0 (Eq. 23)"),
        ({"eps": 0}, "ntsc.eps = 0: ε must be > 0 (D14)"),
        ({"phi": 0}, "ntsc.phi = 0: φ must be > 0 (D15)"),
        ({"dm": -1}, "ntsc.dm = -1: dm must be >= 0 (D15)"),
        ({"beta": float("nan")}, "ntsc.beta = nan: must be finite"),
        ({"variant": "paper"}, "ntsc.variant = 'paper': must be one of ('derived', 'printed')"),
        ({"beta": [[5.0, 5.0], [5.0, -1.0]]}, "ntsc.beta[1, 1] = -1: β must be > 0"),
        ({"p": [5, 9], "q": [3, 3]}, "ntsc.p/q[1] = '9/3': must satisfy 1 < p/q < 2 (Eq. 21)"),
    ],
)
def test_invalid_ntsc_gains_are_rejected_with_the_rule(kwargs, message):
    with pytest.raises(ConfigError) as exc:
        NTSCGains(**kwargs)
    assert str(exc.value) == message


@pytest.mark.parametrize(
    "kwargs, message",
    [({"lam": 0}, "smc.lam = 0: λ must be > 0"), ({"k": -2.0}, "smc.k = -2: k must be > 0")],
)
def test_invalid_smc_gains_are_rejected(kwargs, message):
    with pytest.raises(ConfigError) as exc:
        SMCGains(**kwargs)
    assert str(exc.value) == message


def test_shapes():
    with pytest.raises(ConfigError, match=r"ntsc.beta .*shape \(3,\) not allowed"):
        NTSCGains(beta=[1.0, 2.0, 3.0])
    with pytest.raises(ConfigError, match="per-run gains must share one run count"):
        NTSCGains(beta=np.ones((3, 2)), mu=np.full((4, 2), 0.1))
    g = NTSCGains(beta=np.ones((3, 2)), mu=[0.1, 0.2])
    assert g.batch == 3 and NTSCGains().batch is None
    with pytest.raises(ConfigError, match="per-run gains must have one row per run"):
        NTSC(gains=g).reset(4)
    NTSC(gains=g).reset(3)


def test_gains_are_read_only_and_frozen():
    g = NTSCGains(beta=[5.0, 6.0])
    with pytest.raises(ValueError):
        g.beta[0] = 1.0
    with pytest.raises(AttributeError):
        g.beta = 1.0
    assert g.replace(mu=0.1).mu == 0.1 and g.mu == 0.05


def test_valid_odd_pairs():
    for p, q in [(5, 3), (7, 5), (9, 5), (11, 7), (11, 9), (5.0, 3.0)]:
        g = NTSCGains(p=p, q=q)
        assert 1 < float(g.ratio) < 2


def test_controller_names_and_rho_max():
    assert [make_controller(n).name for n in ("smc", "ntsc", "smc_ftc", "ntsc_ftc")] == ["smc", "ntsc", "smc_ftc", "ntsc_ftc"]
    with pytest.raises(ConfigError, match="controller = 'pid'"):
        make_controller("pid")
    with pytest.raises(ConfigError, match=r"ftc.rho_max = 1.0: must be in \[0, 1\)"):
        FaultTolerant(NTSC(), rho_max=1.0)


def test_tuned_gains_file(tmp_path):
    import json

    from fdd_ftc.experiments.common import load_tuned_gains

    with pytest.raises(ConfigError, match="does not exist"):
        load_tuned_gains(tmp_path / "missing.json")
    path = tmp_path / "tuned_gains.json"
    prov = {"experiment": "e7", "profile": "paper", "seeds": [0, 1], "commit": "abc"}
    path.write_text(json.dumps({"ntsc": {"beta": [7.5, 3.2], "mu": [0.04, 0.08], "p": 7, "q": 5}, "cost": 1.0, "provenance": prov}))
    g, p = load_tuned_gains(path)
    np.testing.assert_array_equal(g.beta, [7.5, 3.2])
    assert float(g.ratio) == 7 / 5 and p == prov
    path.write_text(json.dumps({"ntsc": {"beta": 5.0, "mu": 0.05, "p": 4, "q": 3}, "provenance": prov}))
    with pytest.raises(ConfigError, match="ntsc.p = 4"):
        load_tuned_gains(path)
    path.write_text(json.dumps({"ntsc": {"beta": 5.0, "mu": 0.05}}))  # no provenance: which run tuned them?
    with pytest.raises(ConfigError, match="provenance"):
        load_tuned_gains(path)
    path.write_text(json.dumps({"ntsc": {"beta": 5.0, "mu": 0.05, "gamma": 1}, "provenance": prov}))
    with pytest.raises(ConfigError, match="unknown gain"):
        load_tuned_gains(path)
    path.write_text("{not json")
    with pytest.raises(ConfigError, match="cannot be read as JSON"):
        load_tuned_gains(path)
