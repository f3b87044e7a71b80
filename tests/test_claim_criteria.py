"""Every claim's criterion, tested both ways (issue: tests that guard the verdicts).

For each claim of every experiment (taken from one quick run of all experiments): its criterion is the one
written here (a formula over its measurement names, so a reversed comparison or a moved threshold in an
experiment fails), hand-made measurements on the passing side give REPRODUCED, on the failing side NOT
REPRODUCED, and a diverged (NaN) measurement NOT JUDGED — never a pass. The evaluator itself is tested in
``test_claims.py``; the paper-profile variants of a criterion (more seeds, more functions) at the end.
"""

import json
import re

import numpy as np
import pytest

from fdd_ftc.claims import NOT_JUDGED, NOT_REPRODUCED, REPRODUCED, claim_from_json, expression

nan = float("nan")

# -- the criteria, as the paper's claims are read (module docstrings of the experiments) ---------------------


def _e1_quick(n=3):
    return " and ".join(f"(all(wins_{s} == n) and all(a_ekf_{s} < ekf_{s}))" for s in ("theta1", "theta2", "dtheta1", "dtheta2"))


def _identifies(k):
    per_fault = " and ".join(f"all({k}_f{e}_isolated == 1) and all({k}_f{e}_delay <= 1) and all({k}_f{e}_size_error < {k}_f{e}_th)"
                             for e in (1, 2))
    return f"{per_fault} and all({k}_false_share < 0.05)"


CRITERIA = {
    "e1-rmse-all": _e1_quick(), "e1-rmse-after1s": _e1_quick(), "e2-rmse-all": _e1_quick(), "e2-rmse-after1s": _e1_quick(),
    "e2-ekf-before-change": "all(ekf_before < 0.1)",
    "e2-ekf-diverges-a-ekf-tracks": "any(ekf_during >= 0.1) and all(a_ekf_during < 0.1)",
    "e3-a-aekf-identifies": _identifies("a_aekf"),
    "e3-aekf-fails": f"not ({_identifies('aekf')})",
    "e3-calibrated": f"({_identifies('a_aekf_cal')}) and not ({_identifies('aekf_cal')})",
    "e3-roc-auc": "all(a_aekf_finite == 1) and all(aekf_finite == 1) and all(a_aekf_auc > aekf_auc) and all(auc_diff_low > 0)",
    "e3-roc-faster-1pct": "all(a_aekf_finite == 1) and all(aekf_finite == 1) and all(a_aekf_tpr >= aekf_tpr) and "
                          + " and ".join(f"all(a_aekf_f{e}_delay < aekf_f{e}_delay) and all(a_aekf_f{e}_isolation >= aekf_f{e}_isolation)"
                                         for e in (1, 2)),
    "e4-chattering-law": "all(ntsc_tv <= 1.5) and all(smc_tv >= 5)",
    "e4-chattering-noisy": "all(ntsc_tv <= 1.5) and all(smc_tv >= 5)",
    "e4-accuracy": "all(ntsc_nominal <= smc_nominal) and all(ntsc_disturbance <= smc_disturbance)",
    "e4-robustness": "all(max_abs < 0.01)",
    "e4-faults-degrade": "all(smc_worst_joint > 0.01) and all(ntsc_worst_joint > 0.01)",
    "e5-no-ftc-degrades": "all(pre < 0.05) and any(ratio > 2)",
    "e5-ftc-keeps-tracking": "all(ratio <= 2) and all(faulty < 0.05)",
    "e5-ideal-ftc-keeps-tracking": "all(ratio <= 2) and all(faulty < 0.05)",
    "e5-close-to-ideal": "all(ratio <= 1.5) and all(faulty < 0.05)",
    "e5-ntsc-vs-smc-ftc": "all(ntsc <= smc) and all(ntsc < 0.05)",
    "e5-fdd-in-loop": "all(detected == 1) and all(isolated == 1)",
    "e6-it2fsbo-beats-sbo": "all(wins > 2)",  # the quick profile has 4 functions: more than half
    "e6-it2fsbo-competitive": "all(rank_it2fsbo <= median_baseline)",
    "e7-it2fsbo-beats-sbo": "all(wins > half) and all(p < 0.05)",
    "e7-tuning-improves": "all(it2fsbo_best < default) and all(sbo_best < default)",
    # E8 (the UR5): E1/E3/E4/E5's criteria on 6 joints (12 states), and their conjunction
    "e8-estimation": " and ".join(f"(all(wins{j} == n) and all(aekf{j} < ekf{j}))" for j in range(12)),
    "e8-fdd": "all(detected == 1) and all(isolated == 1)",
    "e8-fdd-adaptive": "all(a_aekf < aekf)",
    "e8-ntsc-vs-smc": "all(ntsc <= smc) and all(ntsc_tv <= 1.5) and all(smc_tv >= 5)",
    "e8-no-ftc-degrades": "all(pre < 0.05) and any(ratio > 2)",
    "e8-ftc-keeps-tracking": "all(ratio <= 2) and all(faulty < 0.05)",
    "e8-close-to-ideal": "all(ratio <= 1.5) and all(faulty < 0.05)",
}
E8_PARTS = ("e8-estimation", "e8-fdd", "e8-fdd-adaptive", "e8-ntsc-vs-smc", "e8-no-ftc-degrades", "e8-ftc-keeps-tracking",
            "e8-close-to-ideal")


