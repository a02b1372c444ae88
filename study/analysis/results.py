"""What ``driverloop analyze`` concludes from a study's runs (docs/design.md §12.2).

A run is *analyzable* if it is experimental (not the practice block), complete, not
closed by ``driverloop recover`` and has a finite mpg. Every other experimental run of a
contrast's conditions is listed in ``exclusions`` with its reason (``recovered``,
``aborted``, ``running``, ``no mpg``), once for every contrast it would have entered.

Pairs of a contrast A-B (:func:`pair_runs`) are made within a participant, between an
analyzable run of A and one of B on the same lights (scenario and seed); runs on
different lights, or without lights recorded, are never paired. A participant with
several analyzable runs of a condition on the same lights (repeated sessions) has them
paired within a session first, then across sessions in session order; a run left over
has no partner and is excluded (``repeated block``). Each participant then contributes
*one* difference, the mean of their pairs' differences (with several sessions or several
lights; ``differences``), so that the t and bootstrap intervals rest on independent
participants; ``note`` says how many differences are such means.

Per contrast, three estimates of mean mpg(A) - mpg(B) (:data:`CONTRAST_METHODS`): the
paired t interval (:func:`study.statistics.paired_difference`), the paired BCa bootstrap
(:func:`study.statistics.bootstrap_paired_difference`), given an interval only from
:data:`MIN_BOOTSTRAP_PARTICIPANTS` participants on, and a linear mixed model
``mpg ~ C(condition, Treatment(reference=B)) + position`` with a random intercept per
participant (:mod:`study.analysis.models`), fitted on the runs behind the pairs (a run
the pairing refuses never enters it), with a Student-t interval of n_participants - 1
degrees of freedom. When the pairs span several lights, ``C(lights)`` is a fixed effect
too; when position cannot be told from condition (a fixed order), the model is fitted
without it and says so; ``formula`` gives the model as fitted. ``n_participants`` counts
the participants with pairs (every method); ``n_excluded`` counts the experimental runs
of A and B the method does not use.

The condition and block-position means average each participant's runs first: their
intervals are t intervals over participants (a participant with two sessions counts
once), ``n_runs`` beside ``n_participants``. The questionnaires' measures have the same
contrasts, from the participants' scores (:mod:`study.analysis.scales`).
"""

import warnings
from dataclasses import dataclass, field

import numpy as np
import pandas as pd
from scipy import stats

from sim.fuel_models import FUEL_MODELS
from study.analysis.models import contrast_model, order_model
from study.analysis.power import with_power
from study.analysis.runs import RUN_COLUMNS, StudyRuns
from study.analysis.scales import ScaleAnalysis, analyze_scales, mpg_rows
from study.errors import InputError
from study.recording.protocol import CONDITIONS
from study.statistics import LEVEL, bootstrap_paired_difference, paired_difference

DEFAULT_CONTRASTS = (("personalised", "passive"), ("paper-smpc", "passive"))
CONTROL_CONTRASTS = (("passive", "none"), ("personalised", "none"))
"""Added to the default contrasts when the study has runs without advice (condition ``none``):
whether the advice saves fuel at all against the participants' own driving."""
CONTRAST_COLUMNS = ("contrast", "estimate_mpg", "ci_low", "ci_high", "method", "n_participants")
"""``contrasts.tsv``'s contract columns (more may follow: ``p_value``, ``n_excluded``, ``note``)."""
CONTRAST_METHODS = ("paired-t", "bootstrap-bca", "mixed-model")
MIN_BOOTSTRAP_PARTICIPANTS = 8
"""Fewest participants a contrast's bootstrap interval is given for (below, the estimate
alone): BCa's bias correction and acceleration are estimated from the resamples and the
jackknife, unstable below about 8-10 values, and with very few the "interval" is about
the range of the differences (docs/design.md §12.2)."""
MIN_RUN_STEPS = 100
"""A complete experimental run with fewer recorded steps than this (50 s at the paper's
0.5 s step) is flagged: its Q-hat and its mpg rest on too little driving."""

CONTRAST_TABLE_COLUMNS = CONTRAST_COLUMNS + ("p_value", "n_excluded", "note", "condition_a", "condition_b",
                                             "formula", "fuel_model", "distance_diff_m", "travel_time_diff_s")
