"""report.md and the figures of ``driverloop analyze`` follow the numbers of the analysis
(docs/design.md §12.3): fixtures are StudyAnalysis tables built by hand."""

import re
from dataclasses import replace
from functools import cache
from pathlib import Path

import matplotlib.image
import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings, strategies as st
from scipy import stats

from study.analysis import figures as figures_module
from study.analysis.checks import all_checks, flags, weaknesses
from study.analysis.figures import draw_figures, q_hat_choice
from study.analysis.report import build_report
from study.analysis.results import MIN_RUN_STEPS, StudyAnalysis
from study.analysis.runs import RUN_COLUMNS, RunModels, StudyRuns
from study.recording.protocol import williams_order
from study.statistics import bootstrap_paired_difference, paired_difference

BLOCKS = (("passive", "passive"), ("personalised", "personalised"), ("paper-profile", "paper-smpc"))
EFFECT_MPG = {"passive": 0.0, "personalised": 1.0, "paper-smpc": 0.4}
BINS = (-1.0, -0.5, 0.0, 0.5, 1.0)
POPULATION_BINS = (-1.2, -0.6, 0.0, 0.6, 1.2)
CONTRASTS = (("personalised", "passive"), ("paper-smpc", "passive"))
META = {"root": "/lab/recordings", "software_version": "0.test", "command": "driverloop analyze /lab/recordings "
        "--out /lab/analysis", "contrasts": CONTRASTS}


def stochastic(rng, k: int = 5) -> np.ndarray:
    return rng.dirichlet(np.ones(k) * 2.0, size=k)


def make_runs(n_participants: int = 12, seed: int = 3, order_mpg: float = 0.0) -> tuple[pd.DataFrame, dict]:
    """A practice and three counterbalanced blocks per participant, with their Q-hats."""
    rng = np.random.default_rng(seed)
    rows, models = [], {}
    for number in range(1, n_participants + 1):
        participant, group = f"P{number:02d}", number % 6
        base = 38.0 + rng.normal(0.0, 1.5)
        blocks = [("practice", "passive", 0)] + [(*BLOCKS[i], p + 1) for p, i in enumerate(williams_order(3, group))]
        q = stochastic(rng)
        for run, (block, condition, position) in enumerate(blocks, start=1):
            practice = position == 0
            mpg = base + EFFECT_MPG[condition] + order_mpg * position + rng.normal(0.0, 0.3)
            after = 0.7 * q + 0.3 * stochastic(rng)
            change = np.nan if practice else float(np.max(0.5 * np.abs(after - q).sum(axis=1)))
            rows.append({"participant": participant, "session": 1, "run": run, "block": block, "condition": condition,
                         "group": group, "position": position, "practice": practice, "scenario": "paper-1",
                         "seed": 100 if practice else 1, "status": "complete", "recovered": False,
                         "duration_s": 120.0 if practice else 300.0, "steps": 240 if practice else 600,
                         "distance_m": 3000.0 + rng.normal(0, 50), "mpg": mpg, "fuel_ml": 250.0,
                         "rms_error_mps2": 0.3, "saturated_share": 0.02, "red_violations": 0, "collisions": 0,
                         "late_solves": 0, "dropped_frames": 0, "frame_ms_p99": 17.0, "q_max_row_change": change,
                         "advice": "followable", "input": "keyboard"})
            models[(participant, 1, run)] = RunModels(q, after, POPULATION_BINS if practice else BINS, BINS)
            q = after
    return pd.DataFrame(rows, columns=list(RUN_COLUMNS)), models


def t_interval(values) -> tuple[float, float, float]:
    values = np.asarray(values, dtype=float)
    if len(values) < 2:
        return float(values.mean()) if len(values) else np.nan, np.nan, np.nan
    ci = stats.ttest_1samp(values, 0.0).confidence_interval()
    return float(values.mean()), float(ci.low), float(ci.high)


MIXED_FORMULA = "mpg ~ C(condition, Treatment(reference='{b}')) + position"


