"""`driverloop analyze` with questionnaires: each measure's contrasts, condition means, report sentence and figure.

Eight participants drive a practice block and one block per condition (written by hand as
in :mod:`tests.test_analysis_runs`, without Q-hat so that no Q-hat figure is drawn); then
every run is answered (:func:`study.recording.phenotype.write_answers` and
:func:`~study.recording.phenotype.record_phenotype`, as a session records them) with a
planted difference: personalised advice is rated :data:`USEFULNESS_GAIN` points more
useful than passive and :data:`WORKLOAD_CHANGE` points of raw TLX, with noise per
participant and item from a seeded generator. The practice block is answered at the
scales' extremes: no number may move if it entered.
"""

import json
import shutil
import warnings
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pandas as pd
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy import stats

from study.analysis.report import scale_lines
from study.analysis.results import CONTRAST_COLUMNS, DEFAULT_CONTRASTS
from study.analysis.runs import read_study
from study.analysis.scales import analyze_scales, signed_rank_p
from study.instruments import NASA_RTLX, VAN_DER_LAAN
from study.lab.questionnaire import ItemAnswer
from study.recording.bids import RunName, run_folder
from study.recording.phenotype import PhenotypeRow, phenotype_path, record_phenotype, write_answers
from tests.test_analysis_runs import write_dataset_files, write_session
from tests.test_analyze_cli import analyzed

PARTICIPANTS = [f"P{n:02d}" for n in range(1, 9)]
CONDITIONS = ("passive", "personalised", "paper-smpc")
USEFULNESS_GAIN = 1.0
"""Personalised minus passive, in Van der Laan points: what each participant's items are shifted by."""
WORKLOAD_CHANGE = -15.0
"""Personalised minus passive, in raw TLX points (less workload under personalised advice)."""
SEED = 32
USEFULNESS_ITEMS, SATISFYING_ITEMS = (0, 2, 4, 6, 8), (1, 3, 5, 7)


def answers(scale, values) -> list[ItemAnswer]:
    """The confirmed answers of ``values`` (coded, in item order), as a questionnaire records them."""
    return [ItemAnswer(scale.id, i + 1, item.column, scale.position(i, int(v)), int(v), 1.5 * (i + 1), 1.5, 1,
                       "2026-01-01T10:00:00+00:00") for i, (item, v) in enumerate(zip(scale.items, values))]


def rate(rng, condition: str, usefulness: int, workload: int) -> tuple[list[int], list[int]]:
    """Van der Laan and raw TLX items of one block: the participant's level, the condition's shift, noise."""
    shift = condition == "personalised"
    van_der_laan = [usefulness + (USEFULNESS_GAIN * shift if i in USEFULNESS_ITEMS else 0) + rng.integers(-1, 2)
                    for i in range(9)]
    tlx = [workload + WORKLOAD_CHANGE * shift + 5 * rng.integers(-3, 4) for _ in range(6)]
    return ([int(np.clip(v, -2, 2)) for v in van_der_laan], [int(np.clip(v, 0, 100)) for v in tlx])


def answer_study(root: Path) -> pd.DataFrame:
    """Answer every run of :func:`write_study`'s participants; the scores recorded, one row per run."""
    rng, scored, rows = np.random.default_rng(SEED), [], []
    for n, participant in enumerate(PARTICIPANTS):
        usefulness, workload = int(rng.integers(-1, 1)), 50 + 5 * int(rng.integers(-4, 5))
        order = CONDITIONS[n % 3:] + CONDITIONS[:n % 3]
        for run, (block, condition) in enumerate([("practice", "passive"), *zip(order, order)], start=1):
            if block == "practice":  # at the scales' extremes
                van_der_laan, tlx = [-2] * 9, [100] * 6
            else:
                van_der_laan, tlx = rate(rng, condition, usefulness, workload)
            name = RunName(participant, 1, run)
            write_answers(run_folder(root, participant, 1), name,
                          answers(VAN_DER_LAAN, van_der_laan) + answers(NASA_RTLX, tlx))
            rows.append(PhenotypeRow(name, block, condition,
                                     {VAN_DER_LAAN.id: tuple(van_der_laan), NASA_RTLX.id: tuple(tlx)}))
            scored.append({"participant": participant, "run": run, "condition": condition,
                           "practice": block == "practice",
                           "van-der-laan-usefulness": np.mean([van_der_laan[i] for i in USEFULNESS_ITEMS]),
                           "van-der-laan-satisfying": np.mean([van_der_laan[i] for i in SATISFYING_ITEMS]),
                           "nasa-rtlx": np.mean(tlx)})
    record_phenotype(root, rows)  # at once, as a cohort puts its participants' in place
    return pd.DataFrame(scored)


