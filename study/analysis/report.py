"""``report.md`` of a lab study's analysis (docs/design.md §12.3).

Every sentence is computed from the tables of a :class:`StudyAnalysis`: the verdict
word of a contrast from its interval, the direction of an order effect from its sign,
the weaknesses from the runs' statuses, the groups' sizes, the exclusions and the model
fits' warnings. Where a check finds nothing, the report says so with the numbers it
checked. The tables follow, with every number the sentences quote; NaN is ``n/a``.
"""

import os
from pathlib import Path

import numpy as np
import pandas as pd

from study.analysis import figures as analysis_figures
from study.analysis.figures import condition_order, q_hat_participants
from study.analysis.results import MIN_RUN_STEPS, StudyAnalysis
from study.lab.protocol import CONDITIONS
from study.report import ranked, verdict
from study.statistics import Estimate

SIGNIFICANCE = 0.05
"""The level below which the groups' one-way ANOVA is flagged (its 95% counterpart)."""
MAX_LISTED = 20
"""Most runs or participants a sentence names; the tables list them all."""
PHRASES = {"none": "no advice", "passive": "passive advice", "personalised": "personalised advice",
           "paper-smpc": "SMPC advice on the paper's profile"}
VERDICTS = {"higher": "the interval lies above 0 (a gain)", "lower": "the interval lies below 0 (a loss)",
            "not significant": "the interval includes 0 (no change can be told from these participants)",
            "equal on every seed": "every participant's difference is 0"}


def number(x, digits: int = 2, signed: bool = False) -> str:
    """``x`` to ``digits`` decimals (``+`` before positive values if ``signed``); ``n/a`` if missing."""
    if x is None or (isinstance(x, str) and not x) or pd.isna(x):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, str):
        return x
    return f"{float(x):+.{digits}f}" if signed else f"{float(x):.{digits}f}"


def count(x) -> str:
    """An integer, or ``n/a``."""
    return "n/a" if x is None or pd.isna(x) else str(int(x))


def text(x) -> str:
    """A table cell's text: ``n/a`` if missing, ``|`` escaped."""
    if x is None or (not isinstance(x, str) and pd.isna(x)):
        return "n/a"
    if isinstance(x, (bool, np.bool_)):
        return "yes" if x else "no"
    if isinstance(x, (float, np.floating)) and float(x).is_integer():
        return str(int(x))
    return str(x).replace("|", "\\|").replace("\n", " ")


def table(frame: pd.DataFrame, formats: dict) -> list[str]:
    """A markdown table of ``frame``'s columns named in ``formats`` (column -> cell function)."""
    columns = [c for c in formats if c in frame.columns]
    if frame.empty or not columns:
        return ["(none)"]
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for _, row in frame.iterrows():
        lines.append("| " + " | ".join(formats[c](row[c]) for c in columns) + " |")
    return lines


signed = lambda x: number(x, 2, True)  # noqa: E731
plain = lambda x: number(x, 2)  # noqa: E731
three = lambda x: number(x, 3)  # noqa: E731


def estimate_of(row) -> Estimate:
    """A contrasts/order row as an :class:`Estimate` (its note as why it is undefined)."""
    n = row.get("n_participants")
    note = row.get("note", "")
    return Estimate(float(row["estimate_mpg"]) if pd.notna(row["estimate_mpg"]) else np.nan,
                    float(row["ci_low"]) if pd.notna(row["ci_low"]) else np.nan,
                    float(row["ci_high"]) if pd.notna(row["ci_high"]) else np.nan,
                    0 if n is None or pd.isna(n) else int(n),
                    "" if not isinstance(note, str) else note)


def interval(e: Estimate) -> str:
    return f"[{signed(e.low)}, {signed(e.high)}]"