def analysis_of(runs: pd.DataFrame, models: dict, warnings=(), order=(0.05, -0.2, 0.3), expected_groups=6,
                order_note="") -> StudyAnalysis:
    """The tables of StudyAnalysis, computed here the simplest way (not by analyze_study)."""
    good = runs[(runs["status"] == "complete") & ~runs["recovered"] & ~runs["practice"] & runs["mpg"].notna()]
    conditions = pd.DataFrame([{"condition": c, "n_runs": len(r), "n_participants": r["participant"].nunique(),
                                **dict(zip(("mean_mpg", "ci_low", "ci_high"), t_interval(r["mpg"]))),
                                "sd_mpg": r["mpg"].std(), "mean_rms_error_mps2": 0.3, "mean_saturated_share": 0.02}
                               for c, r in good.groupby("condition")])
    contrasts, differences, pairs, exclusions = [], [], [], []
    for a, b in CONTRASTS:
        name = f"{a}-{b}"
        wide = good.pivot_table(index="participant", columns="condition", values="mpg")
        both = wide[[a, b]].dropna() if {a, b} <= set(wide.columns) else pd.DataFrame(columns=[a, b])
        for participant in sorted(set(runs["participant"]) - set(both.index)):
            exclusions.append({"contrast": name, "participant": participant, "session": 1, "run": np.nan,
                               "condition": a, "reason": "missing block"})
        for participant, row in both.iterrows():
            pairs.append({"contrast": name, "participant": participant, "scenario": "paper-1", "seed": 1,
                          "mpg_a": row[a], "mpg_b": row[b], "difference_mpg": row[a] - row[b]})
            differences.append({"contrast": name, "condition_a": a, "condition_b": b, "participant": participant,
                                "n_pairs": 1, "difference_mpg": row[a] - row[b]})
        t = paired_difference(both[a], both[b])
        boot = bootstrap_paired_difference(both[a], both[b])
        for method, e in (("paired-t", t), ("bootstrap-bca", boot),
                          ("mixed-model", replace(t, value=t.value + 0.01))):
            contrasts.append({"contrast": name, "estimate_mpg": e.value, "ci_low": e.low, "ci_high": e.high,
                              "method": method, "n_participants": e.n, "p_value": 0.01,
                              "n_excluded": len(runs["participant"].unique()) - len(both), "note": e.undefined,
                              "condition_a": a, "condition_b": b,
                              "formula": MIXED_FORMULA.format(b=b) if method == "mixed-model" else ""})
    experimental = good[good["position"] > 0]
    positions = pd.DataFrame([{"position": p, "n_runs": len(r),
                               **dict(zip(("mean_mpg", "ci_low", "ci_high"), t_interval(r["mpg"]))),
                               "mean_q_max_row_change": r["q_max_row_change"].mean()}
                              for p, r in experimental.groupby("position")])
    per_participant = experimental.groupby(["group", "participant"])["mpg"].mean().reset_index()
    groups = per_participant.groupby("group").agg(n_participants=("participant", "size"),
                                                  mean_mpg=("mpg", "mean")).reset_index()
    estimate, low, high = order
    few = good[good["steps"] < MIN_RUN_STEPS][["participant", "session", "run", "condition", "steps"]]
    return StudyAnalysis(
        study=StudyRuns(Path("/lab/recordings"), runs, models, tuple(warnings)), analyzable=good,
        conditions=conditions, contrasts=pd.DataFrame(contrasts),
        differences=pd.DataFrame(differences, columns=["contrast", "condition_a", "condition_b", "participant",
                                                       "n_pairs", "difference_mpg"]),
        pairs=pd.DataFrame(pairs, columns=["contrast", "participant", "scenario", "seed", "mpg_a", "mpg_b",
                                           "difference_mpg"]),
        exclusions=pd.DataFrame(exclusions, columns=["contrast", "participant", "session", "run", "condition",
                                                     "reason"]),
        order=pd.DataFrame([{"term": "position", "estimate_mpg": estimate, "ci_low": low, "ci_high": high,
                             "p_value": 0.5, "method": "mixed-model", "n_participants": runs["participant"].nunique(),
                             "note": order_note}]),
        positions=positions, groups=groups,
        group_test={"method": "one-way ANOVA", "statistic": 0.4, "p_value": 0.83, "n_groups": len(groups),
                    "balanced": groups["n_participants"].nunique() == 1 and expected_groups in (None, len(groups)),
                    "expected_groups": expected_groups},
        few_steps=few, model_notes=())