def _prefix_names(expr: str, prefix: str) -> str:
    """``expr`` with every measurement name prefixed (numbers kept): the conjunction claim's names."""
    def one(m):
        right = m[4] if re.fullmatch(r"[-+0-9.e]+|inf", m[4]) else prefix + m[4]
        return f"{m[1]}({prefix}{m[2]} {m[3]} {right})"
    return re.sub(r"(all|any)\((\S+) (<=|>=|==|!=|<|>) ([^)]+)\)", one, expr)


CRITERIA["e8-generalises"] = " and ".join(
    (f"({_prefix_names(CRITERIA[c], c + ':')})" if " and " in CRITERIA[c] or " or " in CRITERIA[c] else _prefix_names(CRITERIA[c], c + ":"))
    for c in E8_PARTS)

# -- hand-made measurements: (passing, failing, diverged); each a dict of overrides -----------------------------


def _rmse(n=3):
    good = {"n": n, **{f"wins_{s}": n for s in ("theta1", "theta2", "dtheta1", "dtheta2")},
            **{f"ekf_{s}": 0.2 for s in ("theta1", "theta2", "dtheta1", "dtheta2")},
            **{f"a_ekf_{s}": 0.1 for s in ("theta1", "theta2", "dtheta1", "dtheta2")}}
    return good, {**good, "wins_dtheta2": n - 1}, {**good, "a_ekf_theta2": nan}


def _ident(k, good=True):
    vals = {}
    for e in (1, 2):
        vals.update({f"{k}_f{e}_isolated": [1, 1], f"{k}_f{e}_delay": [0.2, 0.99], f"{k}_f{e}_size_error": 0.01, f"{k}_f{e}_th": 0.05})
    vals[f"{k}_false_share"] = [0.0, 0.049]
    if not good:
        vals[f"{k}_f2_delay"] = [0.2, 1.01]  # isolated, one seed too late
    return vals


