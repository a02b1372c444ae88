"""The contrasts of a lab study: who is paired with whom, who is left out and why, and the
three estimates of each contrast against scipy and statsmodels by hand (docs/design.md §12.2)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import patsy
import pytest
import statsmodels.formula.api as smf
from hypothesis import given, settings, strategies as st
from scipy import stats

from study.analysis.models import fit_mixed
from study.analysis.results import (CONTRAST_COLUMNS, CONTRAST_METHODS, DIFFERENCE_COLUMNS, EXCLUSION_COLUMNS,
                                    MIN_BOOTSTRAP_PARTICIPANTS, MIN_RUN_STEPS, PAIR_COLUMNS, analyze_study, pair_runs,
                                    parse_contrast)
from study.analysis.runs import RUN_COLUMNS, StudyRuns
from study.errors import InputError
from study.statistics import BOOTSTRAP_METHOD, BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED

PP = ("personalised", "passive")
ORDERS = (("passive", "personalised", "paper-smpc"), ("personalised", "paper-smpc", "passive"),
          ("paper-smpc", "passive", "personalised"), ("passive", "paper-smpc", "personalised"),
          ("personalised", "passive", "paper-smpc"), ("paper-smpc", "personalised", "passive"))


def run(participant, condition, mpg, position=1, session=1, number=None, seed=1, scenario="paper-1",
        status="complete", recovered=False, practice=False, steps=600, group=0, **more) -> dict:
    return {"participant": participant, "session": session, "run": position + 1 if number is None else number,
            "block": condition, "condition": condition, "group": group, "position": position, "practice": practice,
            "scenario": scenario, "seed": seed, "status": status, "recovered": recovered, "steps": steps,
            "mpg": mpg, **more}


def study(rows, protocol_groups=None) -> StudyRuns:
    return StudyRuns(Path("lab"), pd.DataFrame(rows).reindex(columns=list(RUN_COLUMNS)), {}, (),
                     protocol_groups=protocol_groups)


def crossover(mpg: dict[str, tuple[float, float]]) -> list[dict]:
    """Participant -> (personalised, passive) mpg, driven in alternating order on seed 1."""
    rows = []
    for i, (participant, (a, b)) in enumerate(mpg.items()):
        first, second = (("personalised", a), ("passive", b)) if i % 2 == 0 else (("passive", b), ("personalised", a))
        rows += [run(participant, "passive", 30.0, position=0, practice=True, seed=100, number=1, group=i % 2),
                 run(participant, *first, position=1, group=i % 2), run(participant, *second, position=2, group=i % 2)]
    return rows


HAND = {"P01": (33.1, 31.0), "P02": (32.4, 31.9), "P03": (35.0, 32.2), "P04": (31.2, 31.5), "P05": (34.0, 32.0)}
HAND8 = dict(HAND, P06=(33.4, 30.8), P07=(32.0, 32.3), P08=(36.1, 33.0))


def rows_of(table: pd.DataFrame, contrast: str, method: str | None = None) -> pd.DataFrame:
    chosen = table[table["contrast"] == contrast]
    return chosen if method is None else chosen[chosen["method"] == method].iloc[0]


def test_the_contrast_t_interval_is_scipys_ttest_rel_interval_on_the_pairs():
    analysis = analyze_study(study(crossover(HAND)), [PP])
    a, b = (np.array([v[i] for v in HAND.values()]) for i in (0, 1))
    test = stats.ttest_rel(a, b)
    ci = test.confidence_interval(confidence_level=0.95)
    t = rows_of(analysis.contrasts, "personalised-passive", "paired-t")
    assert (t.estimate_mpg, t.ci_low, t.ci_high, t.p_value) == pytest.approx((np.mean(a - b), ci.low, ci.high,
                                                                              test.pvalue), rel=1e-12)
    assert t.n_participants == 5 and t.n_excluded == 0
    pairs = analysis.pairs.set_index("participant")
    assert pairs["difference_mpg"].to_dict() == pytest.approx({p: x - y for p, (x, y) in HAND.items()})


def test_the_contrasts_table_has_the_contract_columns_and_one_row_per_method():
    analysis = analyze_study(study(crossover(HAND)))
    assert tuple(analysis.contrasts.columns[:len(CONTRAST_COLUMNS)]) == CONTRAST_COLUMNS
    assert list(analysis.contrasts["contrast"]) == ["personalised-passive"] * 3 + ["paper-smpc-passive"] * 3
    assert list(analysis.contrasts["method"]) == list(CONTRAST_METHODS) * 2
    assert tuple(analysis.pairs.columns) == PAIR_COLUMNS and tuple(analysis.exclusions.columns) == EXCLUSION_COLUMNS


def test_the_bootstrap_interval_is_scipys_bca_with_the_fixed_seed_and_reproduces():
    assert len(HAND8) == MIN_BOOTSTRAP_PARTICIPANTS == 8
    first = analyze_study(study(crossover(HAND8)), [PP])
    d = np.array([x - y for x, y in HAND8.values()])
    ci = stats.bootstrap((d,), np.mean, n_resamples=BOOTSTRAP_RESAMPLES, method=BOOTSTRAP_METHOD,
                         rng=np.random.default_rng(BOOTSTRAP_SEED)).confidence_interval
    boot = rows_of(first.contrasts, "personalised-passive", "bootstrap-bca")
    assert (boot.estimate_mpg, boot.ci_low, boot.ci_high) == pytest.approx((d.mean(), ci.low, ci.high), rel=1e-9)
    assert boot.n_participants == 8 and boot.note == ""
    again = analyze_study(study(crossover(HAND8)), [PP])
    pd.testing.assert_frame_equal(first.contrasts, again.contrasts)


@pytest.mark.parametrize("n", [2, 5, 7])
def test_fewer_than_8_participants_give_the_bootstrap_estimate_without_an_interval(n):
    hand = dict(list(HAND8.items())[:n])
    boot = rows_of(analyze_study(study(crossover(hand)), [PP]).contrasts, "personalised-passive", "bootstrap-bca")
    assert boot.estimate_mpg == pytest.approx(np.mean([x - y for x, y in hand.values()]))
    assert np.isnan(boot.ci_low) and np.isnan(boot.ci_high) and boot.n_participants == n
    assert boot.note == "fewer than 8 participants for a bootstrap"


def test_pairs_never_join_blocks_with_different_seeds():
    rows = crossover(HAND)
    rows += [run("P06", "personalised", 36.0, position=1, seed=1), run("P06", "passive", 30.0, position=2, seed=2)]
    analysis = analyze_study(study(rows), [PP])
    assert "P06" not in set(analysis.pairs["participant"])
    reasons = analysis.exclusions.set_index("condition")["reason"]
    assert reasons.to_dict() == {"personalised": "different lights (scenario paper-1, seed 1)",
                                 "passive": "different lights (scenario paper-1, seed 2)"}
    assert rows_of(analysis.contrasts, "personalised-passive", "paired-t").n_participants == 5


def test_a_run_whose_partner_has_no_lights_recorded_says_so():
    rows = crossover(HAND) + [run("P06", "personalised", 36.0, position=1, seed=1),
                              run("P06", "passive", 30.0, position=2, seed=np.nan)]
    analysis = analyze_study(study(rows), [PP])
    reasons = analysis.exclusions.set_index("condition")["reason"]
    assert reasons.to_dict() == {"personalised": "its passive run has no lights recorded (scenario, seed): never paired",
                                 "passive": "no lights recorded (scenario, seed): never paired"}
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert mixed.n_participants == 5 and mixed.n_excluded == 2


def test_a_participant_missing_a_block_is_excluded_with_the_reason_and_n_participants_drops():
    rows = crossover(HAND) + [run("P06", "passive", 30.0, position=1)]
    analysis = analyze_study(study(rows), [PP])
    excluded = analysis.exclusions
    assert excluded[["participant", "condition", "reason"]].values.tolist() == [
        ["P06", "personalised", "missing block"], ["P06", "passive", "missing block (no analyzable personalised run)"]]
    assert excluded["run"].isna().tolist() == [True, False]
    contrasts = analysis.contrasts.set_index("method")
    assert contrasts.loc["paired-t", "n_participants"] == contrasts.loc["bootstrap-bca", "n_participants"] == 5
    assert contrasts.loc["paired-t", "n_excluded"] == 1
    assert contrasts.loc["mixed-model", "n_participants"] == 5, "P06 has no pair: not in the model"
    assert contrasts.loc["mixed-model", "n_excluded"] == 1


def test_the_participants_differences_are_the_means_of_their_pairs():
    rows = crossover(HAND)
    rows += [run("P01", "personalised", 34.1, session=2, position=1), run("P01", "passive", 31.6, session=2, position=2)]
    analysis = analyze_study(study(rows), [PP])
    differences = analysis.differences
    assert tuple(differences.columns) == DIFFERENCE_COLUMNS
    assert (differences["condition_a"] == "personalised").all() and (differences["condition_b"] == "passive").all()
    by = differences.set_index("participant")
    assert by["n_pairs"].to_dict() == {"P01": 2, "P02": 1, "P03": 1, "P04": 1, "P05": 1}
    assert by.loc["P01", "difference_mpg"] == pytest.approx(((33.1 - 31.0) + (34.1 - 31.6)) / 2)
    t = rows_of(analysis.contrasts, "personalised-passive", "paired-t")
    assert t.estimate_mpg == pytest.approx(differences["difference_mpg"].mean())


def test_the_analyzable_runs_are_the_complete_experimental_runs_with_an_mpg():
    rows = crossover(HAND) + [run("P06", "passive", 30.0, status="aborted"), run("P06", "personalised", np.nan),
                              run("P07", "passive", 30.0, recovered=True)]
    analyzable = analyze_study(study(rows), [PP]).analyzable
    assert tuple(analyzable.columns) == RUN_COLUMNS
    assert sorted(analyzable["participant"]) == sorted(list(HAND) * 2)
    assert not analyzable["practice"].any() and (analyzable["status"] == "complete").all()


def test_aborted_recovered_running_and_mpg_less_runs_are_excluded_from_every_contrast_they_would_enter():
    rows = crossover(HAND)
    p06 = [run("P06", "passive", 30.0, position=1, status="aborted"),
           run("P06", "personalised", 33.0, position=2), run("P06", "paper-smpc", 32.0, position=3)]
    p07 = [run("P07", "passive", 30.5, position=1), run("P07", "personalised", np.nan, position=2),
           run("P07", "paper-smpc", 31.0, position=3, status="aborted", recovered=True)]
    p08 = [run("P08", "passive", 30.0, position=1), run("P08", "paper-smpc", np.nan, position=2, status="running")]
    analysis = analyze_study(study(rows + p06 + p07 + p08))
    excluded = analysis.exclusions.set_index(["contrast", "participant", "condition"])["reason"]
    assert excluded[("personalised-passive", "P06", "passive")] == "aborted"
    assert excluded[("paper-smpc-passive", "P06", "passive")] == "aborted"
    assert excluded[("personalised-passive", "P07", "personalised")] == "no mpg"
    assert excluded[("paper-smpc-passive", "P07", "paper-smpc")] == "recovered"
    assert excluded[("paper-smpc-passive", "P08", "paper-smpc")] == "running"
    assert not set(analysis.pairs["participant"]) & {"P06", "P07", "P08"}


def test_repeated_sessions_are_paired_within_a_session_and_the_participant_counts_once():
    rows = crossover(HAND)
    rows += [run("P01", "personalised", 34.1, session=2, position=1), run("P01", "passive", 31.6, session=2, position=2)]
    analysis = analyze_study(study(rows), [PP])
    p01 = analysis.pairs[analysis.pairs["participant"] == "P01"]
    assert (p01["session_a"] == p01["session_b"]).all() and sorted(p01["session_a"]) == [1, 2]
    means = dict(HAND, P01=((33.1 + 34.1) / 2, (31.0 + 31.6) / 2))
    a, b = (np.array([v[i] for v in means.values()]) for i in (0, 1))
    t = rows_of(analysis.contrasts, "personalised-passive", "paired-t")
    ci = stats.ttest_rel(a, b).confidence_interval()
    assert (t.estimate_mpg, t.ci_low, t.ci_high) == pytest.approx((np.mean(a - b), ci.low, ci.high))
    assert t.n_participants == 5 and "the difference of 1 participant is a mean of several pairs" in t.note


def planted(n=12, effect=2.0, per_position=0.5, noise=0.5, seed=7) -> list[dict]:
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        participant, intercept = f"P{i + 1:02d}", 30.0 + rng.normal(0.0, 1.5)
        for position, condition in enumerate(ORDERS[i % 6], start=1):
            mpg = intercept + effect * (condition == "personalised") + per_position * position + rng.normal(0, noise)
            rows.append(run(participant, condition, mpg, position=position, group=i % 6))
    return rows


def test_the_mixed_model_recovers_a_planted_effect_and_agrees_with_the_paired_interval():
    analysis = analyze_study(study(planted()), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    t = rows_of(analysis.contrasts, "personalised-passive", "paired-t")
    assert mixed.ci_low <= 2.0 <= mixed.ci_high and mixed.n_participants == 12
    assert t.ci_low <= mixed.estimate_mpg <= t.ci_high and mixed.ci_low <= t.estimate_mpg <= mixed.ci_high
    order = analysis.order.iloc[0]
    assert order.term == "position" and order.method == "mixed-model" and order.n_participants == 12
    assert order.ci_low <= 0.5 <= order.ci_high and order.ci_low > 0


MIXED_FORMULA = "mpg ~ C(condition, Treatment(reference='passive')) + position"
MIXED_NAME = "C(condition, Treatment(reference='passive'))[T.personalised]"


def mixedlm_by_hand(rows, participants=None) -> tuple[float, float, float, float]:
    """statsmodels' fit on the runs of both conditions, with a t(n - 1) interval and p value."""
    data = pd.DataFrame(rows)
    data = data[data["condition"].isin(PP) & (True if participants is None else data["participant"].isin(participants))]
    fit = smf.mixedlm(MIXED_FORMULA, data, groups=data["participant"]).fit(reml=True)
    estimate, se, df = fit.fe_params[MIXED_NAME], fit.bse_fe[MIXED_NAME], data["participant"].nunique() - 1
    half = stats.t.ppf(0.975, df) * se
    return estimate, estimate - half, estimate + half, 2 * stats.t.sf(abs(estimate / se), df)


