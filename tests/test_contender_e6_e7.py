"""Issue 16: optimiser contenders in E6 (Table 3) and E7 (NTSC tuning): same budget and seeds, extra rows only."""

import json

import numpy as np
import pandas as pd
import pytest

from fdd_ftc.contenders.cma import CMAESContender
from fdd_ftc.experiments import RunContext, run_experiment
from fdd_ftc.experiments.common import TUNING_PROFILES
from fdd_ftc.experiments.e6_benchmarks import PROFILES


class Broken:
    name, kind = "broken_opt", "optimiser"

    def minimize(self, fun, bounds, *, budget, pop_size, seed):
        raise ZeroDivisionError("deliberately broken")


def _csv(out, name):
    return pd.read_csv(out / "tables" / f"{name}.csv", comment="#")


@pytest.fixture(scope="module")
def e6(tmp_path_factory):
    plain, withc = tmp_path_factory.mktemp("plain"), tmp_path_factory.mktemp("with")
    run_experiment("e6", RunContext(profile="quick", seeds=2, out_dir=plain, contenders=(), jobs=2))
    res, _, _ = run_experiment("e6", RunContext(profile="quick", seeds=2, out_dir=withc, contenders=(CMAESContender(), Broken()),
                                                jobs=2))
    return plain, withc, res


def test_e6_paper_rows_unchanged_and_contender_rows_added(e6):
    plain, withc, res = e6
    a, b = _csv(plain, "table3_benchmark_results"), _csv(withc, "table3_benchmark_results")
    paper = b[~b["algorithm"].isin(["cmaes", "broken_opt"])].reset_index(drop=True)[a.columns]
    pd.testing.assert_frame_equal(a, paper, check_dtype=False)
    assert json.loads((plain / "claims" / "e6.json").read_text())["claims"] == json.loads((withc / "claims" / "e6.json").read_text())["claims"]
    cma = b[b["algorithm"] == "cmaes"]
    assert list(cma["function"]) == list(PROFILES["quick"].functions) and (cma["runs"] == 2).all()
    assert set(cma["contender status"]) == {"ran"} and np.isfinite(cma["p_vs_it2fsbo"]).all()
    broken = b[b["algorithm"] == "broken_opt"]
    assert list(broken["contender status"]) == ["error: ZeroDivisionError: deliberately broken"]
    ranks = _csv(withc, "table3_friedman_ranks")
    assert "cmaes" in set(ranks["algorithm"]) and "broken_opt" not in set(ranks["algorithm"])
    assert any(f.contender == "cmaes" and f.verdict == "ranks" for f in res.contenders)
    assert any(f.contender == "broken_opt" and "deliberately broken" in f.verdict for f in res.contenders)


def test_e7_cmaes_rows_spend_the_budget(tmp_path):
    res, _, _ = run_experiment("e7", RunContext(profile="quick", out_dir=tmp_path, contenders=(CMAESContender(),)))
    t = _csv(tmp_path, "e7_tuned_gains")
    cma = t[t["optimiser"] == "cmaes"]
    prof = TUNING_PROFILES["quick"]
    assert len(cma) == prof["runs"] and (cma["evaluations"] == prof["budget"]).all()
    assert list(cma["seed"]) == list(t.loc[t["optimiser"] == "it2fsbo", "seed"])  # the same seeds
    assert "cmaes" in set(_csv(tmp_path, "e7_tuning_cost")["optimiser"])
    assert {f.versus for f in res.contenders if f.contender == "cmaes"} >= {"it2fsbo", "sbo"}
    gains = json.loads((tmp_path / "tuned_gains.json").read_text())
    assert gains["provenance"]["experiment"] == "e7"  # E4/E5 still get IT2FSBO's gains