def sides(name: str, conditions, named=()) -> tuple[str, str]:
    """(A, B) of a contrast ``A-B``: from ``named`` ((A, B) or ``A-B``), else split where both sides are conditions."""
    for item in named:
        a, b = item if not isinstance(item, str) else (item, "")
        if b and f"{a}-{b}" == name:
            return a, b
    known = set(CONDITIONS) | {str(c) for c in conditions}
    splits = [(name[:i], name[i + 1:]) for i, ch in enumerate(name) if ch == "-"]
    return next(((a, b) for a, b in splits if a in known and b in known), splits[0] if splits else (name, ""))


def phrase(condition: str) -> str:
    return PHRASES.get(condition, f"condition {condition}")


def capital(words: str) -> str:
    return words[:1].upper() + words[1:]


def participant_differences(analysis: StudyAnalysis, contrast: str) -> pd.Series:
    """Each paired participant's mean difference (A - B) in a contrast."""
    pairs = analysis.pairs
    if pairs.empty:
        return pd.Series(dtype=float)
    mine = pairs[pairs["contrast"] == contrast]
    return pd.to_numeric(mine["difference_mpg"], errors="coerce").groupby(mine["participant"].astype(str)).mean()


def pair_summary(analysis: StudyAnalysis, contrasts: list[str]) -> pd.DataFrame:
    """Per contrast: pairs, participants paired, and how many of them gained, lost or stayed equal."""
    rows = []
    for name in contrasts:
        d = participant_differences(analysis, name).dropna()
        n_pairs = int((analysis.pairs["contrast"] == name).sum()) if not analysis.pairs.empty else 0
        rows.append({"contrast": name, "pairs": n_pairs, "participants": len(d), "improved": int((d > 0).sum()),
                     "worsened": int((d < 0).sum()), "same": int((d == 0).sum()),
                     "mean_difference_mpg": d.mean() if len(d) else np.nan})
    return pd.DataFrame(rows)


def contrast_names(analysis: StudyAnalysis) -> list[str]:
    return list(dict.fromkeys(analysis.contrasts["contrast"].astype(str))) if not analysis.contrasts.empty else []


def method_row(analysis: StudyAnalysis, contrast: str, method: str):
    rows = analysis.contrasts[(analysis.contrasts["contrast"] == contrast) & (analysis.contrasts["method"] == method)]
    return None if rows.empty else rows.iloc[0]


def contrast_lines(analysis: StudyAnalysis, name: str, named) -> list[str]:
    """What one contrast's paired t, bootstrap and mixed-model rows and its pairs say."""
    a, b = sides(name, analysis.study.runs.get("condition", []), named)
    lines = []
    t_row = method_row(analysis, name, "paired-t")
    t = estimate_of(t_row) if t_row is not None else None
    if t is None:
        lines.append(f"{name}: no paired t estimate was computed.")
    elif not t.has_value:
        lines.append(f"{capital(phrase(a))} against {phrase(b)}: the paired t estimate is undefined "
                     f"({t.undefined or 'no reason recorded'}).")
    elif not t.has_interval:
        lines.append(f"{capital(phrase(a))} changed fuel economy by {signed(t.value)} mpg against {phrase(b)} "
                     f"({t.n} participants), without an interval ({t.undefined or 'no reason recorded'}).")
    else:
        lines.append(f"{capital(phrase(a))} changed fuel economy by {signed(t.value)} mpg against {phrase(b)} "
                     f"(paired t 95% interval {interval(t)}, {t.n} participants): {VERDICTS[verdict(t)]}.")
    boot_row = method_row(analysis, name, "bootstrap-bca")
    if boot_row is not None:
        boot = estimate_of(boot_row)
        if boot.has_interval:
            same = t is not None and t.has_interval and verdict(boot) == verdict(t)
            lines.append(f"The BCa bootstrap interval is {interval(boot)} ({boot.n} participants): "
                         + ("the same verdict as the t interval." if same else f"{VERDICTS[verdict(boot)]}"
                            + (", unlike the t interval." if t is not None and t.has_interval else ".")))
        else:
            lines.append(f"The BCa bootstrap gives no interval ({boot.undefined or 'no reason recorded'}).")
    mixed_row = method_row(analysis, name, "mixed-model")
    if mixed_row is not None:
        mixed = estimate_of(mixed_row)
        if mixed.has_value:
            where = ""
            if t is not None and t.has_interval:
                inside = t.low <= mixed.value <= t.high
                where = f", {'inside' if inside else 'outside'} the paired t interval"
            lines.append(f"The mixed model mpg ~ condition + position + (1|participant) estimates "
                         f"{signed(mixed.value)} mpg" + (f" (95% interval {interval(mixed)}, {mixed.n} participants)"
                                                         if mixed.has_interval else " (no interval)") + where
                         + (f"; {VERDICTS[verdict(mixed)].replace('the interval', 'its interval', 1)}."
                            if mixed.has_interval else "."))
        else:
            lines.append(f"The mixed model gives no estimate ({mixed.undefined or 'no reason recorded'}).")
    d = participant_differences(analysis, name).dropna()
    if len(d):
        lines.append(f"For whom: of the {len(d)} participants paired, {int((d > 0).sum())} drove more mpg under "
                     f"{a} than under {b}, {int((d < 0).sum())} less and {int((d == 0).sum())} the same.")
    else:
        lines.append(f"For whom: no participant was paired for {name}.")
    return lines


