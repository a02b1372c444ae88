"""``report.md`` of a lab study's analysis (docs/design.md §12.3).

Every sentence is computed from the tables of a :class:`StudyAnalysis`: the verdict
word of a contrast from its interval, the direction of an order effect from its sign,
the weaknesses from the checks of :mod:`study.analysis.checks` (the runs' statuses, the
groups' sizes, a fixed order, the exclusions and the model fits' warnings). Where a check
finds nothing, the report says so with the numbers it checked. The tables follow, with
every number the sentences quote; NaN is ``n/a``. A study with questionnaires has a
section on them (:func:`scale_lines`): how personalised advice was rated against passive
on each measure, in words from the sign of its paired t interval and whether it excludes 0.
"""

import os
from pathlib import Path

import numpy as np
import pandas as pd

from study.analysis import figures as analysis_figures
from study.analysis.checks import (Check, all_checks, count, estimate_of, interval, number, plain, plural, signed, text,
                                   three, weaknesses)
from study.analysis.figures import q_hat_participants
from study.analysis.fuel_model_report import model_lines
from study.analysis.power import ALPHA, AT_EFFECT_COLUMN, POWER
from study.analysis.results import MIN_RUN_STEPS, StudyAnalysis, ordered_conditions
from study.statistics import Estimate, ranked, verdict

PHRASES = {"none": "no advice", "passive": "passive advice", "personalised": "personalised advice",
           "paper-smpc": "SMPC advice on the paper's profile"}
VERDICTS = {"higher": "the interval lies above 0 (a gain)", "lower": "the interval lies below 0 (a loss)",
            "not significant": "the interval includes 0 (no change can be told from these participants)",
            "equal on every seed": "every participant's difference is 0"}
ANALYZABLE = "analyzable runs (complete, not recovered, experimental, with an mpg)"
SCALE_WORDS = {"van-der-laan-usefulness": ("the Van der Laan usefulness scale", "more useful", "less useful"),
               "van-der-laan-satisfying": ("the Van der Laan satisfying scale", "more satisfying", "less satisfying"),
               "nasa-rtlx": ("the raw NASA-TLX", "as giving more workload", "as giving less workload")}
"""Measure -> the scale as a sentence names it, and what a higher and a lower score of A than B is called
(a higher raw TLX is more workload)."""
RATED = ("personalised", "passive")
"""The contrast the report puts in words for each questionnaire measure."""


def table(frame: pd.DataFrame, formats: dict) -> list[str]:
    """A markdown table of ``frame``'s columns named in ``formats`` (column -> cell function)."""
    columns = [c for c in formats if c in frame.columns]
    if frame.empty or not columns:
        return ["(none)"]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(formats[c](row[c]) for c in columns) + " |")
    return lines


def phrase(condition: str) -> str:
    return PHRASES.get(condition, f"condition {condition}")


def capital(words: str) -> str:
    return words[:1].upper() + words[1:]


def participant_differences(analysis: StudyAnalysis, contrast: str) -> pd.Series:
    """Each paired participant's mean difference (A - B) in a contrast (``analysis.differences``)."""
    d = analysis.differences
    mine = d[d["contrast"] == contrast] if not d.empty else d
    return pd.Series(pd.to_numeric(mine["difference_mpg"], errors="coerce").to_numpy(dtype=float),
                     index=mine["participant"].astype(str).to_numpy(), dtype=float) if len(mine) else \
        pd.Series(dtype=float)


def pair_summary(analysis: StudyAnalysis, contrasts: list[str]) -> pd.DataFrame:
    """Per contrast: pairs, participants paired, and how many of them gained, lost or stayed equal."""
    rows = []
    for name in contrasts:
        d = participant_differences(analysis, name).dropna()
        mine = analysis.differences[analysis.differences["contrast"] == name] if not analysis.differences.empty \
            else analysis.differences
        rows.append({"contrast": name, "pairs": int(pd.to_numeric(mine["n_pairs"]).sum()) if len(mine) else 0,
                     "participants": len(d), "improved": int((d > 0).sum()), "worsened": int((d < 0).sum()),
                     "same": int((d == 0).sum()), "mean_difference_mpg": d.mean() if len(d) else np.nan})
    return pd.DataFrame(rows)


