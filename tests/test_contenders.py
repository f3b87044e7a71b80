"""Issue 16: contenders enter E1 beside the paper's filters, broken ones are reported, not fatal; the registry."""

import json

import numpy as np
import pandas as pd
import pytest

from fdd_ftc.contenders import EstimationProblem, check_contender, clear, collect, register, resolve
from fdd_ftc.contenders.outcome import run_estimator
from fdd_ftc.errors import ConfigError
from fdd_ftc.estimation.run import run_filter
from fdd_ftc.experiments import RunContext, run_experiment


class MirrorEKF:
    """The project's EKF re-run through the contender door: its rows must equal the EKF's (an identity)."""

    name, kind = "mirror", "estimator"

    def estimate(self, problem):
        return run_filter("ekf", problem.u, problem.y, Te=problem.Te, t=problem.t, params=problem.params, Q0=problem.Q0,
                          R0=problem.R0, P0=problem.P0).x_hat


class Raises:
    name, kind = "raises", "estimator"

    def estimate(self, problem):
        raise RuntimeError("deliberately broken")


class WrongShape:
    name, kind = "wrong_shape", "estimator"

    def estimate(self, problem):
        return np.zeros((problem.y.shape[0], 3))


class DivergesHalfway:
    name, kind = "diverges", "estimator"

    def estimate(self, problem):
        x = np.zeros(problem.y.shape[:2] + (4,))
        x[:, problem.t >= 0.5] = np.inf
        return x


class SecondMirror(Raises):
    name = "mirror"


def _table(out, name):
    return pd.read_csv(out / "tables" / f"{name}.csv", comment="#")


@pytest.fixture(scope="module")
def e1_runs(tmp_path_factory):
    """Quick E1 on 2 seeds without contenders and with the four above (run once for the module)."""
    plain, withc = tmp_path_factory.mktemp("plain"), tmp_path_factory.mktemp("with")
    run_experiment("e1", RunContext(profile="quick", seeds=2, out_dir=plain, contenders=()))
    res, _, _ = run_experiment("e1", RunContext(profile="quick", seeds=2, out_dir=withc,
                                                contenders=(MirrorEKF(), Raises(), WrongShape(), DivergesHalfway())))
    return plain, withc, res


def test_paper_rows_and_claims_unchanged_by_contenders(e1_runs):
    plain, withc, _ = e1_runs
    a, b = _table(plain, "table5_rmse_constant_noise"), _table(withc, "table5_rmse_constant_noise")
    paper = b[b["filter"].isin(["ekf", "a_ekf"])].reset_index(drop=True)[a.columns]
    pd.testing.assert_frame_equal(a, paper, check_dtype=False)  # the error rows make "runs" a float column
    ca = json.loads((plain / "claims" / "e1.json").read_text())["claims"]
    cb = json.loads((withc / "claims" / "e1.json").read_text())["claims"]
    assert ca == cb  # the paper's claims never see a contender
    assert not (plain / "tables" / "contenders.md").exists()  # no contender, no page
    assert (plain / "tables" / "e1_noise_estimates.md").read_bytes() == (withc / "tables" / "e1_noise_estimates.md").read_bytes()


def test_mirror_rows_equal_the_ekf_rows(e1_runs):
    _, withc, _ = e1_runs
    t = _table(withc, "table5_rmse_constant_noise")
    cols = ["window", "state", "RMSE seed0", "RMSE mean", "RMSE std"]
    ekf = t[t["filter"] == "ekf"][cols].reset_index(drop=True)
    mirror = t[t["filter"] == "mirror"][cols].reset_index(drop=True)
    pd.testing.assert_frame_equal(ekf, mirror)
    assert set(t.loc[t["filter"] == "mirror", "contender status"]) == {"ran"}


def test_broken_contenders_are_reported_in_their_rows(e1_runs):
    _, withc, res = e1_runs
    t = _table(withc, "table5_rmse_constant_noise")
    status = dict(zip(t["filter"], t["contender status"]))
    assert status["raises"] == "error: RuntimeError: deliberately broken"
    assert status["wrong_shape"].startswith("error: returned shape (2, 3)")
    assert status["diverges"] == "diverged at t = 0.5 s in 2/2 runs"
    d = t[t["filter"] == "diverges"]
    assert (d["runs"] == 0).all() and np.isnan(d["RMSE mean"]).all()  # never averaged in
    page = (withc / "tables" / "contenders.md").read_text()
    for text in ("deliberately broken", "returned shape (2, 3)", "diverged at t = 0.5 s"):
        assert text in page


def test_contenders_page_states_the_paired_comparison(e1_runs):
    _, withc, res = e1_runs
    mirror = [f for f in res.contenders if f.contender == "mirror" and f.versus == "ekf"]
    assert mirror and {f.verdict for f in mirror} == {"no significant difference"}  # identical values: no test can differ
    assert all(set(f.claim.split(", ")) <= {"e1-rmse-all", "e1-rmse-after1s"} for f in res.contenders)
    ranks = [f for f in res.contenders if f.contender == "mirror" and f.verdict == "ranks"]
    assert ranks and all("mean Friedman rank over 2 blocks" in f.test for f in ranks)