UNEQUAL_SHARE = 0.01
"""Paired runs whose mean distance or time driven differ by more than this share are
flagged in their contrast's ``note``: their mpg compare different driving (docs/design.md §12.2)."""
DIFFERENCE_COLUMNS = ("contrast", "condition_a", "condition_b", "participant", "n_pairs", "difference_mpg")
PAIR_COLUMNS = ("contrast", "participant", "scenario", "seed", "mpg_a", "mpg_b", "difference_mpg",
                "session_a", "run_a", "session_b", "run_b", "distance_a_m", "distance_b_m", "travel_time_a_s",
                "travel_time_b_s")
EXCLUSION_COLUMNS = ("contrast", "participant", "session", "run", "condition", "reason")
CONDITION_COLUMNS = ("condition", "n_runs", "n_participants", "mean_mpg", "ci_low", "ci_high", "sd_mpg",
                     "mean_rms_error_mps2", "mean_saturated_share")
ORDER_COLUMNS = ("term", "estimate_mpg", "ci_low", "ci_high", "p_value", "method", "n_participants", "note")
POSITION_COLUMNS = ("position", "n_runs", "n_participants", "mean_mpg", "ci_low", "ci_high", "mean_q_max_row_change")
GROUP_COLUMNS = ("group", "n_participants", "mean_mpg")
FEW_STEPS_COLUMNS = ("participant", "session", "run", "condition", "steps")


@dataclass(frozen=True)
class StudyAnalysis:
    """Every table of a study's analysis; the report and the figures are drawn from it alone.

    Parameters
    ----------
    study : StudyRuns
        The runs read.
    analyzable : pandas.DataFrame
        The analyzable experimental runs (:data:`study.analysis.runs.RUN_COLUMNS`), sorted
        by participant, session and run: what every table and figure rests on.
    conditions : pandas.DataFrame
        One row per condition over the analyzable runs: ``condition``, ``n_runs``,
        ``n_participants``, then over the participants' means (each participant's runs of
        the condition averaged first): ``mean_mpg``, ``ci_low``, ``ci_high`` (95% t
        interval over participants), ``sd_mpg`` (of the participants' means),
        ``mean_rms_error_mps2``, ``mean_saturated_share``.
    contrasts : pandas.DataFrame
        :data:`CONTRAST_COLUMNS` then ``p_value``, ``n_excluded``, ``note``,
        ``condition_a``, ``condition_b``, ``formula`` (the mixed model as fitted, empty for
        the paired rows or when none was): for each contrast "A - B" (written ``A-B`` in
        ``contrast``), one row per method of :data:`CONTRAST_METHODS`; NaN
        estimate/interval with the reason in ``note`` when undefined. Then the contrast's
        power, the same on its every row (:mod:`study.analysis.power`): ``mde_mpg_80``,
        ``n_needed_80`` and, when asked for, ``n_needed_80_at_effect``. ``fuel_model`` is
        ``eq2`` (the paper's Eq. 2, ``mpg``); ``distance_diff_m`` and
        ``travel_time_diff_s`` are the pairs' mean differences A - B in distance and time
        driven, and ``note`` says when either differs by more than 1%. Last, ``measure``
        (``mpg``), ``estimate`` and ``mde_80`` (:data:`study.analysis.scales.MEASURE_COLUMNS`).
    differences : pandas.DataFrame
        Per contrast and participant with pairs, the difference the t and bootstrap
        intervals use: ``contrast``, ``condition_a``, ``condition_b``, ``participant``,
        ``n_pairs``, ``difference_mpg`` (the mean of the participant's pairs').
    pairs : pandas.DataFrame
        The within-participant pairs: ``contrast``, ``participant``, ``scenario``,
        ``seed``, ``mpg_a``, ``mpg_b``, ``difference_mpg``, then the runs paired:
        ``session_a``, ``run_a``, ``session_b``, ``run_b``.
    exclusions : pandas.DataFrame
        Runs or participants left out of a contrast's pairing: ``contrast``,
        ``participant``, ``session``, ``run`` (NA if none), ``condition``, ``reason``
        (aborted, recovered, missing block, different lights, no mpg ...).
    order : pandas.DataFrame
        The block-position effect: ``term`` (``position``), ``estimate_mpg`` (per
        position), ``ci_low``, ``ci_high``, ``p_value``, ``method`` (mixed-model),
        ``n_participants``, ``note`` (why undefined, or what the fit changed).
    positions : pandas.DataFrame
        Per block position of the analyzable runs: ``position``, ``n_runs``,
        ``n_participants``, then over the participants' means at that position:
        ``mean_mpg``, ``ci_low``, ``ci_high`` (95% t interval over participants),
        ``mean_q_max_row_change`` (the estimator's convergence over blocks).
    groups : pandas.DataFrame
        Per counterbalancing group: ``group``, ``n_participants``, ``mean_mpg``
        (participants' mean over their complete experimental runs).
    group_test : dict
        ``{"method": "one-way ANOVA", "statistic": F, "p_value": p, "n_groups": k,
        "balanced": bool, "expected_groups": k_protocol or None, "note": why undefined}``;
        balanced when every group present has as many participants and, if the protocol's
        number of groups is known, that many groups are present.
    few_steps : pandas.DataFrame
        Complete experimental runs with fewer than :data:`MIN_RUN_STEPS` steps:
        ``participant``, ``session``, ``run``, ``condition``, ``steps``.
    model_notes : tuple of str
        What the mixed-model fits warned of (convergence, singular random effects).
    model_contrasts : pandas.DataFrame
        The same rows with mpg under each other fuel model the runs carry (``fuel_model``
        ``hbefa4``, ``phemlight5``; docs/design.md §3.10), each with that model's power.
    scales : ScaleAnalysis
        The questionnaires' measures: their scores, contrasts (with the columns of
        ``contrasts``) and condition means (:mod:`study.analysis.scales`).
    """

    study: StudyRuns
    analyzable: pd.DataFrame
    conditions: pd.DataFrame
    contrasts: pd.DataFrame
    differences: pd.DataFrame
    pairs: pd.DataFrame
    exclusions: pd.DataFrame
    order: pd.DataFrame
    positions: pd.DataFrame
    groups: pd.DataFrame
    group_test: dict
    few_steps: pd.DataFrame
    model_notes: tuple[str, ...]
    model_contrasts: pd.DataFrame = field(default_factory=lambda: _frame([], CONTRAST_TABLE_COLUMNS))
    scales: ScaleAnalysis = field(default_factory=ScaleAnalysis)