def with_contrast(analysis: StudyAnalysis, name: str, method: str, **values) -> StudyAnalysis:
    table = analysis.contrasts.copy()
    where = (table["contrast"] == name) & (table["method"] == method)
    for column, value in values.items():
        table.loc[where, column] = value
    return replace(analysis, contrasts=table)


def section(report: str, title: str) -> str:
    return report.split(f"## {title}\n")[1].split("\n## ")[0]


def tables_part(report: str) -> str:
    return report.split("## Conditions\n")[1]


@cache
def clean_analysis() -> StudyAnalysis:
    return analysis_of(*make_runs())


@pytest.fixture
def clean() -> StudyAnalysis:
    return clean_analysis()


def test_the_verdict_follows_the_interval_above_or_including_zero(clean):
    above = with_contrast(clean, "personalised-passive", "paired-t", estimate_mpg=1.23, ci_low=0.10, ci_high=2.36)
    around = with_contrast(clean, "personalised-passive", "paired-t", estimate_mpg=0.40, ci_low=-0.20, ci_high=1.00)
    said_above = section(build_report(above, [], META), "Conclusions")
    said_around = section(build_report(around, [], META), "Conclusions")
    assert ("Personalised advice changed fuel economy by +1.23 mpg against passive advice (paired t 95% interval "
            "[+0.10, +2.36], 12 participants): the interval lies above 0") in said_above
    assert ("changed fuel economy by +0.40 mpg against passive advice (paired t 95% interval [-0.20, +1.00], "
            "12 participants): the interval includes 0") in said_around


@settings(max_examples=40, deadline=None)
@given(low=st.floats(-5, 5, allow_nan=False), width=st.floats(0.01, 5, allow_nan=False))
def test_the_verdict_word_is_that_of_the_interval_whatever_it_is(low, width):
    high = low + width
    analysis = with_contrast(clean_analysis(), "paper-smpc-passive", "paired-t", estimate_mpg=low + width / 2, ci_low=low,
                             ci_high=high)
    line = next(s for s in section(build_report(analysis, [], META), "Conclusions").splitlines()
                if "SMPC advice on the paper's profile changed" in s)
    word = "lies above 0" if low > 0 else "lies below 0" if high < 0 else "includes 0"
    assert f"the interval {word}" in line


def test_the_mixed_model_estimate_is_said_inside_or_outside_the_paired_interval(clean):
    t = clean.contrasts.query("contrast == 'personalised-passive' and method == 'paired-t'").iloc[0]
    inside = with_contrast(clean, "personalised-passive", "mixed-model", estimate_mpg=(t.ci_low + t.ci_high) / 2)
    outside = with_contrast(clean, "personalised-passive", "mixed-model", estimate_mpg=t.ci_high + 0.5)
    assert "inside the paired t interval" in section(build_report(inside, [], META), "Conclusions")
    assert "outside the paired t interval" in section(build_report(outside, [], META), "Conclusions")


def test_for_whom_counts_the_participants_who_gained_and_lost(clean):
    pairs = clean.pairs[clean.pairs["contrast"] == "paper-smpc-passive"]
    gained, lost = int((pairs["difference_mpg"] > 0).sum()), int((pairs["difference_mpg"] < 0).sum())
    report = build_report(clean, [], META)
    assert (f"of the {len(pairs)} participants paired, {gained} drove more mpg under paper-smpc than under passive, "
            f"{lost} less and {len(pairs) - gained - lost} the same") in section(report, "Conclusions")


def test_a_paired_estimate_quotes_the_independent_t_test(clean):
    pairs = clean.pairs[clean.pairs["contrast"] == "personalised-passive"]
    ci = stats.ttest_rel(pairs["mpg_a"], pairs["mpg_b"]).confidence_interval()
    mean = (pairs["mpg_a"] - pairs["mpg_b"]).mean()
    assert (f"by {mean:+.2f} mpg against passive advice (paired t 95% interval [{ci.low:+.2f}, {ci.high:+.2f}], "
            f"{len(pairs)} participants)") in build_report(clean, [], META)