def contrast_names(analysis: StudyAnalysis) -> list[str]:
    return list(dict.fromkeys(analysis.contrasts["contrast"].astype(str))) if not analysis.contrasts.empty else []


def method_row(analysis: StudyAnalysis, contrast: str, method: str):
    rows = analysis.contrasts[(analysis.contrasts["contrast"] == contrast) & (analysis.contrasts["method"] == method)]
    return None if rows.empty else rows.iloc[0]


def sides(analysis: StudyAnalysis, contrast: str) -> tuple[str, str]:
    """(A, B) of a contrast: its rows' ``condition_a`` and ``condition_b``."""
    row = analysis.contrasts[analysis.contrasts["contrast"] == contrast].iloc[0]
    return str(row["condition_a"]), str(row["condition_b"])


def _why(e: Estimate) -> str:
    return e.undefined or "no reason recorded"


def paired_t_line(t: Estimate | None, name: str, a: str, b: str) -> str:
    if t is None:
        return f"{name}: no paired t estimate was computed."
    if not t.has_value:
        return f"{capital(phrase(a))} against {phrase(b)}: the paired t estimate is undefined ({_why(t)})."
    said = f"{capital(phrase(a))} changed fuel economy by {signed(t.value)} mpg against {phrase(b)}"
    if not t.has_interval:
        return f"{said} ({plural(t.n, 'participant')}), without an interval ({_why(t)})."
    return f"{said} (paired t 95% interval {interval(t)}, {plural(t.n, 'participant')}): {VERDICTS[verdict(t)]}."


def bootstrap_line(boot: Estimate, t: Estimate | None) -> str:
    if not boot.has_value:
        return f"The BCa bootstrap gives no estimate ({_why(boot)})."
    if not boot.has_interval:
        return f"The BCa bootstrap gives {signed(boot.value)} mpg with no bootstrap interval ({_why(boot)})."
    with_t = t is not None and t.has_interval
    if with_t and verdict(boot) == verdict(t):
        return (f"The BCa bootstrap interval is {interval(boot)} ({plural(boot.n, 'participant')}): the same verdict "
                "as the t interval.")
    return (f"The BCa bootstrap interval is {interval(boot)} ({plural(boot.n, 'participant')}): "
            f"{VERDICTS[verdict(boot)]}" + (", unlike the t interval." if with_t else "."))


def mixed_line(row, t: Estimate | None) -> str:
    mixed, formula = estimate_of(row), row.get("formula", "")
    model = (f"The mixed model `{formula}` with a random intercept per participant"
             if isinstance(formula, str) and formula.strip() else "The mixed model")
    if not mixed.has_value:
        return f"{model} gives no estimate ({_why(mixed)})."
    where = ""
    if t is not None and t.has_interval:
        where = f", {'inside' if t.low <= mixed.value <= t.high else 'outside'} the paired t interval"
    if not mixed.has_interval:
        return f"{model} estimates {signed(mixed.value)} mpg (no interval: {_why(mixed)}){where}."
    return (f"{model} estimates {signed(mixed.value)} mpg (95% interval {interval(mixed)}, "
            f"{plural(mixed.n, 'participant')}){where}; "
            f"{VERDICTS[verdict(mixed)].replace('the interval', 'its interval', 1)}.")


def contrast_lines(analysis: StudyAnalysis, name: str) -> list[str]:
    """What one contrast's paired t, bootstrap and mixed-model rows and its participants' differences say."""
    a, b = sides(analysis, name)
    t_row = method_row(analysis, name, "paired-t")
    t = estimate_of(t_row) if t_row is not None else None
    lines = [paired_t_line(t, name, a, b)]
    boot_row = method_row(analysis, name, "bootstrap-bca")
    if boot_row is not None:
        lines.append(bootstrap_line(estimate_of(boot_row), t))
    mixed_row = method_row(analysis, name, "mixed-model")
    if mixed_row is not None:
        lines.append(mixed_line(mixed_row, t))
    d = participant_differences(analysis, name).dropna()
    if len(d):
        lines.append(f"For whom: of the {len(d)} participants paired, {int((d > 0).sum())} drove more mpg under "
                     f"{a} than under {b}, {int((d < 0).sum())} less and {int((d == 0).sum())} the same.")
    else:
        lines.append(f"For whom: no participant was paired for {name}.")
    return lines