def ordered_conditions(names) -> list[str]:
    """``names`` in the protocol's order of :data:`study.lab.protocol.CONDITIONS`, others after, sorted."""
    names = set(names)
    return [c for c in CONDITIONS if c in names] + sorted(names - set(CONDITIONS))


def parse_contrast(text: str, known) -> tuple[str, str]:
    """``(A, B)`` from ``A-B``, split at the ``-`` whose both sides are conditions in ``known``.

    Condition names contain ``-`` themselves (``paper-smpc-passive`` is
    ``("paper-smpc", "passive")``). InputError, one line, when no split (or more than one)
    gives two known conditions, or when both sides are the same condition.
    """
    known = ordered_conditions(known)
    shown = text if len(text) <= 40 else text[:40] + "..."
    splits = [(text[:i].strip(), text[i + 1:].strip()) for i, char in enumerate(text) if char == "-"]
    splits = [(a, b) for a, b in splits if a in known and b in known]
    if len(splits) != 1:
        raise InputError(f"--contrast {shown!r}: expected A-B, two of the study's conditions "
                         f"({', '.join(known) or 'none recorded'})")
    a, b = splits[0]
    if a == b:
        raise InputError(f"--contrast {shown!r}: expected A-B with two different conditions, got {a} twice")
    return a, b


def _truth(value) -> bool:
    if isinstance(value, str):  # ``false``/``n/a`` text, or e.g. a recovery's timestamp
        return value.strip().lower() not in ("", "false", "0", "no", "n/a", "nan", "none")
    return bool(not pd.isna(value) and value)


def _flag(values: pd.Series) -> pd.Series:
    """Booleans from a column of bools, 0/1 or text; missing is False."""
    return values.map(_truth).astype(bool)


def _number(values: pd.Series) -> pd.Series:
    return pd.to_numeric(values, errors="coerce").astype(float)