def test_every_number_of_the_conclusions_appears_in_the_tables(clean):
    report = build_report(clean, [], META)
    numbers = re.findall(r"[+-]?\d+\.\d+", section(report, "Conclusions"))
    counts = re.findall(r"(\d+) (?:participants|less|the same|drove)", section(report, "Conclusions"))
    assert numbers and counts
    cells = set(re.findall(r"[+-]?\d+(?:\.\d+)?", tables_part(report)))
    assert [n for n in numbers + counts if n not in cells] == []


def test_a_clean_study_has_no_weakness_and_says_what_it_checked(clean):
    report = build_report(clean, [], META)
    assert weaknesses(clean) == []
    weak = section(report, "What weakens the result")
    assert "No check found a weakness." in weak
    assert "The 6 counterbalancing groups of the protocol hold 2 participants each." in weak
    assert "No run was aborted, recovered or left running: all 48 runs are complete." in weak
    assert f"No complete experimental run has fewer than {MIN_RUN_STEPS} recorded steps." in weak
    assert "Position can be told from condition: over the 12 participants with analyzable runs, passive at " \
        "positions 1, 2, 3" in weak
    assert "The block-position effect, +0.05 mpg per block (mixed model 95% interval [-0.20, +0.30]), includes 0" \
        in weak


def test_an_order_effect_excluding_zero_is_flagged_with_its_direction():
    runs, models = make_runs(order_mpg=0.5)
    learning = analysis_of(runs, models, order=(0.51, 0.32, 0.70))
    tiring = analysis_of(runs, models, order=(-0.40, -0.60, -0.20))
    assert any("rose by +0.51 mpg per block position (mixed model 95% interval [+0.32, +0.70], 12 participants): "
               "the interval excludes 0" in s and "learning across blocks" in s for s in weaknesses(learning))
    assert any("fell by -0.40 mpg per block position" in s and "fatigue" in s for s in weaknesses(tiring))
    assert not any("block position" in s for s in weaknesses(analysis_of(runs, models, order=(0.1, -0.1, 0.3))))


def test_unbalanced_groups_are_flagged_with_their_sizes():
    runs, models = make_runs(n_participants=9)
    flagged = " ".join(weaknesses(analysis_of(runs, models)))
    sizes = runs.drop_duplicates("participant")["group"].value_counts()
    assert "The counterbalancing groups are unbalanced" in flagged
    for group, n in sizes.items():
        assert f"group {group} holds {n} participant" in flagged


def test_aborted_and_recovered_runs_are_listed():
    runs, models = make_runs()
    runs.loc[(runs["participant"] == "P03") & (runs["run"] == 3), ["status", "recovered"]] = ["aborted", True]
    runs.loc[(runs["participant"] == "P07") & (runs["run"] == 4), "status"] = "aborted"
    runs.loc[(runs["participant"] == "P09") & (runs["run"] == 2), "status"] = "running"
    flagged = weaknesses(analysis_of(runs, models))
    condition = runs.set_index(["participant", "run"])["condition"]
    assert any("2 runs were aborted, 1 of them recovered after a crash" in s
               and f"P03 ses-1 run-3 ({condition['P03', 3]}, recovered after a crash)" in s
               and f"P07 ses-1 run-4 ({condition['P07', 4]})" in s for s in flagged)
    assert any("1 run was not closed" in s and "P09 ses-1 run-2 (running" in s for s in flagged)
    assert any("leaves" in s and "P03 (missing block)" in s for s in flagged)