def write_study(root: Path) -> Path:
    rng = np.random.default_rng(SEED + 1)
    for n, participant in enumerate(PARTICIPANTS):
        order = CONDITIONS[n % 3:] + CONDITIONS[:n % 3]
        write_session(root, participant, {c: 35.0 + rng.normal(0, 2) for c in CONDITIONS}, order=order,
                      group=n % 3, drop=("profile_before", "profile_after"))
    write_dataset_files(root, {p: n % 3 for n, p in enumerate(PARTICIPANTS)})
    return root


def read_tsv(path: Path) -> pd.DataFrame:
    return pd.read_csv(path, sep="\t", na_values=["n/a"], keep_default_na=False)


@pytest.fixture(scope="module")
def study(tmp_path_factory):
    """The study analyzed before and after its runs were answered: a dict of root, plain, out, stdout, scored."""
    base = tmp_path_factory.mktemp("scales")
    root = write_study(base / "lab-data")
    plain = base / "before-answers"
    assert analyzed(["analyze", str(root), "--out", str(plain)])[0] == 0
    scored = answer_study(root)
    out = base / "analysis"
    status, stdout, stderr = analyzed(["analyze", str(root), "--out", str(out), "--json"])
    assert status == 0, stderr
    return {"root": root, "plain": plain, "out": out, "stdout": stdout, "scored": scored}


def participant_means(scored: pd.DataFrame, measure: str, a: str, b: str) -> pd.DataFrame:
    """Each participant's mean score under ``a`` and ``b``, over their experimental runs, computed here."""
    experimental = scored[~scored["practice"]]
    return experimental.pivot_table(index="participant", columns="condition", values=measure, aggfunc="mean")[[a, b]]


def scale_row(contrasts: pd.DataFrame, measure: str, contrast: str, method: str) -> pd.Series:
    rows = contrasts[(contrasts["measure"] == measure) & (contrasts["contrast"] == contrast)
                     & (contrasts["method"] == method)]
    assert len(rows) == 1
    return rows.iloc[0]


def test_the_planted_usefulness_gain_is_found_by_the_paired_t_interval_as_scipy_computes_it(study):
    contrasts = read_tsv(study["out"] / "contrasts.tsv")
    row = scale_row(contrasts, "van-der-laan-usefulness", "personalised-passive", "paired-t")
    assert row["ci_low"] < USEFULNESS_GAIN < row["ci_high"] and row["ci_low"] > 0
    means = participant_means(study["scored"], "van-der-laan-usefulness", "personalised", "passive")
    test = stats.ttest_rel(means["personalised"], means["passive"])
    interval = test.confidence_interval(0.95)
    assert (row["estimate_mpg"], row["ci_low"], row["ci_high"], row["p_value"]) == pytest.approx(
        (np.mean(means["personalised"] - means["passive"]), interval.low, interval.high, test.pvalue), rel=1e-5)
    assert row["estimate"] == row["estimate_mpg"] and row["n_participants"] == len(PARTICIPANTS)
    workload = scale_row(contrasts, "nasa-rtlx", "personalised-passive", "paired-t")
    assert workload["ci_low"] < WORKLOAD_CHANGE < workload["ci_high"] < 0


@pytest.mark.parametrize("measure", ["van-der-laan-usefulness", "van-der-laan-satisfying", "nasa-rtlx"])
@pytest.mark.parametrize("a, b", [("personalised", "passive"), ("paper-smpc", "passive")])
def test_the_wilcoxon_row_is_scipys_signed_rank_test_of_the_differences_with_their_median_and_no_interval(
        study, measure, a, b):
    contrasts = read_tsv(study["out"] / "contrasts.tsv")
    row = scale_row(contrasts, measure, f"{a}-{b}", "wilcoxon")
    means = participant_means(study["scored"], measure, a, b)
    differences = (means[a] - means[b]).to_numpy()
    assert row["p_value"] == pytest.approx(stats.wilcoxon(differences).pvalue, rel=1e-5)
    assert row["estimate_mpg"] == pytest.approx(np.median(differences), rel=1e-5, abs=1e-9)
    assert np.isnan(row["ci_low"]) and np.isnan(row["ci_high"]) and "no interval" in row["note"]