CASES = {
    "e1-rmse-all": _rmse(), "e1-rmse-after1s": _rmse(), "e2-rmse-all": _rmse(), "e2-rmse-after1s": _rmse(),
    "e2-ekf-before-change": ({"ekf_before": [0.01, 0.099]}, {"ekf_before": [0.01, 0.1]}, {"ekf_before": [0.01, nan]}),
    "e2-ekf-diverges-a-ekf-tracks": (
        {"ekf_during": [0.01, 0.1], "a_ekf_during": [0.05, 0.09]},
        {"ekf_during": [0.01, 0.099], "a_ekf_during": [0.05, 0.09]},  # the EKF does not diverge
        {"ekf_during": [0.01, 0.1], "a_ekf_during": [0.05, nan]}),
    "e3-a-aekf-identifies": (_ident("a_aekf"), _ident("a_aekf", False), {**_ident("a_aekf"), "a_aekf_false_share": [0.0, nan]}),
    "e3-aekf-fails": (_ident("aekf", False), _ident("aekf"), {**_ident("aekf"), "aekf_f1_size_error": nan}),
    "e3-calibrated": ({**_ident("a_aekf_cal"), **_ident("aekf_cal", False)}, {**_ident("a_aekf_cal"), **_ident("aekf_cal")},
                      {**_ident("a_aekf_cal"), **_ident("aekf_cal"), "aekf_cal_f2_delay": [0.2, nan]}),
    "e3-roc-auc": (
        {"a_aekf_finite": [1, 1, 1], "aekf_finite": [1, 1, 1], "a_aekf_auc": [0.99, 0.98], "aekf_auc": [0.9, 0.97], "auc_diff_low": [0.05, 0.001]},
        {"a_aekf_finite": [1, 1, 1], "aekf_finite": [1, 1, 1], "a_aekf_auc": [0.99, 0.98], "aekf_auc": [0.9, 0.97], "auc_diff_low": [0.05, 0.0]},
        {"a_aekf_finite": [1, nan, 1], "aekf_finite": [1, 1, 1], "a_aekf_auc": [0.99, 0.98], "aekf_auc": [0.9, 0.97], "auc_diff_low": [0.05, 0.001]}),
    "e3-roc-faster-1pct": (
        {"a_aekf_finite": [1, 1], "aekf_finite": [1, 1], "a_aekf_tpr": [0.9, 0.8], "aekf_tpr": [0.9, 0.7], "a_aekf_f1_delay": 0.1,
         "aekf_f1_delay": float("inf"), "a_aekf_f2_delay": 0.2, "aekf_f2_delay": 0.21, "a_aekf_f1_isolation": 1.0,
         "aekf_f1_isolation": 1.0, "a_aekf_f2_isolation": 1.0, "aekf_f2_isolation": 0.5},
        {"a_aekf_finite": [1, 1], "aekf_finite": [1, 1], "a_aekf_tpr": [0.9, 0.8], "aekf_tpr": [0.9, 0.7], "a_aekf_f1_delay": 0.1,
         "aekf_f1_delay": 0.2, "a_aekf_f2_delay": float("inf"), "aekf_f2_delay": float("inf"),  # both miss: not faster
         "a_aekf_f1_isolation": 1.0, "aekf_f1_isolation": 1.0, "a_aekf_f2_isolation": 1.0, "aekf_f2_isolation": 0.5},
        {"a_aekf_finite": [1, 1], "aekf_finite": [1, nan], "a_aekf_tpr": [0.9, 0.8], "aekf_tpr": [0.9, 0.7], "a_aekf_f1_delay": 0.1,
         "aekf_f1_delay": 0.2, "a_aekf_f2_delay": 0.2, "aekf_f2_delay": 0.21, "a_aekf_f1_isolation": 1.0,
         "aekf_f1_isolation": 1.0, "a_aekf_f2_isolation": 1.0, "aekf_f2_isolation": 0.5}),
    "e4-chattering-law": ({"ntsc_tv": 1.5, "smc_tv": 5.0}, {"ntsc_tv": 1.51, "smc_tv": 5.0}, {"ntsc_tv": nan, "smc_tv": 5.0}),
    "e4-chattering-noisy": ({"ntsc_tv": 1.0, "smc_tv": 100.0}, {"ntsc_tv": 1.0, "smc_tv": 4.9}, {"ntsc_tv": 1.0, "smc_tv": nan}),
    "e4-accuracy": (
        {"ntsc_nominal": [1e-4, 2e-4], "smc_nominal": [1e-4, 3e-4], "ntsc_disturbance": 1e-4, "smc_disturbance": 2e-4},
        {"ntsc_nominal": [1e-4, 4e-4], "smc_nominal": [1e-4, 3e-4], "ntsc_disturbance": 1e-4, "smc_disturbance": 2e-4},
        {"ntsc_nominal": [1e-4, nan], "smc_nominal": [1e-4, 3e-4], "ntsc_disturbance": 1e-4, "smc_disturbance": 2e-4}),
    "e4-robustness": ({"max_abs": [0.001, 0.0099]}, {"max_abs": [0.001, 0.01]}, {"max_abs": [0.001, nan]}),
    "e4-faults-degrade": ({"smc_worst_joint": [0.02, 0.011], "ntsc_worst_joint": 0.5},
                          {"smc_worst_joint": [0.02, 0.01], "ntsc_worst_joint": 0.5},
                          {"smc_worst_joint": [0.02, nan], "ntsc_worst_joint": 0.5}),
    "e5-no-ftc-degrades": ({"pre": 0.01, "ratio": [1.0, 2.01]}, {"pre": 0.01, "ratio": [1.0, 2.0]}, {"pre": nan, "ratio": [1.0, 3.0]}),
    "e5-ftc-keeps-tracking": ({"ratio": [1.0, 2.0], "faulty": 0.01}, {"ratio": [1.0, 2.01], "faulty": 0.01}, {"ratio": [1.0, nan], "faulty": 0.01}),
    "e5-ideal-ftc-keeps-tracking": ({"ratio": 1.0, "faulty": 0.049}, {"ratio": 1.0, "faulty": 0.05}, {"ratio": 1.0, "faulty": nan}),
    "e5-close-to-ideal": ({"ratio": [1.5, 1.0], "faulty": 0.01}, {"ratio": [1.51, 1.0], "faulty": 0.01}, {"ratio": [nan, 1.0], "faulty": 0.01}),
    "e5-ntsc-vs-smc-ftc": ({"ntsc": [0.01, 0.02], "smc": [0.01, 0.03]}, {"ntsc": [0.01, 0.04], "smc": [0.01, 0.03]},
                           {"ntsc": [0.01, nan], "smc": [0.01, 0.03]}),
    "e5-fdd-in-loop": ({"detected": [1, 1], "isolated": [1, 1]}, {"detected": [1, 1], "isolated": [1, 0]},
                       {"detected": [1, nan], "isolated": [1, 1]}),
    "e6-it2fsbo-beats-sbo": ({"wins": 3}, {"wins": 2}, {"wins": nan}),
    "e6-it2fsbo-competitive": ({"rank_it2fsbo": 2.5, "median_baseline": 2.5}, {"rank_it2fsbo": 2.6, "median_baseline": 2.5},
                               {"rank_it2fsbo": nan, "median_baseline": 2.5}),
    "e7-it2fsbo-beats-sbo": ({"wins": 2, "half": 1.0, "p": 0.049}, {"wins": 2, "half": 1.0, "p": 0.05}, {"wins": 2, "half": 1.0, "p": nan}),
    "e7-tuning-improves": ({"it2fsbo_best": 0.3, "sbo_best": 0.4, "default": 0.41}, {"it2fsbo_best": 0.3, "sbo_best": 0.41, "default": 0.41},
                           {"it2fsbo_best": nan, "sbo_best": 0.4, "default": 0.41}),
}