def test_collisions_red_light_violations_and_late_solves_are_flagged_naming_their_runs(clean):
    assert "No run read has a red-light violation, a collision or a late solve (48 runs)." in \
        section(build_report(clean, [], META), "What weakens the result")
    runs, models = make_runs()
    runs.loc[(runs["participant"] == "P01") & (runs["run"] == 2), "collisions"] = 1
    runs.loc[(runs["participant"] == "P08") & (runs["run"] == 1), ["collisions", "late_solves"]] = [2, 3]
    analysis = analysis_of(runs, models)
    condition = runs.set_index(["participant", "run"])["condition"]
    [said] = [s for s in weaknesses(analysis) if "collision" in s]
    assert said.startswith("The recordings hold 3 collisions in 2 runs: ")
    assert f"P01 ses-1 run-2 ({condition['P01', 2]}, 1)" in said and "P08 ses-1 run-1 (passive, 2)" in said
    assert "3 late solves in 1 run: P08 ses-1 run-1 (passive, 3)" in said and "red-light" not in said
    assert {k: flags(all_checks(analysis))[k] for k in ("collisions", "late_solves", "red_violations")} == \
        {"collisions": 3, "late_solves": 3, "red_violations": 0}


def test_few_steps_model_notes_and_reading_warnings_are_flagged():
    runs, models = make_runs()
    runs.loc[(runs["participant"] == "P02") & (runs["run"] == 2), "steps"] = 42
    analysis = replace(analysis_of(runs, models, warnings=("participants.tsv is missing (older recordings)",)),
                       model_notes=("personalised-passive: the random-effect variance is on the boundary",))
    flagged = weaknesses(analysis)
    assert any(f"fewer than {MIN_RUN_STEPS} recorded steps" in s and "P02 ses-1 run-2" in s and "42 steps" in s
               for s in flagged)
    assert "The mixed model warned: personalised-passive: the random-effect variance is on the boundary." in flagged
    assert "Reading the recordings: participants.tsv is missing (older recordings)." in flagged


def test_nan_is_never_printed_and_undefined_estimates_say_why(clean):
    runs = clean.study.runs.copy()
    runs.loc[runs.index[:5], "mpg"] = np.nan
    analysis = with_contrast(replace(analysis_of(runs, clean.study.models)), "paper-smpc-passive", "paired-t",
                             estimate_mpg=np.nan, ci_low=np.nan, ci_high=np.nan, note="no paired participants")
    analysis = replace(analysis, order=analysis.order.assign(estimate_mpg=np.nan, ci_low=np.nan, ci_high=np.nan))
    report = build_report(analysis, [], META)
    assert not re.search(r"\bnan\b", report, re.I)
    assert "the paired t estimate is undefined (no paired participants)" in report
    assert "n/a" in report


def test_a_contrast_names_its_conditions_from_its_rows_not_by_splitting_its_name(clean):
    renamed = {"personalised": "a-b", "passive": "c"}
    table = clean.contrasts.copy()
    mine = table["contrast"] == "personalised-passive"
    table.loc[mine, "contrast"] = "a-b-c"
    table.loc[mine, ["condition_a", "condition_b"]] = [renamed["personalised"], renamed["passive"]]
    differences = clean.differences.replace({"contrast": {"personalised-passive": "a-b-c"}})
    said = section(build_report(replace(clean, contrasts=table, differences=differences), [], META), "Conclusions")
    assert "Condition a-b changed fuel economy by" in said and "against condition c (paired t" in said
    assert "drove more mpg under a-b than under c" in said


def test_the_figures_are_drawn_and_linked_relative_to_the_report(tmp_path, clean):
    paths = draw_figures(clean, tmp_path / "figures")
    names = {p.relative_to(tmp_path / "figures").as_posix() for p in paths}
    assert {"mpg_by_participant.png", "condition_means.png", "mpg_by_position.png", "q_hat/P01.png"} <= names
    assert len(names) == 3 + 12
    for path in paths:
        image = matplotlib.image.imread(path)
        assert image.ndim == 3 and image.shape[0] > 200 and image.shape[1] > 300
    report = build_report(clean, paths, META | {"out": tmp_path})
    assert "![mpg by participant](figures/mpg_by_participant.png)" in report
    assert "[P12](figures/q_hat/P12.png)" in report
    assert "for 12 of the 12 participants with a Q-hat: [P01](figures/q_hat/P01.png)," in report