def order_estimate(analysis: StudyAnalysis) -> Estimate | None:
    order = analysis.order
    if order.empty:
        return None
    rows = order[order["term"] == "position"] if "term" in order.columns else order
    return estimate_of((rows if not rows.empty else order).iloc[0])


def order_line(e: Estimate | None) -> tuple[bool, str]:
    """(flagged, sentence) of the block-position effect: flagged when its interval excludes 0."""
    if e is None or not e.has_value:
        return False, "The block-position effect was not estimated" + (f" ({e.undefined})." if e and e.undefined
                                                                       else ".")
    if not e.has_interval:
        return False, f"The block-position effect is {signed(e.value)} mpg per block, without an interval."
    if e.excludes_zero():
        rose = e.value > 0
        return True, (f"Mean mpg {'rose' if rose else 'fell'} by {signed(e.value)} mpg per block position (mixed "
                      f"model 95% interval {interval(e)}, {e.n} participants): the interval excludes 0, so "
                      + ("participants drove more economically block after block (learning across blocks)"
                         if rose else "participants drove less economically block after block (fatigue or "
                         "lost attention across blocks)")
                      + "; the contrasts rely on the counterbalancing to spread it evenly over conditions.")
    return False, (f"The block-position effect, {signed(e.value)} mpg per block (mixed model 95% interval "
                   f"{interval(e)}), includes 0: no order effect can be told.")


def in_condition_order(frame: pd.DataFrame) -> pd.DataFrame:
    """The conditions table's rows in the protocol's order of conditions."""
    if frame.empty or "condition" not in frame.columns:
        return frame
    rank = {c: i for i, c in enumerate(condition_order(frame["condition"]))}
    return frame.iloc[np.argsort([rank.get(str(c), len(rank)) for c in frame["condition"]], kind="stable")]


def condition_line(analysis: StudyAnalysis) -> str | None:
    table_ = analysis.conditions
    if table_.empty:
        return None
    rows = table_.set_index(table_["condition"].astype(str))
    means = {c: float(rows.loc[c, "mean_mpg"]) for c in condition_order(rows.index)
             if pd.notna(rows.loc[c, "mean_mpg"])}
    parts = [f"{c} {plain(rows.loc[c, 'mean_mpg'])} [{plain(rows.loc[c, 'ci_low'])}, {plain(rows.loc[c, 'ci_high'])}]"
             f" ({count(rows.loc[c, 'n_participants'])} participants)" for c in condition_order(rows.index)]
    return ("Mean mpg over complete experimental runs (95% t interval): " + "; ".join(parts)
            + (f"; ranked {ranked(means)}." if len(means) > 1 else "."))