def _e8_estimation(n=2):
    good = {"n": n, **{f"wins{j}": n for j in range(12)}, **{f"ekf{j}": 0.2 for j in range(12)}, **{f"aekf{j}": 0.1 for j in range(12)}}
    return good, {**good, "wins11": n - 1}, {**good, "aekf3": nan}


CASES.update({
    "e8-estimation": _e8_estimation(),
    "e8-fdd": ({"detected": [1, 1, 1, 1], "isolated": [1, 1, 1, 1]}, {"detected": [1, 1, 1, 1], "isolated": [1, 1, 1, 0]},
               {"detected": [1, nan, 1, 1], "isolated": [1, 1, 1, 1]}),
    "e8-fdd-adaptive": ({"a_aekf": [0.1, 0.2], "aekf": [0.2, 0.21]}, {"a_aekf": [0.1, 0.21], "aekf": [0.2, 0.21]},
                        {"a_aekf": [nan, 0.1], "aekf": [0.2, 0.2]}),
    "e8-ntsc-vs-smc": ({"ntsc": [1e-3, 2e-3], "smc": [1e-3, 3e-3], "ntsc_tv": 1.5, "smc_tv": 5.0},
                       {"ntsc": [1e-3, 2e-3], "smc": [1e-3, 3e-3], "ntsc_tv": 1.51, "smc_tv": 5.0},
                       {"ntsc": [1e-3, nan], "smc": [1e-3, 3e-3], "ntsc_tv": 1.0, "smc_tv": 5.0}),
    "e8-no-ftc-degrades": ({"pre": 0.01, "ratio": [1.0, 2.01]}, {"pre": 0.01, "ratio": [1.0, 2.0]}, {"pre": nan, "ratio": [1.0, 3.0]}),
    "e8-ftc-keeps-tracking": ({"ratio": [1.0, 2.0], "faulty": 0.01}, {"ratio": [1.0, 2.01], "faulty": 0.01},
                              {"ratio": [1.0, nan], "faulty": 0.01}),
    "e8-close-to-ideal": ({"ratio": [1.5, 1.0], "faulty": 0.01}, {"ratio": [1.51, 1.0], "faulty": 0.01},
                          {"ratio": [nan, 1.0], "faulty": 0.01}),
})
_all_pass = {f"{c}:{k}": v for c in E8_PARTS for k, v in CASES[c][0].items()}
CASES["e8-generalises"] = (_all_pass, {**_all_pass, "e8-fdd-adaptive:a_aekf": [0.3, 0.2]},  # one part fails
                           {**_all_pass, "e8-fdd:isolated": [1, 1, nan, 1]})


