"""The questionnaires of a lab study in its analysis: each measure's contrasts and condition means
(docs/recording.md §8, docs/design.md §12.2).

A *measure* is a score of an instrument (:func:`study.instruments.measures`):
``van-der-laan-usefulness`` and ``van-der-laan-satisfying`` (-2 to +2, higher is more
useful or satisfying) and ``nasa-rtlx`` (0 to 100, higher is more workload).
:func:`read_scales` reads the dataset's phenotype tables, each row checked against the
run it names and that run's ``_answers.tsv``
(:func:`study.recording.phenotype.read_phenotype`).

A run's score enters the analysis when the run is experimental (not the practice block)
and was answered, whatever its status: the participant rated the advice they had. Each
participant's score under a condition is the mean over their answered experimental runs
of it (a participant with two sessions counts once). A contrast A - B of a measure rests
on the participants with a score under both, one difference A - B each
(``differences``), with two methods (:data:`SCALE_METHODS`):

* ``paired-t``: the mean difference and its 95% t interval and p value
  (:func:`study.statistics.paired_difference`, as for mpg);
* ``wilcoxon``: the signed-rank test of the differences (:func:`scipy.stats.wilcoxon`,
  its defaults: zero differences are left out of the ranks); its estimate is the median
  difference, and it gives no interval.

The power columns (:mod:`study.analysis.power`) come from the differences' spread, in the
measure's units. The condition means (``conditions``, written as ``scales.tsv``) average
the participants' scores with a 95% t interval over participants.

In ``contrasts.tsv`` every row names its ``measure``: ``mpg`` for the fuel-economy rows
(every fuel model's), else the questionnaire measure. A scale row keeps the contract's
columns: ``estimate_mpg``, ``ci_low``, ``ci_high`` and ``mde_mpg_80`` hold its numbers *in
the scale's units* (points), as do the generic ``estimate`` and ``mde_80`` (equal to
``estimate_mpg`` and ``mde_mpg_80`` on every row, mpg rows included); ``fuel_model``,
``formula``, ``distance_diff_m`` and ``travel_time_diff_s`` are n/a. ``n_excluded`` counts
the answered experimental runs of A and B whose participant has no score under the other.
"""

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
from scipy import stats

from study.analysis.power import with_power
from study.instruments import measures
from study.recording.bids import ANSWERS
from study.recording.phenotype import read_phenotype
from study.statistics import LEVEL, paired_difference

MPG = "mpg"
"""The ``measure`` of the fuel-economy rows of ``contrasts.tsv``."""
SCALE_METHODS = ("paired-t", "wilcoxon")
MEASURE_COLUMNS = ("measure", "estimate", "mde_80")
"""Added to every row of ``contrasts.tsv`` after the power columns: the measure, and the
estimate and minimal detectable effect in the measure's units under generic names."""
NO_INTERVAL = "the signed-rank test gives no interval"
SCORE_COLUMNS = ("measure", "participant", "session", "run", "condition", "score")
DIFFERENCE_COLUMNS = ("measure", "contrast", "condition_a", "condition_b", "participant", "n_runs_a", "n_runs_b",
                      "difference")
SCALE_CONDITION_COLUMNS = ("measure", "condition", "n_runs", "n_participants", "mean", "ci_low", "ci_high", "sd")
"""The columns of ``scales.tsv``: per measure and condition, the answered experimental runs,
the participants, and over the participants' mean scores their mean, its 95% t interval
and their standard deviation."""


def _frame(rows: list[dict], columns) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(columns))