def _prepared(runs: pd.DataFrame) -> pd.DataFrame:
    """The experimental runs, with ``analyzable``, ``reason`` (why not) and ``lights``."""
    runs = runs.copy()
    for column in ("mpg", "position", "steps", "seed", "session", "run", "rms_error_mps2", "saturated_share",
                   "q_max_row_change", "group", "distance_m", "travel_time_s"):
        runs[column] = _number(runs[column])
    runs["recovered"], runs["practice"] = _flag(runs["recovered"]), _flag(runs["practice"])
    runs = runs[~runs["practice"]].copy()
    status = runs["status"].fillna("unknown status").astype(str)
    reason = np.where(runs["recovered"], "recovered",
                      np.where(status != "complete", status, np.where(np.isfinite(runs["mpg"]), "", "no mpg")))
    runs["reason"] = reason
    runs["analyzable"] = runs["reason"] == ""
    known = runs["scenario"].notna() & np.isfinite(runs["seed"])
    runs["lights"] = [f"{s} seed {int(n)}" if ok else "" for s, n, ok in zip(runs["scenario"], runs["seed"], known)]
    return runs.sort_values(["participant", "session", "run"], kind="stable")


def _frame(rows: list[dict], columns) -> pd.DataFrame:
    return pd.DataFrame(rows, columns=list(columns))


def _exclusion(contrast: str, participant, session, run, condition: str, reason: str) -> dict:
    return {"contrast": contrast, "participant": participant, "session": session, "run": run,
            "condition": condition, "reason": reason}


def _match(runs_a: pd.DataFrame, runs_b: pd.DataFrame) -> tuple[list[tuple], list, list]:
    """Pairs of runs on the same lights: within a session first, then across sessions in
    session order; and the runs of A and of B left over."""
    a_left, b_left, pairs = list(runs_a.itertuples()), list(runs_b.itertuples()), []
    for session in sorted(set(r.session for r in a_left) & set(r.session for r in b_left)):
        in_a, in_b = [r for r in a_left if r.session == session], [r for r in b_left if r.session == session]
        pairs += list(zip(in_a, in_b))
    used = {id(r) for pair in pairs for r in pair}
    a_left, b_left = [r for r in a_left if id(r) not in used], [r for r in b_left if id(r) not in used]
    pairs += list(zip(a_left, b_left))
    used = {id(r) for pair in pairs for r in pair}
    return pairs, [r for r in a_left if id(r) not in used], [r for r in b_left if id(r) not in used]


def pair_runs(runs: pd.DataFrame, a: str, b: str) -> tuple[pd.DataFrame, pd.DataFrame]:
    """The within-participant pairs of contrast ``a``-``b`` and the exclusions (module docstring).

    Parameters
    ----------
    runs : pandas.DataFrame
        The runs table (:data:`study.analysis.runs.RUN_COLUMNS`), practice blocks included.
    a, b : str
        The conditions compared.

    Returns
    -------
    pairs, exclusions : pandas.DataFrame
        Columns :data:`PAIR_COLUMNS` and :data:`EXCLUSION_COLUMNS`.
    """
    return _pair_prepared(_prepared(runs), a, b, runs["participant"])