def scale_line(analysis: StudyAnalysis, measure: str, a: str = RATED[0], b: str = RATED[1]) -> str | None:
    """How ``a`` was rated against ``b`` on ``measure``: its paired t estimate and interval (the
    direction word from their sign), the Wilcoxon p, the participants and the power; None when
    either condition has no answer of it."""
    scales = analysis.scales
    answered = set(scales.scores.loc[scales.scores["measure"] == measure, "condition"])
    rows = scales.contrasts[(scales.contrasts["measure"] == measure) & (scales.contrasts["contrast"] == f"{a}-{b}")]
    t_rows, w_rows = rows[rows["method"] == "paired-t"], rows[rows["method"] == "wilcoxon"]
    if not {a, b} <= answered or t_rows.empty:
        return None
    t_row = t_rows.iloc[0]
    t, scale = estimate_of(t_row), SCALE_WORDS.get(measure, (f"the {measure} scale", "higher", "lower"))
    if not t.has_interval:
        return f"{capital(phrase(a))} and {phrase(b)} cannot be compared on {scale[0]}: {_why(t)}."
    p = w_rows.iloc[0]["p_value"] if len(w_rows) else np.nan
    test = (f"Wilcoxon p = {three(p)}" if pd.notna(p) else
            f"no Wilcoxon test ({str(w_rows.iloc[0]['note']).split('; ')[0] if len(w_rows) else 'not computed'})")
    said = (f"{signed(t.value)} points on {scale[0]} [95% CI {signed(t.low)}, {signed(t.high)}], {test}, "
            f"over {plural(t.n, 'participant')}")
    mde = t_row.get("mde_mpg_80", np.nan)
    if t.excludes_zero():
        power = f" (power {POWER:.0%} to detect {plain(mde)} points)" if pd.notna(mde) else ""
        rated = scale[1] if t.value > 0 else scale[2]
        return f"{capital(phrase(a))} was rated {rated} than {phrase(b)}: {said}{power}."
    power = (f" (the study could detect {plain(mde)} points with {POWER:.0%} power)" if pd.notna(mde)
             else " (no power could be computed)")
    return f"{capital(phrase(a))} was not rated differently from {phrase(b)}: {said}{power}."


def scale_lines(analysis: StudyAnalysis) -> list[str]:
    """One bullet per questionnaire measure that both conditions of :data:`RATED` were answered on."""
    return [f"- {line}" for line in (scale_line(analysis, m) for m in analysis.scales.measures) if line]


def in_condition_order(frame: pd.DataFrame) -> pd.DataFrame:
    """The conditions table's rows in the protocol's order of conditions."""
    if frame.empty or "condition" not in frame.columns:
        return frame
    rank = {c: i for i, c in enumerate(ordered_conditions(frame["condition"].dropna().astype(str)))}
    return frame.iloc[np.argsort([rank.get(str(c), len(rank)) for c in frame["condition"]], kind="stable")]


def condition_line(analysis: StudyAnalysis) -> str | None:
    """Each condition's mean mpg over the analyzable runs, with its interval, and their ranking."""
    rows = in_condition_order(analysis.conditions)
    if rows.empty:
        return None
    parts, means = [], {}
    for _, r in rows.iterrows():
        n = int(r["n_participants"]) if pd.notna(r["n_participants"]) else 0
        if pd.isna(r["mean_mpg"]):
            parts.append(f"{r['condition']} no analyzable run")
            continue
        means[str(r["condition"])] = float(r["mean_mpg"])
        bounds = (f" [{plain(r['ci_low'])}, {plain(r['ci_high'])}]" if pd.notna(r["ci_low"]) and pd.notna(r["ci_high"])
                  else " (no interval)")
        parts.append(f"{r['condition']} {plain(r['mean_mpg'])}{bounds} ({plural(n, 'participant')})")
    return (f"Mean mpg over the participants' {ANALYZABLE}, each participant's runs of a condition averaged "
            "first (95% t interval over participants): " + "; ".join(parts)
            + (f"; ranked {ranked(means)}." if len(means) > 1 else "."))