@dataclass(frozen=True)
class ScaleAnalysis:
    """The questionnaires' part of a study's analysis (empty when the study has none).

    Attributes
    ----------
    scores : pandas.DataFrame
        One row per measure and answered experimental run (:data:`SCORE_COLUMNS`): the
        run's ``participant``, ``session``, ``run``, ``condition`` and its ``score``.
    contrasts : pandas.DataFrame
        Per measure present and contrast of the study, one row per method of
        :data:`SCALE_METHODS`, with the columns of the mpg contrasts (module docstring).
    differences : pandas.DataFrame
        Per measure, contrast and participant with a score under both conditions: the
        runs averaged under each (``n_runs_a``, ``n_runs_b``) and the ``difference`` A - B.
    conditions : pandas.DataFrame
        :data:`SCALE_CONDITION_COLUMNS`, per measure and condition answered.
    """

    scores: pd.DataFrame = field(default_factory=lambda: _frame([], SCORE_COLUMNS))
    contrasts: pd.DataFrame = field(default_factory=lambda: _frame([], ()))
    differences: pd.DataFrame = field(default_factory=lambda: _frame([], DIFFERENCE_COLUMNS))
    conditions: pd.DataFrame = field(default_factory=lambda: _frame([], SCALE_CONDITION_COLUMNS))

    @property
    def measures(self) -> list[str]:
        """The measures with a score on an experimental run, in :func:`study.instruments.measures`' order."""
        return list(dict.fromkeys(self.scores["measure"]))


def read_scales(root: Path, found: dict) -> dict[str, pd.DataFrame]:
    """The dataset's phenotype tables, checked against its runs.

    Parameters
    ----------
    root : Path
        The recordings root.
    found : dict
        (participant, session, run) -> (its condition, its :class:`study.recording.bids.FoundRun`),
        for every run of the study.

    Returns
    -------
    dict
        Instrument id -> its table (:func:`study.recording.phenotype.read_phenotype`); empty
        when the dataset has neither phenotype tables nor answers.

    Raises
    ------
    InputError
        A table or a run's answers that do not read or do not agree (one line naming the file).
    """
    recorded = {key: (condition, run.path(ANSWERS) if run.has(ANSWERS) else None)
                for key, (condition, run) in found.items()}
    return read_phenotype(root, recorded)


def mpg_rows(contrasts: pd.DataFrame) -> pd.DataFrame:
    """The mpg contrasts with :data:`MEASURE_COLUMNS`: ``measure`` mpg, ``estimate`` and ``mde_80``
    their ``estimate_mpg`` and ``mde_mpg_80``."""
    mde = contrasts["mde_mpg_80"] if "mde_mpg_80" in contrasts else np.nan
    return contrasts.assign(measure=MPG, estimate=contrasts["estimate_mpg"], mde_80=mde)


def _run_keys(runs: pd.DataFrame) -> set[tuple[str, int, int]]:
    session = pd.to_numeric(runs["session"], errors="coerce")
    run = pd.to_numeric(runs["run"], errors="coerce")
    known = session.notna() & run.notna()
    return set(zip(runs.loc[known, "participant"].astype(str), session[known].astype(int), run[known].astype(int)))


def scale_scores(scales: dict, experimental: pd.DataFrame) -> pd.DataFrame:
    """Every measure's score of each answered run among ``experimental`` (:data:`SCORE_COLUMNS`)."""
    keys = _run_keys(experimental)
    frames = []
    for measure, (scale, score) in measures().items():
        table = scales.get(scale.id)
        if table is None or table.empty:
            continue
        mine = table[[key in keys for key in zip(table["participant"].astype(str), table["session"].astype(int),
                                                 table["run"].astype(int))]]
        frames.append(pd.DataFrame({"measure": measure, "participant": mine["participant"].astype(str),
                                    "session": mine["session"].astype(int), "run": mine["run"].astype(int),
                                    "condition": mine["condition"].astype(str),
                                    "score": mine[score.column].astype(float)}, columns=list(SCORE_COLUMNS)))
    frames = [f for f in frames if len(f)]
    if not frames:
        return _frame([], SCORE_COLUMNS)
    return pd.concat(frames, ignore_index=True).sort_values(["participant", "session", "run"], kind="stable") \
        .sort_values("measure", key=lambda m: m.map(list(measures()).index), kind="stable").reset_index(drop=True)