@settings(max_examples=30, deadline=None)
@given(st.lists(st.integers(-8, 8), min_size=2, max_size=14))
def test_the_signed_rank_p_value_is_scipys_for_tied_scores_and_zeros(halves):
    d = np.array(halves) / 4.0  # means of four answers: ties and zeros, as scale scores have
    if not np.any(d):
        return
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        expected = stats.wilcoxon(d).pvalue
    assert signed_rank_p(d) == pytest.approx(expected, rel=1e-12, abs=1e-15)


def test_the_power_of_a_scale_row_is_in_the_scales_own_units(study):
    contrasts = read_tsv(study["out"] / "contrasts.tsv")
    row = scale_row(contrasts, "van-der-laan-usefulness", "personalised-passive", "paired-t")
    means = participant_means(study["scored"], "van-der-laan-usefulness", "personalised", "passive")
    sd = np.std(means["personalised"] - means["passive"], ddof=1)
    from statsmodels.stats.power import TTestPower
    d = TTestPower().solve_power(nobs=len(means), alpha=0.05, power=0.8, alternative="two-sided")
    assert row["mde_mpg_80"] == row["mde_80"] == pytest.approx(d * sd, rel=1e-4)
    assert row["n_needed_80"] >= 2


def test_every_mpg_row_says_so_and_is_what_the_study_gave_before_it_was_answered(study):
    before, after = read_tsv(study["plain"] / "contrasts.tsv"), read_tsv(study["out"] / "contrasts.tsv")
    assert tuple(after.columns[:len(CONTRAST_COLUMNS)]) == CONTRAST_COLUMNS
    assert list(after.columns) == list(before.columns)
    assert set(before["measure"]) == {"mpg"}
    mpg = after[after["measure"] == "mpg"].reset_index(drop=True)
    pd.testing.assert_frame_equal(mpg, before, check_dtype=False)  # a column of n/a in the scale rows is float
    assert (after["estimate"].isna() == after["estimate_mpg"].isna()).all()
    assert (after["estimate"].dropna() == after["estimate_mpg"].dropna()).all()
    scales = after[after["measure"] != "mpg"]
    assert list(dict.fromkeys(scales["measure"])) == ["van-der-laan-usefulness", "van-der-laan-satisfying",
                                                     "nasa-rtlx"]
    assert scales["fuel_model"].isna().all() and set(scales["method"]) == {"paired-t", "wilcoxon"}
    assert list(dict.fromkeys(scales["contrast"])) == list(dict.fromkeys(before["contrast"]))
    for name in ("runs.tsv", "conditions.tsv", "pairs.tsv", "exclusions.tsv"):
        assert (study["out"] / name).read_bytes() == (study["plain"] / name).read_bytes(), name


def test_a_study_without_answers_has_an_empty_scales_table_and_no_scales_figure_or_sentence(study):
    plain = study["plain"]
    assert read_tsv(plain / "scales.tsv").empty
    assert not (plain / "figures" / "scales_by_participant.png").exists()
    assert "Questionnaires" not in (plain / "report.md").read_text()


def test_scales_tsv_holds_each_conditions_mean_of_the_participants_scores_without_the_practice(study):
    table = read_tsv(study["out"] / "scales.tsv")
    experimental = study["scored"][~study["scored"]["practice"]]
    for measure in ("van-der-laan-usefulness", "nasa-rtlx"):
        for condition in CONDITIONS:
            row = table[(table["measure"] == measure) & (table["condition"] == condition)].iloc[0]
            means = experimental[experimental["condition"] == condition].groupby("participant")[measure].mean()
            interval = stats.ttest_1samp(means, 0.0).confidence_interval(0.95)
            assert (row["mean"], row["ci_low"], row["ci_high"]) == pytest.approx(
                (means.mean(), interval.low, interval.high), rel=1e-5)
            assert row["n_participants"] == len(PARTICIPANTS) and row["n_runs"] == len(PARTICIPANTS)