def conclusions(analysis: StudyAnalysis) -> list[str]:
    """Every conclusion the numbers support: markdown bullets, one per contrast with one sub-bullet per sentence
    (the order effect is among the checks of :mod:`study.analysis.checks`)."""
    lines = [f"- {line}" for line in [condition_line(analysis)] if line]
    for name in contrast_names(analysis):
        lines += [f"- {name}:"] + [f"  - {line}" for line in contrast_lines(analysis, name)]
    return lines or ["- No condition or contrast was computed."]


def power_lines(analysis: StudyAnalysis, effect_mpg: float | None = None) -> list[str]:
    """What each contrast could detect at 80% power, how many participants its observed
    difference needs, whether the study had them, and what ``effect_mpg`` would need (from
    ``contrasts``' power columns)."""
    lines = []
    for name in contrast_names(analysis):
        row = method_row(analysis, name, "paired-t")
        if row is None or pd.isna(row.get("mde_mpg_80", np.nan)):
            lines.append(f"- {name}: no power can be computed (fewer than 2 participants' differences, "
                         "or none that differ).")
            continue
        n, estimate = int(row["n_participants"]), row["estimate_mpg"]
        line = (f"- {name}: with {n} participants, the study had {POWER:.0%} power to detect a difference of "
                f"{plain(row['mde_mpg_80'])} mpg (two-sided paired t, alpha {ALPHA:.2f}).")
        if pd.isna(row.get("n_needed_80", np.nan)):
            line += f" Its observed difference, {signed(estimate)} mpg, is too small for any study to detect."
        else:
            needed = int(row["n_needed_80"])
            line += (f" Its observed difference, {signed(estimate)} mpg, would need {needed} participants for "
                     f"{POWER:.0%} power: the study was {'' if n >= needed else 'not '}powered for it.")
        if effect_mpg is not None and AT_EFFECT_COLUMN in analysis.contrasts and not pd.isna(row[AT_EFFECT_COLUMN]):
            line += f" A difference of {effect_mpg:g} mpg would need {int(row[AT_EFFECT_COLUMN])} participants."
        lines.append(line)
    return lines or ["- No contrast was computed."]


def _positions(numbers: list[int]) -> str:
    return f"position{'s' * (len(numbers) != 1)} {', '.join(map(str, numbers))}"


def convergence_line(analysis: StudyAnalysis) -> str:
    """Whether the estimator's mean largest row change of Q-hat falls over the experimental blocks,
    on the values as the positions table prints them (3 decimals)."""
    p = analysis.positions
    if p.empty or "mean_q_max_row_change" not in p.columns:
        return "No block position has a Q-hat change."
    position = pd.to_numeric(p["position"], errors="coerce")
    rows = p[position >= 1]
    printed = dict(sorted((int(q), three(v)) for q, v in zip(position[position >= 1], rows["mean_q_max_row_change"])))
    valued = [q for q, v in printed.items() if v != "n/a"]
    missing = [q for q in range(1, max(printed, default=0) + 1) if printed.get(q, "n/a") == "n/a"]
    none = f" ({_positions(missing)} {'has' if len(missing) == 1 else 'have'} no Q-hat change)" if missing else ""
    if len(valued) < 2:
        return (f"Fewer than two experimental block positions have a Q-hat change{none}: whether it falls cannot be "
                "told.")
    first, last = valued[0], valued[-1]
    values = [float(printed[q]) for q in valued]
    span = f"from {printed[first]} at position {first} to {printed[last]} at position {last}"
    said = "The estimator's mean largest row change of Q-hat"
    if len(set(values)) == 1:
        return f"{said} stays at {printed[first]} from position {first} to {last}{none}."
    falls = all(later < earlier for earlier, later in zip(values, values[1:]))
    if falls and valued == list(range(first, last + 1)) and not missing:
        return f"{said} falls at every block, {span}: it settles."
    if falls:
        return f"{said} falls {span} at each of {_positions(valued)}{none}."
    if values[-1] < values[0]:
        return f"{said} falls {span}, but not at every block{none}."
    return f"{said} does not fall over the blocks: {span}{none}."