def _participants(scores: pd.DataFrame, condition: str) -> pd.DataFrame:
    """Each participant's mean score under ``condition`` and the runs it averages."""
    of = scores[scores["condition"] == condition]
    return of.groupby("participant", sort=True)["score"].agg(["mean", "size"])


EXACT_TIED_MAX = 13
"""Up to this many differences with ties or zeros, :func:`scipy.stats.wilcoxon` runs an
exact permutation test (its ``method="auto"``; beyond, the normal approximation)."""


def signed_rank_p(d: np.ndarray) -> float:
    """The two-sided p value of the Wilcoxon signed-rank test of the differences ``d``, as
    :func:`scipy.stats.wilcoxon` gives it (zeros left out of the ranks).

    Scores on a scale tie, and with ties scipy tests up to :data:`EXACT_TIED_MAX`
    differences by all 2^n sign flips, calling its statistic once per flip (seconds for
    each contrast). Here the same :func:`scipy.stats.permutation_test` runs vectorised: a
    flip changes the signs, not the ranks of the absolute differences, so the statistic
    of every flip is one product with the ranks.
    """
    nonzero = d[d != 0]
    ties = len(np.unique(np.abs(nonzero))) < len(nonzero)
    with warnings.catch_warnings(), np.errstate(all="ignore"):
        warnings.simplefilter("ignore")  # few differences, or ties: scipy warns of its normal approximation
        if not (ties or len(nonzero) < len(d)) or len(d) > EXACT_TIED_MAX:
            return float(stats.wilcoxon(d).pvalue)
        ranks = np.zeros(len(d))
        ranks[d != 0] = stats.rankdata(np.abs(nonzero))  # a zero has no rank, whatever its sign
        return float(stats.permutation_test((d,), lambda x, axis: np.sum(ranks * (x > 0), axis=axis),
                                            permutation_type="samples", vectorized=True, n_resamples=np.inf,
                                            alternative="two-sided").pvalue)


def _wilcoxon(d: np.ndarray, undefined: str) -> tuple[float, float, str]:
    """The median difference, the signed-rank test's p value, and the note."""
    if undefined:
        return np.nan, np.nan, f"{undefined}; {NO_INTERVAL}"
    if not np.any(d):
        return 0.0, np.nan, f"every participant's difference is 0: the signed-rank test is undefined; {NO_INTERVAL}"
    p_value = signed_rank_p(d)
    zeros = int(np.sum(d == 0))
    left_out = (f"; {zeros} zero difference{'s are' if zeros != 1 else ' is'} left out of the ranks"
                if zeros else "")
    return float(np.median(d)), p_value, NO_INTERVAL + left_out