@pytest.fixture(scope="module")
def quick_run(quick_reproduction):
    """The shared quick run of every experiment that judges claims (tests/conftest.py) and its claims by id."""
    claims = {}
    for f in sorted((quick_reproduction / "claims").glob("*.json")):
        for i, d in enumerate(json.loads(f.read_text())["claims"]):
            claims[d["id"]] = claim_from_json(d, where=f"{f.name}[{i}]")
    return quick_reproduction, claims


@pytest.fixture(scope="module")
def quick_claims(quick_run):
    return quick_run[1]


def test_every_claim_has_a_criterion_and_cases_here(quick_claims):
    assert set(quick_claims) == set(CRITERIA) == set(CASES)


@pytest.mark.parametrize("cid", sorted(CRITERIA))
def test_the_criterion_is_the_claims_reading(quick_claims, cid):
    assert expression(quick_claims[cid].criterion) == CRITERIA[cid]


@pytest.mark.parametrize("cid", sorted(CASES))
def test_the_verdict_flips_across_the_threshold_and_a_diverged_number_is_not_judged(quick_claims, cid):
    claim = quick_claims[cid]
    passing, failing, diverged = CASES[cid]
    assert claim.with_measurements(**passing).verdict == REPRODUCED
    assert claim.with_measurements(**failing).verdict == NOT_REPRODUCED
    assert claim.with_measurements(**diverged).verdict == NOT_JUDGED


def _table(out, name):
    import pandas as pd

    return pd.read_csv(out / "tables" / f"{name}.csv", comment="#")


def test_the_measurements_behind_a_verdict_are_the_tables_numbers(quick_run):
    out, claims = quick_run
    t4 = _table(out, "e4_smc_vs_ntsc")
    for case in ("nominal", "disturbance"):
        for c in ("smc", "ntsc"):
            rows = t4[(t4.case == case) & (t4.controller == c) & (t4.metric == "RMSE e after 2 s [rad]")].sort_values("joint")
            np.testing.assert_allclose(claims["e4-accuracy"].measurements[f"{c}_{case}"].array, rows["mean"], rtol=1e-9)
    t2 = _table(out, "e2_rmse_by_noise_phase")
    rows = t2[(t2.window == "before the change [1, 5) s") & (t2["filter"] == "ekf")]
    np.testing.assert_allclose(claims["e2-ekf-before-change"].measurements["ekf_before"].array, rows["RMSE / RMS(state) mean"], rtol=1e-9)
    t7 = _table(out, "e7_tuning_cost").set_index("optimiser")
    assert claims["e7-tuning-improves"].measurements["it2fsbo_best"].value == pytest.approx(t7.loc["it2fsbo", "best"], rel=1e-9)
    assert claims["e7-tuning-improves"].measurements["default"].value == pytest.approx(t7.loc["SPEC defaults (untuned)", "best"], rel=1e-9)
    ranks = _table(out, "table3_friedman_ranks").set_index("algorithm")
    for m in ("it2fsbo", "sbo", "ga", "pso", "de"):
        assert claims["e6-it2fsbo-competitive"].measurements[f"rank_{m}"].value == pytest.approx(ranks.loc[m, "mean_rank"])
    roc = _table(out, "e3_fdd_roc")
    for f in ("aekf", "a_aekf"):
        rows = roc[(roc.estimator == f) & (roc["operating point"] == "FAR 1 %")].sort_values("actuator")
        np.testing.assert_allclose(claims["e3-roc-auc"].measurements[f"{f}_auc"].array, rows["AUC"], rtol=1e-9)
        np.testing.assert_allclose(claims["e3-roc-faster-1pct"].measurements[f"{f}_th"].array, rows["threshold"], rtol=1e-9)
        np.testing.assert_allclose(claims["e3-roc-faster-1pct"].measurements[f"{f}_tpr"].array, rows["TPR"], rtol=1e-9)
    t8 = _table(out, "e8_control")
    for c in ("smc", "ntsc"):
        rows = t8[(t8.controller == c) & (t8.quantity == "RMSE after start-up [rad]")].sort_values("joint")
        np.testing.assert_allclose(claims["e8-ntsc-vs-smc"].measurements[c].array, rows["mean"], rtol=1e-9)
    t5 = _table(out, "table5_rmse_constant_noise")
    for f, key in (("ekf", "ekf_dtheta1"), ("a_ekf", "a_ekf_dtheta1")):
        row = t5[(t5.window == "whole horizon") & (t5.state == "θ̇1") & (t5["filter"] == f)]
        assert claims["e1-rmse-all"].measurements[key].value == pytest.approx(float(row["RMSE mean"].iloc[0]), rel=1e-9)