def test_q_hat_is_shown_before_the_first_experimental_block_and_after_the_last_complete_run(clean):
    runs = clean.study.runs.copy()
    runs.loc[(runs["participant"] == "P01") & (runs["run"] == 4), "status"] = "aborted"
    choice = q_hat_choice(replace(clean, study=replace(clean.study, runs=runs)), "P01")
    assert choice.before_run == (1, 2) and choice.after_run == (1, 3)
    np.testing.assert_array_equal(choice.before, clean.study.models["P01", 1, 2].before)
    np.testing.assert_array_equal(choice.after, clean.study.models["P01", 1, 3].after)


def test_the_q_hat_figures_are_bounded_and_the_report_says_so(tmp_path, clean, monkeypatch):
    monkeypatch.setattr(figures_module, "MAX_PARTICIPANT_FIGURES", 2)
    paths = draw_figures(clean, tmp_path)
    assert sorted(p.name for p in paths if p.parent.name == "q_hat") == ["P01.png", "P02.png"]
    assert "for 2 of the 12 participants with a Q-hat (at most 2 are drawn)" in build_report(
        clean, paths, META | {"out": tmp_path})


@pytest.mark.parametrize("case", ["nan mpg", "one participant", "one condition", "no models", "no runs"])
def test_the_figures_survive_thin_studies(tmp_path, case):
    runs, models = make_runs(n_participants=1 if case == "one participant" else 2)
    if case == "nan mpg":
        runs["mpg"] = np.where(runs["run"] % 2 == 0, np.nan, runs["mpg"])
    if case == "one condition":
        runs = runs[runs["condition"] == "passive"].reset_index(drop=True)
    if case == "no models":
        models = {}
    if case == "no runs":
        runs, models = runs.iloc[0:0], {}
    analysis = analysis_of(runs, models) if case != "no runs" else replace(
        analysis_of(*make_runs(n_participants=2)), study=StudyRuns(Path("."), runs, {}, ()),
        conditions=pd.DataFrame(), positions=pd.DataFrame(), pairs=pd.DataFrame())
    paths = draw_figures(analysis, tmp_path / "figures")
    assert len(paths) >= 3 and all(matplotlib.image.imread(p).size > 0 for p in paths)
    if case == "no models":
        assert not (tmp_path / "figures" / "q_hat").exists()
    report = build_report(analysis, paths, META | {"out": tmp_path})
    assert not re.search(r"\bnan\b", report, re.I)


def test_figure_links_are_relative_to_the_report_when_out_is_a_relative_folder(tmp_path, monkeypatch, clean):
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(figures_module, "MAX_PARTICIPANT_FIGURES", 1)
    paths = draw_figures(clean, Path("results") / "figures")
    report = build_report(clean, paths, META | {"out": "results"})
    assert "![condition means](figures/condition_means.png)" in report and "[P01](figures/q_hat/P01.png)" in report


def test_the_report_of_recordings_read_and_analyzed_quotes_its_tables(tmp_path):
    from study.analysis.results import analyze_study
    from study.analysis.runs import read_study
    from tests.test_analyze_cli import write_study

    analysis = analyze_study(read_study(write_study(tmp_path / "lab")))
    report = build_report(analysis, [], META)
    assert not re.search(r"\bnan\b", report, re.I)
    cells = set(re.findall(r"[+-]?\d+(?:\.\d+)?", tables_part(report)))
    assert [n for n in re.findall(r"[+-]?\d+\.\d+", section(report, "Conclusions")) if n not in cells] == []
    unbalanced, safety, *reading = weaknesses(analysis)  # 4 participants in 3 of the default protocol's 4 groups
    assert unbalanced.startswith("The counterbalancing groups are unbalanced: group 0 holds 1 participant, ")
    assert "; 1 of the protocol's 4 groups holds nobody" in unbalanced
    late = analysis.study.runs["late_solves"]
    assert safety.startswith(f"The recordings hold {late.sum()} late solves in {(late > 0).sum()} runs: ")
    assert reading and all(w.startswith("Reading the recordings:") for w in reading)