def _measure_contrasts(scores: pd.DataFrame, measure: str, contrasts) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The rows of one measure's contrasts (with their power) and its participants' differences."""
    rows, differences = [], []
    for a, b in contrasts:
        contrast = f"{a}-{b}"
        of_a, of_b = _participants(scores, a), _participants(scores, b)
        both = of_a.add_suffix("_a").join(of_b.add_suffix("_b"), how="inner")
        alone = of_a.index.symmetric_difference(of_b.index)
        n_excluded = int(of_a["size"].reindex(alone).fillna(0).sum() + of_b["size"].reindex(alone).fillna(0).sum())
        d = (both["mean_a"] - both["mean_b"]).to_numpy(dtype=float)
        n = len(both)
        several = int(((both["size_a"] > 1) | (both["size_b"] > 1)).sum())
        averaged = "" if not several else (f"the scores of {several} participant{'s' * (several != 1)} average "
                                           "several answered runs of a condition")
        undefined = ("" if n >= 2 else f"no participant answered after both {a} and {b}" if not n
                     else f"only 1 participant answered after both {a} and {b}")

        def row(method, value, low, high, p, note):
            rows.append({"contrast": contrast, "estimate_mpg": value, "ci_low": low, "ci_high": high,
                         "method": method, "n_participants": n, "p_value": p, "n_excluded": n_excluded,
                         "note": "; ".join(filter(None, [note, averaged])), "condition_a": a, "condition_b": b,
                         "formula": "", "fuel_model": np.nan, "distance_diff_m": np.nan,
                         "travel_time_diff_s": np.nan, "measure": measure})

        if undefined:
            row("paired-t", np.nan, np.nan, np.nan, np.nan, undefined)
        else:
            t = paired_difference(both["mean_a"].to_numpy(), both["mean_b"].to_numpy(), LEVEL)
            row("paired-t", t.value, t.low, t.high, t.p_value, t.undefined)
        median, p_value, note = _wilcoxon(d, undefined)
        row("wilcoxon", median, np.nan, np.nan, p_value, note)
        differences += [{"measure": measure, "contrast": contrast, "condition_a": a, "condition_b": b,
                         "participant": participant, "n_runs_a": int(r.size_a), "n_runs_b": int(r.size_b),
                         "difference": float(r.mean_a - r.mean_b)} for participant, r in both.iterrows()]
    differences = _frame(differences, DIFFERENCE_COLUMNS)
    table = with_power(pd.DataFrame(rows), differences.rename(columns={"difference": "difference_mpg"}))
    return table, differences


def _mean_interval(values: np.ndarray) -> tuple[float, float, float]:
    """The mean and its 95% t interval (:meth:`scipy.stats.ttest_1samp`'s); none below 2 values."""
    if not values.size:
        return np.nan, np.nan, np.nan
    mean = float(values.mean())
    if values.size < 2:
        return mean, np.nan, np.nan
    if np.ptp(values) == 0:
        return mean, mean, mean
    interval = stats.ttest_1samp(values, 0.0).confidence_interval(LEVEL)
    return mean, float(interval.low), float(interval.high)


def _conditions(scores: pd.DataFrame, measure: str, conditions: list[str]) -> list[dict]:
    rows = []
    for condition in [c for c in conditions if (scores["condition"] == c).any()]:
        means = _participants(scores, condition)
        values = means["mean"].to_numpy(dtype=float)
        mean, low, high = _mean_interval(values)
        rows.append({"measure": measure, "condition": condition, "n_runs": int(means["size"].sum()),
                     "n_participants": len(means), "mean": mean, "ci_low": low, "ci_high": high,
                     "sd": float(np.std(values, ddof=1)) if values.size > 1 else np.nan})
    return rows


def analyze_scales(scales: dict, experimental: pd.DataFrame, contrasts, conditions: list[str],
                   columns) -> ScaleAnalysis:
    """The questionnaires' contrasts and condition means (module docstring).

    Parameters
    ----------
    scales : dict
        Instrument id -> its phenotype table (:func:`read_scales`).
    experimental : pandas.DataFrame
        The study's experimental runs (``participant``, ``session``, ``run``): only their
        answers are analyzed.
    contrasts : sequence of (str, str)
        The study's contrasts A-B, as for mpg.
    conditions : list of str
        The study's conditions in the order the tables list them.
    columns : sequence of str
        The columns of the mpg contrasts: the scale rows have them, in their order.

    Returns
    -------
    ScaleAnalysis
    """
    scores = scale_scores(scales, experimental)
    tables, differences, summary = [], [], []
    for measure in dict.fromkeys(scores["measure"]):
        mine = scores[scores["measure"] == measure]
        table, measure_differences = _measure_contrasts(mine, measure, contrasts)
        tables.append(table)
        differences.append(measure_differences)
        summary += _conditions(mine, measure, conditions)
    frame = pd.concat(tables, ignore_index=True) if tables else _frame([], ())
    frame = frame.assign(estimate=frame.get("estimate_mpg"), mde_80=frame.get("mde_mpg_80")).reindex(
        columns=list(columns))
    return ScaleAnalysis(scores=scores, contrasts=frame,
                         differences=pd.concat(differences, ignore_index=True) if differences
                         else _frame([], DIFFERENCE_COLUMNS),
                         conditions=_frame(summary, SCALE_CONDITION_COLUMNS))