def _pair_prepared(experimental: pd.DataFrame, a: str, b: str, participants: pd.Series
                   ) -> tuple[pd.DataFrame, pd.DataFrame]:
    """:func:`pair_runs` on runs already prepared (:func:`_prepared`, once for every contrast);
    ``participants`` are the study's (practice blocks included: one without experimental
    runs still has its missing blocks listed)."""
    contrast = f"{a}-{b}"
    pair_rows, excluded = [], []
    for participant in sorted(participants.astype(str).unique()):
        mine = experimental[(experimental["participant"].astype(str) == participant)
                            & experimental["condition"].isin((a, b))]
        for run in mine[~mine["analyzable"]].itertuples():
            excluded.append(_exclusion(contrast, participant, run.session, run.run, run.condition, run.reason))
        good = mine[mine["analyzable"]]
        for condition in (a, b):
            if not (mine["condition"] == condition).any():
                excluded.append(_exclusion(contrast, participant, np.nan, np.nan, condition, "missing block"))
        unknown = good[good["lights"] == ""]
        good = good[good["lights"] != ""]
        left = list(unknown.itertuples())
        for lights in sorted(good["lights"].unique()):
            on = good[good["lights"] == lights]
            pairs, a_left, b_left = _match(on[on["condition"] == a], on[on["condition"] == b])
            left += a_left + b_left
            pair_rows += [{"contrast": contrast, "participant": participant, "scenario": ra.scenario,
                           "seed": int(ra.seed), "mpg_a": ra.mpg, "mpg_b": rb.mpg, "difference_mpg": ra.mpg - rb.mpg,
                           "session_a": ra.session, "run_a": ra.run, "session_b": rb.session, "run_b": rb.run,
                           "distance_a_m": ra.distance_m, "distance_b_m": rb.distance_m,
                           "travel_time_a_s": ra.travel_time_s, "travel_time_b_s": rb.travel_time_s}
                          for ra, rb in pairs]
        for run in sorted(left, key=lambda r: (r.session, r.run)):
            other = b if run.condition == a else a
            partners = good[good["condition"] == other]
            if not len(partners) and not (unknown["condition"] == other).any():
                reason = f"missing block (no analyzable {other} run)"
            elif not run.lights:
                reason = "no lights recorded (scenario, seed): never paired"
            elif not len(partners):
                count = int((unknown["condition"] == other).sum())
                reason = (f"its {other} run has no lights recorded (scenario, seed): never paired" if count == 1 else
                          f"its {count} {other} runs have no lights recorded (scenario, seed): never paired")
            elif not (partners["lights"] == run.lights).any():
                reason = f"different lights (scenario {run.scenario}, seed {int(run.seed)})"
            else:
                reason = f"repeated block (every analyzable {other} run on these lights is paired)"
            excluded.append(_exclusion(contrast, participant, run.session, run.run, run.condition, reason))
    return _pairs_frame(pair_rows), _exclusions_frame(excluded)


def _integers(frame: pd.DataFrame, columns) -> pd.DataFrame:
    for column in columns:
        frame[column] = _number(frame[column]).astype("Int64")
    return frame


def _pairs_frame(rows: list[dict]) -> pd.DataFrame:
    return _integers(_frame(rows, PAIR_COLUMNS), ("seed", "session_a", "run_a", "session_b", "run_b"))


def _exclusions_frame(rows: list[dict]) -> pd.DataFrame:
    return _integers(_frame(rows, EXCLUSION_COLUMNS), ("session", "run"))


def _per_participant(pairs: pd.DataFrame) -> pd.DataFrame:
    return pairs.groupby("participant", sort=True).agg(
        mpg_a=("mpg_a", "mean"), mpg_b=("mpg_b", "mean"), difference_mpg=("difference_mpg", "mean"),
        n_pairs=("difference_mpg", "size"))


def _differences(means: pd.DataFrame, a: str, b: str) -> pd.DataFrame:
    rows = [{"contrast": f"{a}-{b}", "condition_a": a, "condition_b": b, "participant": participant,
             "n_pairs": int(row.n_pairs), "difference_mpg": float(row.difference_mpg)}
            for participant, row in means.iterrows()]
    return _integers(_frame(rows, DIFFERENCE_COLUMNS), ("n_pairs",))