# -- review findings: the report says what the tables say ---------------------------------
def test_the_mixed_model_sentence_quotes_the_formula_as_fitted(clean):
    fitted = "mpg ~ C(condition, Treatment(reference='passive')) + C(lights)"
    analysis = with_contrast(clean, "personalised-passive", "mixed-model", formula=fitted,
                             note="C(lights) added: the runs span 2 lights; fitted without position, which cannot be "
                                  "told from condition here (the estimate includes any order effect)")
    said = section(build_report(analysis, [], META), "Conclusions")
    assert f"The mixed model `{fitted}` with a random intercept per participant estimates" in said
    assert "+ position" not in fitted and "mpg ~ condition + position" not in said
    assert f"The mixed model `{MIXED_FORMULA.format(b='passive')}` with a random intercept" in said  # paper-smpc's


def test_a_mixed_model_fitted_without_position_is_flagged_naming_its_formula(clean):
    fitted = "mpg ~ C(condition, Treatment(reference='passive'))"
    analysis = with_contrast(clean, "paper-smpc-passive", "mixed-model", formula=fitted)
    flagged = weaknesses(analysis)
    assert (f"The mixed model of paper-smpc-passive was fitted without position (`{fitted}`), which cannot be told "
            "from condition in its runs: its estimate includes any order effect.") in flagged
    assert flags(all_checks(analysis))["fitted_without_position"] == ["paper-smpc-passive"]
    assert weaknesses(clean) == [] and flags(all_checks(clean))["fitted_without_position"] == []


def fixed_order_runs(n_participants: int = 3) -> tuple[pd.DataFrame, dict]:
    """Every participant drives the blocks in the same order (group 1 of a 6-group protocol)."""
    runs, models = make_runs(n_participants)
    runs["group"] = 1
    for participant, mine in runs[~runs["practice"]].groupby("participant"):
        order = {"passive": 1, "personalised": 2, "paper-smpc": 3}
        runs.loc[mine.index, "position"] = mine["condition"].map(order)
    return runs, models


def test_a_fixed_order_is_flagged_and_not_listed_as_checked_without_a_finding():
    runs, models = fixed_order_runs()
    analysis = analysis_of(runs, models, order=(np.nan, np.nan, np.nan),
                           order_note="position cannot be told from condition (a fixed order?)")
    report = build_report(analysis, [], META)
    flagged = section(report, "What weakens the result").split("Checked without a finding:")
    said = ("Position cannot be told from condition: over the 3 participants with analyzable runs, passive at "
            "position 1; personalised at position 2; paper-smpc at position 3 (a fixed order), so no order effect "
            "can be estimated and any there is lies inside every contrast.")
    assert said in flagged[0] and "cannot be told from condition" not in flagged[1]
    assert "block-position effect was not estimated" not in report
    assert flags(all_checks(analysis))["fixed_order"] is True


def test_participants_in_one_of_the_protocols_groups_are_unbalanced_with_the_empty_groups_counted():
    runs, models = fixed_order_runs()
    analysis = analysis_of(runs, models, expected_groups=6)
    said = ("The counterbalancing groups are unbalanced: group 1 holds 3 participants; 5 of the protocol's 6 groups "
            "hold nobody: block order is not spread evenly over the conditions")
    assert any(said in s for s in weaknesses(analysis))
    found = flags(all_checks(analysis))
    assert found["unbalanced_groups"] is True and found["empty_groups"] == 5
    unknown = analysis_of(runs, models, expected_groups=None)
    assert not flags(all_checks(unknown))["unbalanced_groups"]
    said = "The 1 counterbalancing group recorded holds 3 participants (the runs name no protocol whose number"
    assert any(said in c.sentence for c in all_checks(unknown))


def test_no_analyzable_run_with_a_group_is_told_apart_from_no_group_recorded():
    runs, models = make_runs(n_participants=3)
    runs["status"], runs["group"] = "aborted", 1
    aborted = analysis_of(runs, models)
    assert aborted.groups.empty
    said = weaknesses(aborted)[0]
    assert said == ("No analyzable run (complete, not recovered, experimental, with an mpg) has a counterbalancing "
                    "group, though all 12 runs read record group 1: whether block order is balanced cannot be "
                    "checked.")
    runs["group"] = np.nan
    assert weaknesses(analysis_of(runs, models))[0] == ("No run records a counterbalancing group: whether block "
                                                         "order is balanced cannot be checked.")