def conclusions(analysis: StudyAnalysis, named=()) -> list[str]:
    """Every conclusion the numbers support: markdown bullets, one per contrast with one sub-bullet per sentence
    (the order effect is among the checks of :func:`checks`)."""
    lines = [f"- {line}" for line in [condition_line(analysis)] if line]
    for name in contrast_names(analysis):
        lines += [f"- {name}:"] + [f"  - {line}" for line in contrast_lines(analysis, name, named)]
    return lines or ["- No condition or contrast was computed."]


def _run_name(row) -> str:
    return f"{row['participant']} ses-{count(row['session'])} run-{count(row['run'])}"


def _listed(names: list[str]) -> str:
    shown = ", ".join(names[:MAX_LISTED])
    return shown + (f" and {len(names) - MAX_LISTED} more (see the runs table)" if len(names) > MAX_LISTED else "")


def _group_name(group) -> str:
    return text(group)


def group_checks(analysis: StudyAnalysis) -> list[tuple[bool, str]]:
    groups, test = analysis.groups, analysis.group_test or {}
    if groups.empty:
        return [(True, "No counterbalancing group is recorded: whether block order is balanced cannot be checked.")]
    counts = {_group_name(g): int(n) for g, n in zip(groups["group"], groups["n_participants"].fillna(0))}
    expected = test.get("expected_groups")
    missing = int(expected) - sum(n > 0 for n in counts.values()) if expected is not None and pd.notna(expected) else 0
    checks = []
    if not test.get("balanced", True) or len(set(counts.values())) > 1 or missing > 0:
        held = ", ".join(f"group {g} holds {n} participant{'s' * (n != 1)}" for g, n in counts.items())
        checks.append((True, f"The counterbalancing groups are unbalanced: {held}"
                       + (f"; {missing} of the protocol's {int(expected)} groups hold nobody" if missing > 0 else "")
                       + ": block order is not spread evenly over the conditions, so an order effect can bias "
                         "the contrasts."))
    else:
        n = next(iter(counts.values()))
        checks.append((False, f"The {len(counts)} counterbalancing groups hold {n} participant{'s' * (n != 1)} each."))
    p, f = test.get("p_value"), test.get("statistic")
    if p is not None and pd.notna(p):
        words = (f"(one-way ANOVA F = {plain(f)}, p = {three(p)}, {count(test.get('n_groups', len(counts)))} groups)")
        if p < SIGNIFICANCE:
            checks.append((True, f"The counterbalancing groups' mean mpg differ {words}: block order, or who "
                                 "was in which group, moved fuel economy."))
        else:
            checks.append((False, f"The counterbalancing groups' mean mpg do not differ at the {SIGNIFICANCE:g} "
                                  f"level {words}."))
    elif test.get("note"):
        checks.append((False, sentence(f"No one-way ANOVA of the counterbalancing groups' mean mpg: {test['note']}")))
    return checks