def _contrast_rows(runs: pd.DataFrame, pairs: pd.DataFrame, a: str, b: str
                   ) -> tuple[list[dict], pd.DataFrame, tuple[str, ...]]:
    """The rows of ``contrasts`` for ``a``-``b`` (one per method), the participants'
    differences and the model's warnings."""
    contrast = f"{a}-{b}"
    of_both = runs[runs["condition"].isin((a, b))]
    paired_out = len(of_both) - 2 * len(pairs)
    means = _per_participant(pairs)
    several = int((means["n_pairs"] > 1).sum())
    averaged = ("" if not several else "the difference of 1 participant is a mean of several pairs" if several == 1
                else f"the differences of {several} participants are means of several pairs")
    rows = []
    distance, time, unequal = like_with_like(pairs, a, b)

    def row(method, value, low, high, n, p, n_excluded, note, formula=""):
        rows.append({"contrast": contrast, "estimate_mpg": value, "ci_low": low, "ci_high": high, "method": method,
                     "n_participants": n, "p_value": p, "n_excluded": n_excluded,
                     "note": "; ".join(filter(None, [note, unequal])), "condition_a": a, "condition_b": b,
                     "formula": formula, "fuel_model": "eq2", "distance_diff_m": distance,
                     "travel_time_diff_s": time})

    n = len(means)
    for method, estimator in (("paired-t", paired_difference), ("bootstrap-bca", bootstrap_paired_difference)):
        if n < 2:
            row(method, np.nan, np.nan, np.nan, n, np.nan, paired_out, "; ".join(
                filter(None, ["fewer than 2 pairs" if n else "no pairs", averaged])))
            continue
        if method == "bootstrap-bca" and n < MIN_BOOTSTRAP_PARTICIPANTS:
            row(method, float(means["difference_mpg"].mean()), np.nan, np.nan, n, np.nan, paired_out, "; ".join(
                filter(None, [f"fewer than {MIN_BOOTSTRAP_PARTICIPANTS} participants for a bootstrap", averaged])))
            continue
        estimate = estimator(means["mpg_a"].to_numpy(), means["mpg_b"].to_numpy(), LEVEL)
        row(method, estimate.value, estimate.low, estimate.high, n, estimate.p_value, paired_out,
            "; ".join(filter(None, [estimate.undefined, averaged])))
    fit, both, unused = contrast_model(runs, a, b)
    row("mixed-model", fit.estimate, fit.low, fit.high, both, fit.p_value, unused, fit.note, fit.formula)
    return rows, _differences(means, a, b), tuple(f"mixed model {contrast}: {w}" for w in fit.warnings)


def like_with_like(pairs: pd.DataFrame, a: str, b: str) -> tuple[float, float, str]:
    """The paired mean difference in distance (m) and in time driven (s), A - B, and a note
    when either differs by more than :data:`UNEQUAL_SHARE` of B's (empty otherwise)."""
    distance = _nanmean(pairs["distance_a_m"] - pairs["distance_b_m"]) if len(pairs) else np.nan
    time = _nanmean(pairs["travel_time_a_s"] - pairs["travel_time_b_s"]) if len(pairs) else np.nan
    notes = []
    for what, diff, base, unit in (("drove", distance, _nanmean(pairs["distance_b_m"]) if len(pairs) else np.nan, "m"),
                                   ("took", time, _nanmean(pairs["travel_time_b_s"]) if len(pairs) else np.nan, "s")):
        if np.isfinite(diff) and np.isfinite(base) and base > 0 and abs(diff) > UNEQUAL_SHARE * base:
            notes.append(f"{a} {what} {abs(diff):.0f} {unit} ({100 * abs(diff) / base:.1f}%) "
                         f"{'more' if diff > 0 else 'less'} than {b}")
    return distance, time, ("unequal driving: " + " and ".join(notes)) if notes else ""


def _mean_interval(values) -> tuple[float, float, float]:
    """Mean and its 95% t interval (:func:`scipy.stats.t.interval` with the standard error)."""
    values = np.asarray(values, dtype=float)
    values = values[np.isfinite(values)]
    if not values.size:
        return np.nan, np.nan, np.nan
    mean = float(values.mean())
    if values.size < 2:
        return mean, np.nan, np.nan
    sem = float(stats.sem(values))
    if sem == 0:
        return mean, mean, mean
    low, high = stats.t.interval(LEVEL, values.size - 1, loc=mean, scale=sem)
    return mean, float(low), float(high)


def _nanmean(values) -> float:
    values = np.asarray(values, dtype=float)
    return float(np.mean(values[np.isfinite(values)])) if np.isfinite(values).any() else np.nan


def _participants_means(runs: pd.DataFrame, columns) -> pd.DataFrame:
    """Each participant's mean of ``columns`` over ``runs`` (NaN skipped)."""
    return runs.groupby("participant", sort=True)[list(columns)].mean()


def _conditions(runs: pd.DataFrame) -> pd.DataFrame:
    """Per condition, means of the participants' means over their analyzable runs."""
    rows = []
    for condition in ordered_conditions(runs["condition"].dropna().astype(str)):
        of = runs[(runs["condition"] == condition) & runs["analyzable"]]
        means = _participants_means(of, ("mpg", "rms_error_mps2", "saturated_share"))
        mean, low, high = _mean_interval(means["mpg"])
        rows.append({"condition": condition, "n_runs": len(of), "n_participants": len(means),
                     "mean_mpg": mean, "ci_low": low, "ci_high": high,
                     "sd_mpg": float(means["mpg"].std(ddof=1)) if len(means) > 1 else np.nan,
                     "mean_rms_error_mps2": _nanmean(means["rms_error_mps2"]),
                     "mean_saturated_share": _nanmean(means["saturated_share"])})
    return _frame(rows, CONDITION_COLUMNS)