def figure_lines(analysis: StudyAnalysis, figures: list[Path], out) -> list[str]:
    def link(path: Path) -> str:
        path = Path(path)
        return (os.path.relpath(path, out) if out is not None else str(path)).replace(os.sep, "/")
    lines, q_hats = [], []
    for path in figures:
        if Path(path).parent.name == "q_hat":
            q_hats.append(f"[{Path(path).stem}]({link(path)})")
        else:
            lines += [f"![{Path(path).stem.replace('_', ' ')}]({link(path)})", ""]
    drawn, having = q_hat_participants(analysis)
    if having:
        lines.append(f"Q-hat before each participant's first experimental block and after their last complete run, "
                     f"for {len(q_hats)} of the {having} participants with a Q-hat"
                     + (f" (at most {analysis_figures.MAX_PARTICIPANT_FIGURES} are drawn)"
                        if having > len(drawn) else "")
                     + (": " + ", ".join(q_hats) + "." if q_hats else "."))
    return lines or ["(none)"]


RUN_TABLE = {"participant": text, "session": count, "run": count, "block": text, "condition": text, "group": text,
             "position": count, "scenario": text, "seed": count, "status": text, "recovered": text, "steps": count,
             "distance_m": lambda x: number(x, 0), "mpg": plain, "rms_error_mps2": three, "q_max_row_change": three}
CONDITION_TABLE = {"condition": text, "n_runs": count, "n_participants": count, "mean_mpg": plain, "ci_low": plain,
                   "ci_high": plain, "sd_mpg": plain, "mean_rms_error_mps2": three, "mean_saturated_share": three}
CONTRAST_TABLE = {"contrast": text, "method": text, "estimate_mpg": signed, "ci_low": signed, "ci_high": signed,
                  "n_participants": count, "p_value": three, "n_excluded": count, "mde_mpg_80": plain,
                  "n_needed_80": count, AT_EFFECT_COLUMN: count, "note": text}
PAIR_SUMMARY = {"contrast": text, "pairs": count, "participants": count, "improved": count, "worsened": count,
                "same": count, "mean_difference_mpg": signed}
PAIR_TABLE = {"contrast": text, "participant": text, "scenario": text, "seed": count, "mpg_a": plain, "mpg_b": plain,
              "difference_mpg": signed}
EXCLUSION_TABLE = {"contrast": text, "participant": text, "session": count, "run": count, "condition": text,
                   "reason": text}
ORDER_TABLE = {"term": text, "method": text, "estimate_mpg": signed, "ci_low": signed, "ci_high": signed,
               "p_value": three, "n_participants": count, "note": text}
POSITION_TABLE = {"position": count, "n_runs": count, "n_participants": count, "mean_mpg": plain, "ci_low": plain,
                  "ci_high": plain, "mean_q_max_row_change": three}
GROUP_TABLE = {"group": text, "n_participants": count, "mean_mpg": plain}
SCALE_CONDITION_TABLE = {"measure": text, "condition": text, "n_runs": count, "n_participants": count, "mean": plain,
                         "ci_low": plain, "ci_high": plain, "sd": plain}
SCALE_CONTRAST_TABLE = {"measure": text, "contrast": text, "method": text, "estimate": signed, "ci_low": signed,
                        "ci_high": signed, "n_participants": count, "p_value": three, "n_excluded": count,
                        "mde_80": plain, "n_needed_80": count, "note": text}
FEW_STEPS_TABLE = {"participant": text, "session": count, "run": count, "condition": text, "steps": count}