def run_checks(analysis: StudyAnalysis) -> list[tuple[bool, str]]:
    runs = analysis.study.runs
    if runs.empty:
        return [(True, "No run was read.")]
    recovered = runs["recovered"].fillna(False).astype(bool)
    checks = []
    aborted = runs[runs["status"] == "aborted"]
    if len(aborted):
        names = [_run_name(r) + f" ({text(r['condition'])}" + (", recovered after a crash" if recovered[i] else "") + ")"
                 for i, r in aborted.iterrows()]
        rescued = int(recovered[runs["status"] == "aborted"].sum())
        checks.append((True, ("1 run was aborted" if len(aborted) == 1 else
                              f"{len(aborted)} runs were aborted, {rescued} of them recovered after a crash,")
                       + f" and left out of every pairing: {_listed(names)}."))
    others = runs[~runs["status"].isin(["complete", "aborted"])]
    if len(others):
        names = [_run_name(r) + f" ({text(r['status'])}, {text(r['condition'])})" for _, r in others.iterrows()]
        checks.append((True, f"{len(others)} run{'s were' if len(others) != 1 else ' was'} not closed when read "
                             f"(still running or of an unknown status), and left out: {_listed(names)}."))
    late = runs[(runs["status"] == "complete") & recovered]
    if len(late):
        checks.append((True, f"{len(late)} complete run{'s are' if len(late) != 1 else ' is'} marked recovered: "
                             f"{_listed([_run_name(r) for _, r in late.iterrows()])}."))
    if not checks:
        checks.append((False, f"No run was aborted, recovered or left running: all {len(runs)} runs are complete."))
    return checks


def exclusion_checks(analysis: StudyAnalysis) -> list[tuple[bool, str]]:
    out = analysis.exclusions
    if out.empty:
        return [(False, "No participant or run was left out of a contrast's pairing.")]
    checks = []
    for name, rows in out.groupby(out["contrast"].astype(str), sort=False):
        why = {}
        for _, r in rows.iterrows():
            run = "" if pd.isna(r["run"]) else f"ses-{count(r['session'])} run-{count(r['run'])} "
            why.setdefault(str(r["participant"]), {})[run + text(r["reason"])] = None
        named = [f"{p} ({'; '.join(w)})" for p, w in sorted(why.items())]
        checks.append((True, f"{name} leaves {len(why)} participant{'s' * (len(why) != 1)}, or some of their runs, "
                             f"out of its pairing: {_listed(named)}."))
    return checks


def step_checks(analysis: StudyAnalysis) -> list[tuple[bool, str]]:
    few = analysis.few_steps
    if few.empty:
        return [(False, f"Every complete experimental run has at least {MIN_RUN_STEPS} recorded steps.")]
    names = [_run_name(r) + f" ({text(r['condition'])}, {count(r['steps'])} steps)" for _, r in few.iterrows()]
    participants = few["participant"].astype(str).nunique()
    return [(True, f"{len(few)} complete experimental run{'s' * (len(few) != 1)} of {participants} "
                   f"participant{'s' * (participants != 1)} {'have' if len(few) != 1 else 'has'} fewer than "
                   f"{MIN_RUN_STEPS} recorded steps, so too little driving for its mpg and Q-hat: {_listed(names)}.")]


def checks(analysis: StudyAnalysis) -> list[tuple[bool, str]]:
    """Every check of what could weaken the result: (flagged, sentence), a sentence either way."""
    found = group_checks(analysis) + run_checks(analysis) + exclusion_checks(analysis)
    found.append(order_line(order_estimate(analysis)))
    found += step_checks(analysis)
    found += ([(True, sentence(f"The mixed model warned: {note}")) for note in analysis.model_notes]
              or [(False, "The mixed-model fits gave no warning.")])
    found += ([(True, sentence(f"Reading the recordings: {w}")) for w in analysis.study.warnings]
              or [(False, "Reading the recordings gave no warning.")])
    return found


def sentence(words: str) -> str:
    """``words`` ending with a full stop."""
    words = words.rstrip()
    return words if words.endswith((".", "!", "?")) else words + "."


def weaknesses(analysis: StudyAnalysis) -> list[str]:
    """The sentences of what weakens the result (empty when no check flags anything)."""
    return [sentence for flagged, sentence in checks(analysis) if flagged]