def test_the_recording_holds_the_contender_under_its_name(e1_runs, rerun_cli):
    _, withc, _ = e1_runs
    out = rerun_cli("rrd", "print", withc / "rrd" / "e1.rrd")
    if out.returncode != 0:
        pytest.skip(f"rerun rrd print unavailable: {out.stderr[:200]}")
    assert "/mirror/estimate/theta1" in out.stdout and "/raises/" not in out.stdout


def test_estimator_output_is_copied_and_inputs_are_read_only():
    t = np.arange(5) * 1e-3
    p = EstimationProblem(u=np.zeros((1, 5, 2)), y=np.zeros((1, 5, 2)), t=t, Te=1e-3)
    with pytest.raises(ValueError):
        p.y[0, 0, 0] = 1.0

    class Writes:
        name, kind = "writes", "estimator"

        def estimate(self, problem):
            problem.u[0, 0, 0] = 1.0

    assert run_estimator(Writes(), p).error.startswith("error: ValueError")


def test_registry_sources_and_errors():
    assert [c.name for c in resolve("ukf")] == ["ukf"] and [c.name for c in resolve("cmaes")] == ["cmaes"]
    assert [c.name for c in resolve("tests.test_contenders:MirrorEKF")] == ["mirror"]
    for bad in ("", "nope", "no_such_module:f", "fdd_ftc.contenders.ukf:missing"):
        with pytest.raises(ConfigError, match="--contender"):
            resolve(bad)
    with pytest.raises(ConfigError, match="kind"):
        check_contender(type("K", (), {"name": "k", "kind": "filter"})())
    with pytest.raises(ConfigError, match="estimate"):
        check_contender(type("K", (), {"name": "k", "kind": "estimator"})())
    try:
        register(MirrorEKF())
        assert [c.name for c in collect()] == ["mirror"]
        assert [c.name for c in RunContext().contenders] == ["mirror"]  # the notebook path: register, then run
        with pytest.raises(ConfigError, match="unique"):
            collect(["tests.test_contenders:SecondMirror"])  # another method under a registered name
    finally:
        clear()
    assert RunContext().contenders == ()


def test_cli_flag_reaches_the_context(fdd_ftc_cli, tmp_path):
    out = fdd_ftc_cli("reproduce", "e1", "--profile", "quick", "--contender", "nope", "--out", tmp_path)
    assert out.returncode != 0 and "--contender" in out.stderr and "Traceback" not in out.stderr


def test_profile_contenders_is_the_paper_profile_with_both_shipped(monkeypatch, tmp_path):
    import fdd_ftc.experiments as experiments
    from fdd_ftc import cli
    from fdd_ftc.experiments.registry import ExperimentResult

    seen = []
    monkeypatch.setattr(experiments, "run_experiment", lambda eid, ctx: (seen.append(ctx), (ExperimentResult(), [], 0.0))[1])
    assert cli.main(["reproduce", "e1", "--profile", "contenders", "--out", str(tmp_path), "--no-progress"]) == 0
    (ctx,) = seen
    assert ctx.profile == "paper" and [c.name for c in ctx.contenders] == ["ukf", "cmaes"]
    assert cli.default_out("contenders", None) == cli.Path("reports") / "contenders"


def test_a_claim_with_the_contender_as_candidate_says_better_not_better_or_not_judged():
    from fdd_ftc.claims import Claim, Compare, Measurement
    from fdd_ftc.contenders.report import candidate_findings

    def claim(a):
        return Claim(id="e3-roc-auc", statement="a is below b", criterion=Compare("a", "<", "b"),
                     measurements={"a": Measurement(a), "b": Measurement(1.0)}, notes="x" * 400)

    got = candidate_findings("e3", [claim(0.5), claim(2.0), claim(float("nan"))], "ukf", "a_aekf", "m")
    assert [f.verdict for f in got] == ["better", "not better", "not judged"]
    assert [f.contender_value for f in got] == ["REPRODUCED", "NOT REPRODUCED", "NOT JUDGED"]
    assert all(len(f.test) == 300 and f.test.endswith("…") for f in got)


def test_status_rows_do_not_depend_on_how_long_a_contender_took():
    """A table is a function of the code and the seeds: a contender's wall seconds stay out of it."""
    import pandas as pd

    from fdd_ftc.contenders.estimators import with_status_rows
    from fdd_ftc.contenders.outcome import EstimatorRun
    from fdd_ftc.reports import Table

    table = Table("t", "T", pd.DataFrame({"filter": ["ekf", "ukf"], "RMSE": [1.0, 2.0]}), notes="N.")
    x = np.zeros((1, 3, 4))
    got = [with_status_rows(table, {"ukf": EstimatorRun("ukf", x, np.full(1, np.inf), None, s),
                                    "bad": EstimatorRun("bad", None, None, "error: ValueError: no", s)})
           for s in (0.1, 152.1)]
    assert got[0].notes == got[1].notes and got[0].frame.equals(got[1].frame)
    assert "bad: error: ValueError: no" in got[0].notes and list(got[0].frame["filter"]) == ["ekf", "ukf", "bad"]