def build_report(analysis: StudyAnalysis, figures: list[Path], meta: dict, found: list[Check] | None = None) -> str:
    """The markdown report of a study's analysis (docs/design.md §12.3).

    Parameters
    ----------
    analysis : StudyAnalysis
        The analysis; every sentence is computed from it.
    figures : list of Path
        The figures drawn (:func:`study.analysis.figures.draw_figures`), linked relative to
        ``meta["out"]`` (the report's folder; both absolute or both relative to the working
        folder) when given, else as given.
    meta : dict
        ``root``, ``software_version``, ``command``, optional ``out``.
    found : list of Check, optional
        The checks of :func:`study.analysis.checks.all_checks` on ``analysis``, when the
        caller has them already (they are run if None).

    Returns
    -------
    str
        The report, in markdown.
    """
    runs = analysis.study.runs
    names = contrast_names(analysis)
    n_participants = runs["participant"].nunique() if not runs.empty else 0
    statuses = runs["status"].value_counts() if not runs.empty else pd.Series(dtype=int)
    lines = ["# driverloop analysis of a lab study", "",
             f"- recordings: {meta.get('root', analysis.study.root)}",
             f"- driverloop {meta.get('software_version', 'n/a')}",
             f"- command: `{meta.get('command', 'n/a')}`",
             f"- runs read: {len(runs)} of {n_participants} participant{'s' * (n_participants != 1)} ("
             + (", ".join(f"{n} {s}" for s, n in statuses.items()) or "none") + ")",
             f"- contrasts: {', '.join(names) or 'none'}", "",
             "## Conclusions", ""]
    lines += conclusions(analysis)
    if analysis.scales.measures:
        lines += ["", "## Questionnaires", "",
                  "Each participant's score under a condition is the mean over their answered experimental runs; "
                  "the contrasts pair the participants' scores (paired t, and Wilcoxon's signed-rank test), in each "
                  "scale's points.", ""] + scale_lines(analysis)
        lines += ["", "### Scores by condition", ""] + table(analysis.scales.conditions, SCALE_CONDITION_TABLE)
        lines += ["", "### Questionnaire contrasts", ""] + table(analysis.scales.contrasts, SCALE_CONTRAST_TABLE)
    found = all_checks(analysis) if found is None else found
    lines += ["", "## Power", ""] + power_lines(analysis, meta.get("power_effect_mpg"))
    lines += ["", "## Under each fuel model", ""] + model_lines(analysis)
    lines += ["", "## What weakens the result", ""]
    lines += [f"- {said}" for said in weaknesses(analysis, found)] or ["- No check found a weakness."]
    lines += ["", "Checked without a finding:", ""] + ([f"- {c.sentence}" for c in found if not c.flagged]
                                                      or ["- (none)"])
    lines += ["", "## Conditions", ""] + table(in_condition_order(analysis.conditions), CONDITION_TABLE)
    lines += ["", "## Contrasts", ""] + table(analysis.contrasts, CONTRAST_TABLE)
    lines += ["", "## Pairs per contrast", ""] + table(pair_summary(analysis, names), PAIR_SUMMARY)
    lines += ["", "### Pairs", ""] + table(analysis.pairs, PAIR_TABLE)
    lines += ["", "## Exclusions from pairing", ""] + table(analysis.exclusions, EXCLUSION_TABLE)
    lines += ["", "## Block order", ""] + table(analysis.order, ORDER_TABLE)
    lines += ["", "## Block positions", "", convergence_line(analysis), ""] + table(analysis.positions, POSITION_TABLE)
    lines += ["", "## Counterbalancing groups", ""] + table(analysis.groups, GROUP_TABLE)
    if not analysis.few_steps.empty:
        lines += ["", f"## Runs with fewer than {MIN_RUN_STEPS} steps", ""] + table(analysis.few_steps,
                                                                                     FEW_STEPS_TABLE)
    lines += ["", "## Runs", ""] + table(runs, RUN_TABLE)
    lines += ["", "## Figures", ""] + figure_lines(analysis, figures, meta.get("out"))
    return "\n".join(lines) + "\n"