def convergence_line(analysis: StudyAnalysis) -> str:
    """Whether the estimator's mean largest row change of Q-hat falls over the experimental blocks."""
    p = analysis.positions
    if p.empty or "mean_q_max_row_change" not in p.columns:
        return "No block position has a Q-hat change."
    rows = p[(pd.to_numeric(p["position"], errors="coerce") >= 1) & p["mean_q_max_row_change"].notna()]
    rows = rows.sort_values("position")
    values, positions = rows["mean_q_max_row_change"].astype(float).to_list(), rows["position"].to_list()
    if len(values) < 2:
        return "Fewer than two experimental block positions have a Q-hat change: whether it falls cannot be told."
    span = (f"from {three(values[0])} at position {count(positions[0])} to {three(values[-1])} at position "
            f"{count(positions[-1])}")
    if all(round(v, 3) == round(values[0], 3) for v in values):
        return (f"The estimator's mean largest row change of Q-hat stays at {three(values[0])} from position "
                f"{count(positions[0])} to {count(positions[-1])}.")
    if all(later < earlier for earlier, later in zip(values, values[1:])):
        return f"The estimator's mean largest row change of Q-hat falls at every block, {span}: it settles."
    if values[-1] < values[0]:
        return f"The estimator's mean largest row change of Q-hat falls {span}, but not at every block."
    return f"The estimator's mean largest row change of Q-hat does not fall over the blocks: {span}."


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
                     + (f" (at most {analysis_figures.MAX_PARTICIPANT_FIGURES} are drawn)" if having > len(drawn) else "")
                     + (": " + ", ".join(q_hats) + "." if q_hats else "."))
    return lines or ["(none)"]


RUN_TABLE = {"participant": text, "session": count, "run": count, "block": text, "condition": text, "group": text,
             "position": count, "scenario": text, "seed": count, "status": text, "recovered": text, "steps": count,
             "distance_m": lambda x: number(x, 0), "mpg": plain, "rms_error_mps2": three, "q_max_row_change": three}
CONDITION_TABLE = {"condition": text, "n_runs": count, "n_participants": count, "mean_mpg": plain, "ci_low": plain,
                   "ci_high": plain, "sd_mpg": plain, "mean_rms_error_mps2": three, "mean_saturated_share": three}
CONTRAST_TABLE = {"contrast": text, "method": text, "estimate_mpg": signed, "ci_low": signed, "ci_high": signed,
                  "n_participants": count, "p_value": three, "n_excluded": count, "note": text}
PAIR_SUMMARY = {"contrast": text, "pairs": count, "participants": count, "improved": count, "worsened": count,
                "same": count, "mean_difference_mpg": signed}
PAIR_TABLE = {"contrast": text, "participant": text, "scenario": text, "seed": count, "mpg_a": plain, "mpg_b": plain,
              "difference_mpg": signed}
EXCLUSION_TABLE = {"contrast": text, "participant": text, "session": count, "run": count, "condition": text,
                   "reason": text}
ORDER_TABLE = {"term": text, "method": text, "estimate_mpg": signed, "ci_low": signed, "ci_high": signed,
               "p_value": three, "n_participants": count}
POSITION_TABLE = {"position": count, "n_runs": count, "mean_mpg": plain, "ci_low": plain, "ci_high": plain,
                  "mean_q_max_row_change": three}
GROUP_TABLE = {"group": text, "n_participants": count, "mean_mpg": plain}
FEW_STEPS_TABLE = {"participant": text, "session": count, "run": count, "condition": text, "steps": count}


def build_report(analysis: StudyAnalysis, figures: list[Path], meta: dict) -> str:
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
        ``root``, ``software_version``, ``command``, ``contrasts`` ((A, B) pairs or ``A-B``
        names, to split contrast names whose conditions contain ``-``), optional ``out``.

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
    lines += conclusions(analysis, meta.get("contrasts", ()))
    found = checks(analysis)
    lines += ["", "## What weakens the result", ""]
    flagged = [s for f, s in found if f]
    lines += [f"- {s}" for s in flagged] or ["- No check found a weakness."]
    lines += ["", "Checked without a finding:", ""] + ([f"- {s}" for f, s in found if not f] or ["- (none)"])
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