def _order(runs: pd.DataFrame) -> tuple[pd.DataFrame, tuple[str, ...]]:
    """The block-position effect (:func:`study.analysis.models.order_model`) as a table."""
    fit, n = order_model(runs)
    order = _frame([{"term": "position", "estimate_mpg": fit.estimate, "ci_low": fit.low, "ci_high": fit.high,
                     "p_value": fit.p_value, "method": "mixed-model", "n_participants": n, "note": fit.note}],
                   ORDER_COLUMNS)
    return order, tuple(f"mixed model position (order effect): {w}" for w in fit.warnings)


def _positions(runs: pd.DataFrame) -> pd.DataFrame:
    """Per block position, means of the participants' means over their analyzable runs there."""
    rows = []
    data = runs[runs["analyzable"] & np.isfinite(runs["position"])]
    for position, of in data.groupby("position", sort=True):
        means = _participants_means(of, ("mpg", "q_max_row_change"))
        mean, low, high = _mean_interval(means["mpg"])
        rows.append({"position": int(position), "n_runs": len(of), "n_participants": len(means), "mean_mpg": mean,
                     "ci_low": low, "ci_high": high, "mean_q_max_row_change": _nanmean(means["q_max_row_change"])})
    return _frame(rows, POSITION_COLUMNS)


def _groups(runs: pd.DataFrame, expected_groups: int | None) -> tuple[pd.DataFrame, dict]:
    """Participants per counterbalancing group (those with analyzable runs) and a one-way ANOVA
    of their mean mpg across groups (:func:`scipy.stats.f_oneway`)."""
    data = runs[runs["analyzable"] & np.isfinite(runs["group"])]
    by_participant = data.groupby("participant").agg(group=("group", lambda g: g.mode().iloc[0]),
                                                      mpg=("mpg", "mean"))
    rows = [{"group": int(group), "n_participants": len(of), "mean_mpg": float(of["mpg"].mean())}
            for group, of in by_participant.groupby("group", sort=True)]
    groups = _frame(rows, GROUP_COLUMNS)
    counts = groups["n_participants"].tolist()
    # every group present equally full, and as many present as the protocol has (a fixed order's one group
    # of a protocol with several, or fewer groups than it has, is unbalanced)
    balanced = bool(counts) and len(set(counts)) == 1 and expected_groups in (None, len(counts))
    test = {"method": "one-way ANOVA", "statistic": np.nan, "p_value": np.nan, "n_groups": len(counts),
            "balanced": balanced, "expected_groups": expected_groups, "note": ""}
    if sum(c >= 2 for c in counts) < 2:
        test["note"] = "fewer than 2 groups with 2 or more participants"
    else:
        with np.errstate(all="ignore"), warnings.catch_warnings():
            warnings.simplefilter("ignore")  # participants' means equal within every group: F is not finite
            result = stats.f_oneway(*(of["mpg"].to_numpy() for _, of in by_participant.groupby("group")))
        test["statistic"], test["p_value"] = float(result.statistic), float(result.pvalue)
        if not np.isfinite(test["statistic"]):
            test["note"] = "F is not finite (participants' means do not vary within groups)"
    if not counts:
        test["note"] = "no counterbalancing group recorded for any analyzable run"
    return groups, test


def _few_steps(runs: pd.DataFrame) -> pd.DataFrame:
    few = runs[(runs["status"] == "complete") & np.isfinite(runs["steps"]) & (runs["steps"] < MIN_RUN_STEPS)]
    few = few[list(FEW_STEPS_COLUMNS)].reset_index(drop=True)
    for column in ("session", "run", "steps"):
        few[column] = few[column].astype("Int64")
    return few


