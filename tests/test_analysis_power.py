"""The power columns of ``contrasts.tsv`` against an independent calculation with scipy's noncentral t."""

import json

import numpy as np
import pandas as pd
import pytest
from scipy import stats

from study.analysis.power import ALPHA, minimal_detectable_effect, participants_needed, with_power
from study.cli import main
from tests.test_analyze_cli import write_study


def power_of_paired_t(effect_mpg: float, sd_mpg: float, n: int) -> float:
    """The power of a two-sided paired t test on n differences: P(|T| > t_crit), T noncentral t."""
    critical = stats.t.ppf(1 - ALPHA / 2, n - 1)
    noncentrality = effect_mpg / sd_mpg * np.sqrt(n)
    return float(stats.nct.sf(critical, n - 1, noncentrality) + stats.nct.cdf(-critical, n - 1, noncentrality))


@pytest.mark.parametrize("sd_mpg, n", [(2.3, 12), (4.4, 24), (1.0, 5), (3.0, 100)])
def test_the_minimal_detectable_effect_is_detected_with_80_percent_power(sd_mpg, n):
    assert power_of_paired_t(minimal_detectable_effect(sd_mpg, n), sd_mpg, n) == pytest.approx(0.8, abs=1e-4)


@pytest.mark.parametrize("effect_mpg, sd_mpg", [(2.0, 2.3), (1.0, 4.4), (-3.6, 3.0), (0.5, 1.0)])
def test_the_participants_needed_are_the_fewest_with_80_percent_power(effect_mpg, sd_mpg):
    n = int(participants_needed(effect_mpg, sd_mpg))
    assert power_of_paired_t(abs(effect_mpg), sd_mpg, n) >= 0.8 > power_of_paired_t(abs(effect_mpg), sd_mpg, n - 1)


def test_no_power_without_a_spread_or_an_effect():
    assert np.isnan(minimal_detectable_effect(0.0, 12)) and np.isnan(minimal_detectable_effect(2.0, 1))
    assert np.isnan(participants_needed(0.0, 2.0)) and np.isnan(participants_needed(1.0, 0.0))


def test_every_row_of_a_contrast_gets_its_differences_power():
    contrasts = pd.DataFrame({"contrast": ["a-b", "a-b", "c-b"], "method": ["paired-t", "mixed-model", "paired-t"]})
    differences = pd.DataFrame({"contrast": ["a-b"] * 4 + ["c-b"], "difference_mpg": [1.0, 2.0, 3.0, 4.0, 1.0]})
    out = with_power(contrasts, differences, effect_mpg=1.0)
    sd = np.std([1.0, 2.0, 3.0, 4.0], ddof=1)
    assert out["mde_mpg_80"].iloc[:2].tolist() == [minimal_detectable_effect(sd, 4)] * 2
    assert out["n_needed_80"].iloc[0] == participants_needed(2.5, sd)
    assert out["n_needed_80_at_effect"].iloc[1] == participants_needed(1.0, sd)
    assert out.iloc[2][["mde_mpg_80", "n_needed_80", "n_needed_80_at_effect"]].isna().all()  # one participant


def test_analyze_writes_the_power_columns_and_says_whether_the_study_was_powered(tmp_path, capsys):
    root = write_study(tmp_path / "lab")
    out = tmp_path / "out"
    assert main(["analyze", str(root), "--out", str(out), "--power-effect", "2", "--json"]) == 0
    contrasts = pd.read_csv(out / "contrasts.tsv", sep="\t", na_values=["n/a"], keep_default_na=False)
    pairs = pd.read_csv(out / "pairs.tsv", sep="\t", na_values=["n/a"], keep_default_na=False)
    row = contrasts[(contrasts["contrast"] == "personalised-passive") & (contrasts["method"] == "paired-t")].iloc[0]
    of = pairs[pairs["contrast"] == "personalised-passive"]
    d = of.groupby("participant")["mpg_a"].mean() - of.groupby("participant")["mpg_b"].mean()
    assert row["mde_mpg_80"] == pytest.approx(minimal_detectable_effect(float(np.std(d, ddof=1)), len(d)), rel=1e-5)
    assert power_of_paired_t(row["mde_mpg_80"], float(np.std(d, ddof=1)), len(d)) == pytest.approx(0.8, abs=1e-3)
    assert {"n_needed_80", "n_needed_80_at_effect"} <= set(contrasts.columns)
    assert any(c["contrast"] == "personalised-passive" for c in json.loads(capsys.readouterr().out)["contrasts"])
    report = (out / "report.md").read_text()
    assert "## Power" in report and "80% power to detect a difference of" in report


def test_a_power_effect_out_of_range_is_refused_in_one_line(tmp_path, capsys):
    assert main(["analyze", str(tmp_path), "--out", str(tmp_path / "out"), "--power-effect", "-1"]) == 2
    assert "--power-effect" in capsys.readouterr().err