def test_the_mixed_model_is_statsmodels_mixedlm_with_a_t_interval_of_participants_less_one_df():
    rows = planted(n=6)
    analysis = analyze_study(study(rows), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert (mixed.estimate_mpg, mixed.ci_low, mixed.ci_high, mixed.p_value) == pytest.approx(mixedlm_by_hand(rows),
                                                                                             rel=1e-6)
    assert mixed.formula == MIXED_FORMULA and mixed.n_participants == 6
    assert (mixed.condition_a, mixed.condition_b) == PP
    data = pd.DataFrame(rows)
    normal = smf.mixedlm(MIXED_FORMULA, data[data["condition"].isin(PP)],
                         groups=data[data["condition"].isin(PP)]["participant"]).fit(reml=True)
    low, high = normal.conf_int().loc[MIXED_NAME]
    assert mixed.ci_high - mixed.ci_low > 1.25 * (high - low), "t(5) is about 30% wider than the normal interval"
    assert rows_of(analysis.contrasts, "personalised-passive", "paired-t").formula == ""


def test_the_order_effect_has_a_t_interval_of_participants_less_one_df():
    rows = planted(n=6)
    data = pd.DataFrame(rows)
    fit = smf.mixedlm("mpg ~ C(condition) + position", data, groups=data["participant"]).fit(reml=True)
    estimate, se = fit.fe_params["position"], fit.bse_fe["position"]
    half = stats.t.ppf(0.975, 5) * se
    order = analyze_study(study(rows), [PP]).order.iloc[0]
    assert (order.estimate_mpg, order.ci_low, order.ci_high, order.p_value) == pytest.approx(
        (estimate, estimate - half, estimate + half, 2 * stats.t.sf(abs(estimate / se), 5)), rel=1e-6)


def test_a_run_on_other_lights_never_enters_the_mixed_model():
    rows = planted()
    others = [run("P13", "personalised", 45.0, position=1, seed=1), run("P13", "passive", 20.0, position=2, seed=2),
              run("P13", "paper-smpc", 31.0, position=3, seed=1)]
    analysis = analyze_study(study(rows + others), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert (mixed.estimate_mpg, mixed.ci_low, mixed.ci_high, mixed.p_value) == pytest.approx(mixedlm_by_hand(rows),
                                                                                             rel=1e-6)
    assert mixed.n_participants == 12 and mixed.n_excluded == 2 and "C(lights)" not in mixed.formula
    assert analysis.order.iloc[0]["n_participants"] == 13, "the order model is not paired: P13's runs inform it"


def test_the_mixed_model_adds_the_lights_when_the_runs_span_several():
    rows = planted()
    for row in rows:
        if row["participant"] in ("P01", "P02", "P03"):
            row["seed"] = 2
    analysis = analyze_study(study(rows), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert "C(lights) added: the pairs span 2 lights" in mixed.note and np.isfinite(mixed.estimate_mpg)
    assert mixed.formula == MIXED_FORMULA + " + C(lights)"
    assert set(analysis.pairs["seed"]) == {1, 2}


def test_fewer_than_two_pairs_give_undefined_rows_that_say_why():
    analysis = analyze_study(study(crossover({"P01": (33.0, 31.0)})), [PP])
    rows = rows_of(analysis.contrasts, "personalised-passive").set_index("method")
    assert rows[["estimate_mpg", "ci_low", "ci_high"]].isna().all().all()
    assert rows.loc["paired-t", "note"] == rows.loc["bootstrap-bca", "note"] == "fewer than 2 pairs"
    assert rows.loc["mixed-model", "note"].startswith("fewer than 2 participants")
    empty = analyze_study(study(crossover(HAND)), [("paper-smpc", "passive")])
    assert rows_of(empty.contrasts, "paper-smpc-passive", "paired-t").note == "no pairs"
    assert analysis.order.iloc[0]["note"].startswith("fewer than 2 participants")


def test_a_fixed_order_fits_the_contrast_without_position_and_leaves_the_order_effect_undefined():
    rows = [run(p, c, m, position=k) for p, (a, b) in HAND.items() for k, c, m in ((1, "passive", b),
                                                                                    (2, "personalised", a))]
    analysis = analyze_study(study(rows), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert "fitted without position" in mixed.note
    assert mixed.formula == "mpg ~ C(condition, Treatment(reference='passive'))"
    assert mixed.estimate_mpg == pytest.approx(np.mean([a - b for a, b in HAND.values()]))
    order = analysis.order.iloc[0]
    assert np.isnan(order.estimate_mpg) and "cannot be told from condition" in order.note


def full_rank(data: pd.DataFrame, formula: str) -> bool:
    """Whether the fixed effects of ``formula`` have a design matrix of full column rank (by patsy, by hand)."""
    exog = np.asarray(patsy.dmatrix(formula.split("~", 1)[1], data))
    return bool(np.linalg.matrix_rank(exog) == exog.shape[1])


def test_a_collinear_design_is_flagged_rank_deficient_and_a_full_rank_one_is_not():
    rows = pd.DataFrame([run(p, c, m, position=k) for p, (a, b) in HAND.items()
                         for k, c, m in ((1, "passive", b), (2, "personalised", a))])
    formula = "mpg ~ C(condition, Treatment(reference='passive'))"
    coefficient = "C(condition, Treatment(reference='passive'))[T.personalised]"
    collinear = fit_mixed(rows, formula + " + position", coefficient)
    assert collinear.rank_deficient and not collinear.has_value and not full_rank(rows, formula + " + position")
    assert collinear.note == "the fixed effects are collinear (rank-deficient design)"
    fitted = fit_mixed(rows, formula, coefficient)
    assert not fitted.rank_deficient and fitted.has_value and full_rank(rows, formula)


def test_importing_the_analyze_command_does_not_load_statsmodels():
    code = "import sys, study.cli.analyze; print(any(m.startswith('statsmodels') for m in sys.modules))"
    loaded = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert loaded.stdout.strip() == "False"


def test_model_warnings_are_one_line_each_and_name_the_contrast():
    rows = [run(p, c, 30.0 + (c == "personalised"), position=k)  # no noise at all: a degenerate fit
            for i, p in enumerate(HAND) for k, c in enumerate(ORDERS[i % 2][:2], start=1) if c in PP]
    rows += [run(p, "personalised" if k == 1 else "passive", 31.0 - (k == 2), position=k + 2, session=2)
             for p in HAND for k in (1, 2)]
    analysis = analyze_study(study(rows), [PP])
    mixed = rows_of(analysis.contrasts, "personalised-passive", "mixed-model")
    assert np.isfinite(mixed.estimate_mpg) or mixed.note, "undefined, and says why"
    assert analysis.model_notes and all("\n" not in note and note.startswith("mixed model ") for note in analysis.model_notes)


def test_the_conditions_mean_interval_is_scipys_t_interval():
    analysis = analyze_study(study(crossover(HAND)), [PP])
    passive = np.array([b for _, b in HAND.values()])
    row = analysis.conditions.set_index("condition").loc["passive"]
    low, high = stats.t.interval(0.95, len(passive) - 1, loc=passive.mean(), scale=stats.sem(passive))
    assert (row.mean_mpg, row.ci_low, row.ci_high, row.sd_mpg) == pytest.approx(
        (passive.mean(), low, high, passive.std(ddof=1)))
    assert row.n_runs == row.n_participants == 5
    assert list(analysis.conditions["condition"]) == ["passive", "personalised"], "practice runs are not a condition"


def test_a_participant_with_two_sessions_counts_once_in_the_condition_means():
    rows = crossover(HAND)
    rows += [run("P01", "personalised", 36.1, session=2, position=1), run("P01", "passive", 34.0, session=2, position=2)]
    row = analyze_study(study(rows), [PP]).conditions.set_index("condition").loc["passive"]
    means = np.array([(31.0 + 34.0) / 2] + [b for p, (_, b) in HAND.items() if p != "P01"])
    low, high = stats.t.interval(0.95, len(means) - 1, loc=means.mean(), scale=stats.sem(means))
    assert (row.mean_mpg, row.ci_low, row.ci_high, row.sd_mpg) == pytest.approx(
        (means.mean(), low, high, means.std(ddof=1)))
    assert row.n_runs == 6 and row.n_participants == 5


def test_a_participant_with_two_sessions_counts_once_in_the_position_means():
    rows = crossover(HAND)
    rows += [run("P01", "personalised", 36.1, session=2, position=1), run("P01", "passive", 34.0, session=2, position=2)]
    first = analyze_study(study(rows), [PP]).positions.set_index("position").loc[1]
    by_participant = pd.DataFrame([r for r in rows if r["position"] == 1]).groupby("participant")["mpg"].mean()
    low, high = stats.t.interval(0.95, 4, loc=by_participant.mean(), scale=stats.sem(by_participant))
    assert (first.mean_mpg, first.ci_low, first.ci_high) == pytest.approx((by_participant.mean(), low, high))
    assert first.n_runs == 6 and first.n_participants == 5


def test_positions_average_mpg_and_the_estimators_change_per_block_position():
    rows = [dict(r, q_max_row_change=0.2 / max(r["position"], 1) if r["participant"] != "P01" else np.nan)
            for r in crossover(HAND)]
    positions = analyze_study(study(rows), [PP]).positions.set_index("position")
    assert list(positions.index) == [1, 2] and positions["n_runs"].tolist() == [5, 5]
    assert positions["mean_q_max_row_change"].tolist() == pytest.approx([0.2, 0.1])
    first = [r["mpg"] for r in rows if r["position"] == 1]
    assert positions.loc[1, "mean_mpg"] == pytest.approx(np.mean(first))


def test_the_group_test_is_a_one_way_anova_of_participants_means_and_flags_unbalanced_groups():
    balanced = analyze_study(study(planted(n=12)), [PP])
    means = pd.DataFrame(planted(n=12)).groupby("participant").agg(group=("group", "first"), mpg=("mpg", "mean"))
    f = stats.f_oneway(*(g["mpg"] for _, g in means.groupby("group")))
    test = balanced.group_test
    assert (test["statistic"], test["p_value"]) == pytest.approx((f.statistic, f.pvalue))
    assert test["method"] == "one-way ANOVA" and test["n_groups"] == 6 and test["balanced"]
    assert balanced.groups["n_participants"].tolist() == [2] * 6
    assert not analyze_study(study(planted(n=12)), [PP], expected_groups=8).group_test["balanced"]
    unbalanced = analyze_study(study(planted(n=13)), [PP]).group_test
    assert not unbalanced["balanced"] and unbalanced["n_groups"] == 6
    lone = analyze_study(study(planted(n=3)), [PP]).group_test
    assert np.isnan(lone["statistic"]) and lone["note"] == "fewer than 2 groups with 2 or more participants"


def test_the_protocols_groups_decide_balance_and_a_fixed_order_in_one_group_is_unbalanced():
    assert analyze_study(study(planted(n=12), protocol_groups=6), [PP]).group_test["balanced"]
    fewer = analyze_study(study(planted(n=12), protocol_groups=8), [PP]).group_test
    assert not fewer["balanced"] and fewer["expected_groups"] == 8 and fewer["n_groups"] == 6
    assert analyze_study(study(planted(n=12), protocol_groups=8), [PP], expected_groups=6).group_test["balanced"]
    fixed = [dict(r, group=1) for r in planted(n=6)]
    assert not analyze_study(study(fixed, protocol_groups=6), [PP]).group_test["balanced"]
    assert analyze_study(study(fixed, protocol_groups=1), [PP]).group_test["balanced"]


def test_complete_experimental_runs_with_few_steps_are_listed():
    rows = crossover(HAND)
    rows[1]["steps"] = MIN_RUN_STEPS - 1
    rows[0]["steps"] = 10  # the practice block is not flagged
    rows.append(run("P06", "passive", 30.0, steps=5, status="aborted"))
    few = analyze_study(study(rows), [PP]).few_steps
    assert few.to_dict("records") == [{"participant": "P01", "session": 1, "run": 2, "condition": "personalised",
                                       "steps": MIN_RUN_STEPS - 1}]


@pytest.mark.parametrize("text, expected", [
    ("personalised-passive", ("personalised", "passive")),
    ("paper-smpc-passive", ("paper-smpc", "passive")),
    ("passive-paper-smpc", ("passive", "paper-smpc")),
    ("none-paper-smpc", ("none", "paper-smpc")),
])
def test_a_contrast_splits_at_the_dash_between_two_known_conditions(text, expected):
    assert parse_contrast(text, ("none", "passive", "personalised", "paper-smpc")) == expected


@pytest.mark.parametrize("text", ["personalised", "personalised-", "-passive", "paper-passive", "smpc-passive",
                                  "personalised-passive-none", "passive-passive", "x" * 200])
def test_a_contrast_that_is_not_two_different_known_conditions_is_one_line_of_bad_input(text):
    with pytest.raises(InputError) as error:
        parse_contrast(text, {"passive", "personalised", "paper-smpc", "none"})
    message = str(error.value)
    assert message.startswith("--contrast '") and "\n" not in message and len(message) < 200
    if text != "passive-passive":
        assert message.endswith("two of the study's conditions (none, passive, personalised, paper-smpc)")


LIGHTS = st.sampled_from([("paper-1", 1), ("paper-1", 2), ("paper-2", 1)])
RUNS = st.lists(st.tuples(st.sampled_from(["P1", "P2", "P3"]), st.sampled_from([1, 2]),
                          st.sampled_from(["passive", "personalised", "paper-smpc"]), LIGHTS,
                          st.sampled_from(["complete", "complete", "aborted", "running"]), st.booleans(),
                          st.sampled_from([31.0, 33.5, np.nan])), max_size=14)


@settings(max_examples=60, deadline=None)
@given(RUNS)
def test_every_pair_joins_two_analyzable_runs_of_one_participant_on_the_same_lights(drawn):
    rows = [run(p, c, mpg, session=s, number=i + 1, scenario=lights[0], seed=lights[1], status=status,
                recovered=recovered) for i, (p, s, c, lights, status, recovered, mpg) in enumerate(drawn)]
    runs = pd.DataFrame(rows).reindex(columns=list(RUN_COLUMNS))
    pairs, exclusions = pair_runs(runs, *PP)
    by_key = {(r["participant"], r["session"], r["run"]): r for r in rows}
    used = []
    for pair in pairs.itertuples():
        ra, rb = by_key[(pair.participant, pair.session_a, pair.run_a)], by_key[(pair.participant, pair.session_b,
                                                                                pair.run_b)]
        assert (ra["condition"], rb["condition"]) == PP
        assert (ra["scenario"], ra["seed"]) == (rb["scenario"], rb["seed"]) == (pair.scenario, pair.seed)
        for r in (ra, rb):
            assert r["status"] == "complete" and not r["recovered"] and np.isfinite(r["mpg"])
        used += [(pair.participant, pair.session_a, pair.run_a), (pair.participant, pair.session_b, pair.run_b)]
    assert len(used) == len(set(used)), "a run is in one pair at most"
    left = {(e.participant, e.session, e.run) for e in exclusions.itertuples() if not pd.isna(e.run)}
    of_contrast = {k for k, r in by_key.items() if r["condition"] in PP}
    assert left | set(used) == of_contrast and not left & set(used), "every run is paired or excluded, not both"