def with_changes(analysis: StudyAnalysis, changes: dict) -> StudyAnalysis:
    """``analysis`` whose positions table has these Q-hat changes (position -> value; absent: no row)."""
    rows = pd.DataFrame([{"position": p, "n_runs": 12, "mean_mpg": 38.0, "ci_low": 37.0, "ci_high": 39.0,
                          "mean_q_max_row_change": v} for p, v in changes.items()])
    return replace(analysis, positions=rows)


@pytest.mark.parametrize("changes, said", [
    ({1: 0.30, 2: 0.20, 3: 0.10}, "falls at every block, from 0.300 at position 1 to 0.100 at position 3: it settles."),
    ({1: 0.1234, 2: 0.1232, 3: 0.1001}, "falls from 0.123 at position 1 to 0.100 at position 3, but not at every "
                                        "block."),
    ({1: 0.1234, 2: 0.1231, 3: 0.1229}, "stays at 0.123 from position 1 to 3."),
    ({1: 0.30, 2: 0.20, 4: 0.10}, "falls from 0.300 at position 1 to 0.100 at position 4 at each of positions 1, 2, "
                                  "4 (position 3 has no Q-hat change)."),
    ({1: 0.30, 2: np.nan, 3: 0.10}, "falls from 0.300 at position 1 to 0.100 at position 3 at each of positions 1, "
                                    "3 (position 2 has no Q-hat change)."),
    ({1: 0.10, 2: 0.20, 3: 0.30}, "does not fall over the blocks: from 0.100 at position 1 to 0.300 at position 3."),
    ({1: 0.10, 2: np.nan}, "Fewer than two experimental block positions have a Q-hat change (position 2 has no "
                           "Q-hat change)"),
])
def test_the_q_hat_change_falls_at_every_block_only_as_printed_and_over_consecutive_positions(clean, changes, said):
    report = build_report(with_changes(clean, changes), [], META)
    assert said in section(report, "Block positions")


def test_the_conditions_line_says_it_rests_on_analyzable_runs(clean):
    said = section(build_report(clean, [], META), "Conclusions")
    assert "Mean mpg over the participants' analyzable runs (complete, not recovered, experimental, with an mpg)" \
        in said and "complete experimental runs" not in said


def test_below_eight_participants_the_bootstrap_gives_its_estimate_without_an_interval(clean):
    analysis = with_contrast(clean, "personalised-passive", "bootstrap-bca", ci_low=np.nan, ci_high=np.nan,
                             note="fewer than 8 participants for a bootstrap")
    value = analysis.contrasts.query("contrast == 'personalised-passive' and method == 'bootstrap-bca'").iloc[0]
    said = section(build_report(analysis, [], META), "Conclusions")
    assert (f"The BCa bootstrap gives {value.estimate_mpg:+.2f} mpg with no bootstrap interval (fewer than 8 "
            "participants for a bootstrap).") in said


@settings(max_examples=25, deadline=None)
@given(aborted=st.sets(st.integers(0, 47), max_size=10), running=st.sets(st.integers(0, 47), max_size=4))
def test_the_json_flags_are_the_numbers_of_the_reports_checks(aborted, running):
    runs, models = make_runs()
    runs.loc[runs.index[sorted(aborted)], "status"] = "aborted"
    runs.loc[runs.index[sorted(running - aborted)], "status"] = "running"
    analysis = analysis_of(runs, models)
    found = all_checks(analysis)
    numbers = flags(found)
    assert numbers["aborted_runs"] == len(aborted) and numbers["running_runs"] == len(running - aborted)
    assert numbers["excluded_from_pairing"] == len(analysis.exclusions)
    assert numbers["unbalanced_groups"] == any(c.flagged for c in found if c.topic == "groups")
    report = build_report(analysis, [], META)
    for c in found:
        assert f"- {c.sentence}" in report