# -- the paper-profile forms of the criteria that depend on the number of seeds or functions -----------------------


def test_rmse_claims_with_six_or_more_seeds_accept_a_significant_test_or_every_seed():
    from fdd_ftc.experiments.common import rmse_claims

    states = ("theta1", "theta2", "dtheta1", "dtheta2")
    a = np.linspace(1.0, 2.0, 8)
    comparisons = {("w", s): {"n": 8, "wins": 7, "p": 0.01, "a": a, "b": a - 0.1} for s in states}
    claim = rmse_claims("e1", "Table 5", comparisons, ["w"])[0]
    assert expression(claim.criterion) == " and ".join(
        f"((all(p_{s} < 0.05) and all(a_ekf_{s} < ekf_{s})) or (all(wins_{s} == n) and all(a_ekf_{s} < ekf_{s})))" for s in states)
    assert claim.verdict == REPRODUCED  # significant, lower mean
    assert claim.with_measurements(p_theta1=0.05).verdict == NOT_REPRODUCED  # not significant, 7 of 8
    assert claim.with_measurements(p_theta1=0.05, wins_theta1=8).verdict == REPRODUCED  # lower in every seed
    assert claim.with_measurements(a_ekf_dtheta1=nan).verdict == NOT_JUDGED


def test_e6_needs_more_than_half_of_thirteen_functions():
    import pandas as pd

    from fdd_ftc.experiments.e6_benchmarks import claims

    funcs = [f"F{i}" for i in range(1, 14)]
    t3 = pd.DataFrame([{"function": f, "algorithm": m, "mean": 1.0 if m == "it2fsbo" else 2.0} for f in funcs
                       for m in ("it2fsbo", "sbo", "ga", "pso", "de")])
    ranks = pd.DataFrame([{"algorithm": m, "mean_rank": r, "it2fsbo_significantly_better": w, "it2fsbo_significantly_worse": 0}
                          for m, r, w in (("it2fsbo", 1.0, 0), ("sbo", 2.0, 7), ("ga", 3.0, 0), ("pso", 4.0, 0), ("de", 5.0, 0))])
    friedman = pd.DataFrame([{"chi2": 40.0, "p": 1e-8, "critical_difference": 1.69}])
    beats, competitive = claims(t3, ranks, 13, friedman)
    assert expression(beats.criterion) == "all(wins > 6.5)" and beats.verdict == REPRODUCED
    assert beats.with_measurements(wins=6).verdict == NOT_REPRODUCED
    assert competitive.verdict == REPRODUCED and competitive.measurements["median_baseline"].value == 4.0


def test_e5_roc_claims_compare_the_scheme_with_either_filter_in_the_loop():
    """Paper profile only (the quick profile has no AEKF in the loop): the E3 criteria with the variants' names."""
    from fdd_ftc.estimation.fdd_metrics import FaultEvent
    from fdd_ftc.estimation.roc import fdd_roc
    from fdd_ftc.experiments.roc_report import roc_claims

    t = np.arange(0.0, 6.0, 1e-3)
    rho = np.zeros((t.size, 2))
    rho[t >= 4.0, 0], rho[(t >= 2.5) & (t < 5.0), 1] = 0.7, 0.4
    events = [FaultEvent(1, 4.0, None, 0.7), FaultEvent(2, 2.5, 5.0, 0.4)]
    noise = np.random.default_rng(0).standard_normal((3, t.size, 2))
    res = {"ntsc_ftc": fdd_roc(t, rho + 0.05 * noise, rho, events, n_boot=50),
           "ntsc_ftc_aekf": fdd_roc(t, rho + 0.5 * noise, rho, events, n_boot=50)}
    auc, faster = roc_claims("e5", res, events, candidate="ntsc_ftc", baseline="ntsc_ftc_aekf", where="closed loop", Te=1e-3)
    rename = lambda s: s.replace("a_aekf", "ntsc_ftc").replace("aekf", "ntsc_ftc_aekf")
    assert (auc.id, faster.id) == ("e5-roc-auc", "e5-roc-faster-1pct")
    assert expression(auc.criterion) == rename(CRITERIA["e3-roc-auc"])
    assert expression(faster.criterion) == rename(CRITERIA["e3-roc-faster-1pct"])
    assert auc.verdict == REPRODUCED and faster.verdict == REPRODUCED
    assert auc.with_measurements(ntsc_ftc_aekf_finite=[1, nan, 1]).verdict == NOT_JUDGED