def test_the_report_says_in_words_from_the_numbers_how_personalised_advice_was_rated(study):
    report = (study["out"] / "report.md").read_text()
    contrasts = read_tsv(study["out"] / "contrasts.tsv")
    row = scale_row(contrasts, "van-der-laan-usefulness", "personalised-passive", "paired-t")
    wilcoxon = scale_row(contrasts, "van-der-laan-usefulness", "personalised-passive", "wilcoxon")
    assert (f"Personalised advice was rated more useful than passive advice: {row['estimate_mpg']:+.2f} points on "
            f"the Van der Laan usefulness scale [95% CI {row['ci_low']:+.2f}, {row['ci_high']:+.2f}], Wilcoxon p = "
            f"{wilcoxon['p_value']:.3f}, over 8 participants (power 80% to detect {row['mde_mpg_80']:.2f} points)."
            ) in report
    assert "Personalised advice was rated as giving less workload than passive advice" in report
    satisfying = scale_row(contrasts, "van-der-laan-satisfying", "personalised-passive", "paired-t")
    said = ("more satisfying" if satisfying["ci_low"] > 0 else "less satisfying" if satisfying["ci_high"] < 0
            else "not rated differently")
    line = next(line for line in report.splitlines() if "Van der Laan satisfying scale" in line)
    assert said in line
    if said == "not rated differently":
        assert "the study could detect" in line


def test_the_report_says_nothing_of_a_measure_that_personalised_advice_was_not_rated_on(study):
    read = read_study(study["root"])
    unrated = {k: t[t["condition"] != "personalised"] for k, t in read.scales.items()}
    experimental = read.runs[~read.runs["practice"]]
    scales = analyze_scales(unrated, experimental, DEFAULT_CONTRASTS, list(CONDITIONS), ["contrast", "measure",
                                                                                         "method"])
    assert set(scales.contrasts["measure"]) == {"van-der-laan-usefulness", "van-der-laan-satisfying", "nasa-rtlx"}
    assert scale_lines(SimpleNamespace(scales=scales)) == []  # the sentences read nothing but the analysis's scales


def test_the_scales_figure_is_drawn_and_listed_in_the_report_and_manifest(study):
    out = study["out"]
    figure = out / "figures" / "scales_by_participant.png"
    assert figure.is_file() and figure.stat().st_size > 10_000
    assert "](figures/scales_by_participant.png)" in (out / "report.md").read_text()
    assert "figures/scales_by_participant.png" in json.loads((out / "manifest.json").read_text())["files"]


def test_json_holds_the_scale_rows_as_strict_json(study):
    document = json.loads(study["stdout"], parse_constant=lambda name: pytest.fail(f"not strict JSON: {name}"))
    table = read_tsv(study["out"] / "contrasts.tsv")
    assert [r["measure"] for r in document["contrasts"]] == table["measure"].tolist()
    assert {r["measure"] for r in document["scales"]} == {"van-der-laan-usefulness", "van-der-laan-satisfying",
                                                           "nasa-rtlx"}
    wilcoxon = next(r for r in document["contrasts"] if r["method"] == "wilcoxon")
    assert wilcoxon["ci_low"] is None and wilcoxon["fuel_model"] is None


def changed(text: str, column: str, change) -> str:
    """The phenotype table ``text`` with the first participant's cell of ``column`` changed by ``change``."""
    header, first, *rest = text.splitlines()
    columns, cells = header.split("\t"), first.split("\t")
    at = columns.index(column)
    cells[at] = change(cells[at])
    return "\n".join([header, "\t".join(cells), *rest]) + "\n"


def changed_item(text: str) -> str:
    """The first participant's passive "useful" item moved one box: no longer what the run answered."""
    return changed(text, "passive_useful", lambda v: str(int(v) - 1 if int(v) > -2 else int(v) + 1))


def wrong_score(text: str) -> str:
    """The first participant's passive usefulness score 0.2 off the mean of its items."""
    return changed(text, "passive_usefulness", lambda v: f"{float(v) + 0.2:.6g}")


@pytest.mark.parametrize("tamper, named", [(changed_item, "differs from the answers"),
                                           (wrong_score, "passive_usefulness: expected")],
                         ids=["changed-item", "wrong-score"])
def test_a_tampered_phenotype_table_stops_analyze_in_one_line_naming_it_with_nothing_written(study, tmp_path,
                                                                                            tamper, named):
    root = tmp_path / "lab-data"
    shutil.copytree(study["root"], root)
    table = phenotype_path(root, "van-der-laan")
    table.write_text(tamper(table.read_text()))
    out = tmp_path / "analysis"
    status, stdout, stderr = analyzed(["analyze", str(root), "--out", str(out)])
    assert status == 2 and stdout == ""
    assert len(stderr.strip().splitlines()) == 1 and str(table) in stderr and named in stderr, stderr
    assert not out.exists() and not [p for p in tmp_path.iterdir() if p.name.startswith(".")]