def _model_contrasts(source: pd.DataFrame, contrasts, model: str, power_effect_mpg: float | None) -> pd.DataFrame:
    """The contrasts' rows with mpg under ``model`` (``mpg_<model>`` of the runs), their power from that
    model's differences; empty when no run has that model's mpg."""
    column = f"mpg_{model}"
    if column not in source or not np.isfinite(_number(source[column])).any():
        return _frame([], CONTRAST_TABLE_COLUMNS)
    runs = _prepared(source.assign(mpg=source[column]))
    rows, differences = [], []
    for a, b in contrasts:
        contrast_pairs, _ = _pair_prepared(runs, a, b, source["participant"])
        contrast_rows, contrast_differences, _ = _contrast_rows(runs, contrast_pairs, a, b)
        rows += contrast_rows
        differences.append(contrast_differences)
    frame = with_power(_frame(rows, CONTRAST_TABLE_COLUMNS), pd.concat(differences, ignore_index=True),
                       power_effect_mpg)
    return frame.assign(fuel_model=model)


def _analyzable(source: pd.DataFrame, runs: pd.DataFrame) -> pd.DataFrame:
    """The analyzable runs of ``runs`` as they were read (``source``'s values, :data:`RUN_COLUMNS`)."""
    chosen = runs.index[runs["analyzable"]]
    return source.reindex(columns=list(RUN_COLUMNS)).loc[chosen].reset_index(drop=True)


def analyze_study(study: StudyRuns, contrasts=DEFAULT_CONTRASTS, expected_groups: int | None = None,
                  power_effect_mpg: float | None = None) -> StudyAnalysis:
    """Every table of the analysis of ``study`` (see :class:`StudyAnalysis`; docs/design.md §12.2).

    Parameters
    ----------
    study : StudyRuns
        The runs read (:func:`study.analysis.runs.read_study`).
    contrasts : sequence of (str, str)
        The contrasts A-B, each once; a condition without runs gives undefined rows.
    expected_groups : int, optional
        The protocol's number of counterbalancing groups (:meth:`Protocol.groups`): the
        groups are balanced only if that many are present, each with as many
        participants. By default ``study.protocol_groups`` (the protocol the runs name,
        when it loads); when that is unknown too, balance means equal counts in the groups
        present.
    power_effect_mpg : float, optional
        An effect to size the study for (``contrasts`` gains ``n_needed_80_at_effect``,
        :mod:`study.analysis.power`).

    Returns
    -------
    StudyAnalysis
    """
    if expected_groups is None:
        expected_groups = study.protocol_groups
    source = study.runs.reset_index(drop=True)
    runs = _prepared(source)
    contrasts = list(dict.fromkeys(tuple(c) for c in contrasts))
    rows, differences, pairs, exclusions, notes = [], [], [], [], []
    for a, b in contrasts:
        contrast_pairs, contrast_exclusions = _pair_prepared(runs, a, b, source["participant"])
        contrast_rows, contrast_differences, contrast_notes = _contrast_rows(runs, contrast_pairs, a, b)
        rows += contrast_rows
        notes += contrast_notes
        differences.append(contrast_differences)
        pairs.append(contrast_pairs)
        exclusions.append(contrast_exclusions)
    by_model = [_model_contrasts(source, contrasts, model, power_effect_mpg) for model in FUEL_MODELS[1:]]
    order, order_notes = _order(runs)
    groups, group_test = _groups(runs, expected_groups)
    differences = (pd.concat(differences, ignore_index=True) if differences
                   else _integers(_frame([], DIFFERENCE_COLUMNS), ("n_pairs",)))
    table = mpg_rows(with_power(_frame(rows, CONTRAST_TABLE_COLUMNS), differences, power_effect_mpg))
    scales = analyze_scales(study.scales, runs, contrasts, ordered_conditions(source["condition"].dropna().astype(str)),
                            table.columns)
    return StudyAnalysis(
        study=study, analyzable=_analyzable(source, runs), conditions=_conditions(runs), contrasts=table,
        model_contrasts=mpg_rows(pd.concat(by_model, ignore_index=True) if any(len(f) for f in by_model)
                                 else _frame([], CONTRAST_TABLE_COLUMNS)), scales=scales,
        differences=differences,
        pairs=pd.concat(pairs, ignore_index=True) if pairs else _pairs_frame([]),
        exclusions=pd.concat(exclusions, ignore_index=True) if exclusions else _exclusions_frame([]),
        order=order, positions=_positions(runs), groups=groups, group_test=group_test, few_steps=_few_steps(runs),
        model_notes=tuple(dict.fromkeys(notes + list(order_notes))))
